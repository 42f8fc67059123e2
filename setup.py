"""The setup script colcon needs: colcon-ros builds an ``ament_python`` package (package.xml)
by running ``setup.py egg_info build install`` in the interpreter that runs colcon, after
reading the configuration back through colcon-python-setup-py.  pip goes through
pyproject.toml (setuptools.build_meta), which runs this file too.

Everything is declared in pyproject.toml (metadata, packages, entry points, the ament data
files, the optional C extension); this file adds two things colcon needs:

* :class:`NnacDistribution`: a ``requires-python`` colcon can read back;
* :class:`Install`: the node executables of ``<prefix>/lib/nnac_ros/`` in an install space.
  A wheel (``pip install .``) carries the console scripts in ``bin/`` and, as data files,
  the ``/bin/sh`` wrappers of ``nnac_ros/ros/ament/lib/`` in ``lib/nnac_ros/``; each runs
  ``<prefix>/bin/python``, the venv's (nnac_ros/ros/ament/__init__.py).  colcon passes setup.cfg's
  ``install_scripts`` (``$base/lib/nnac_ros``, the ament_python layout), so setuptools
  writes the console scripts there, with the building interpreter in their ``#!`` line.
  An install space (``install/nnac_ros/``) has no ``bin/python``, so the wrappers would not
  start there: they are left out rather than written and then overwritten by the scripts
  of the same names (setuptools runs install_scripts last), so that the install space
  does not depend on that order.
"""
import os

from setuptools import setup
from setuptools.command.install import install
from setuptools.dist import Distribution

EXECUTABLE_DIR = os.path.join("lib", "nnac_ros")     # where `ros2 run nnac_ros <node>` looks


class NnacDistribution(Distribution):
    """The distribution, with a ``requires-python`` whose repr is a string literal.

    colcon-python-setup-py reads the configuration back (``run_setup(..., stop_after=
    'config')`` in a child interpreter) as the ``ast.literal_eval`` of its repr; setuptools
    keeps pyproject's ``requires-python`` as a packaging ``SpecifierSet``, whose repr
    (``<SpecifierSet('...')>``) is none, and colcon stops with a SyntaxError.  The value
    stays a SpecifierSet of setuptools' own (static) type, so the wheel's metadata is the
    same (``Requires-Python``, no ``Dynamic`` field); only its repr is the specifier text."""

    def parse_config_files(self, *args, **kwargs):
        super().parse_config_files(*args, **kwargs)
        spec = self.python_requires
        if spec is not None and not isinstance(spec, str):
            literal = type("RequiresPython", (type(spec),), {"__repr__": lambda s: repr(str(s))})
            self.python_requires = self.metadata.python_requires = literal(str(spec))


class Install(install):
    """install, without the lib/nnac_ros data files where the console scripts are written
    into lib/nnac_ros themselves (the ament_python layout)."""

    def finalize_options(self):
        super().finalize_options()
        if os.path.realpath(self.install_scripts) == os.path.realpath(os.path.join(self.install_data, EXECUTABLE_DIR)):
            kept = [f for f in self.distribution.data_files or []
                    if not (isinstance(f, tuple) and os.path.normpath(f[0]) == EXECUTABLE_DIR)]
            self.distribution.data_files = kept
            data_cmd = self.distribution.command_obj.get("install_data")
            if data_cmd is not None:        # already created: it took the list when it was
                data_cmd.data_files = kept


setup(distclass=NnacDistribution, cmdclass={"install": Install})
