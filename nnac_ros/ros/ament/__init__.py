"""The ament layout that lets ``ros2 run nnac_ros <node>`` find the project's nodes.

ros2cli (``ros2run``) looks the package up in the ament index of every prefix on
``AMENT_PREFIX_PATH`` (the marker file ``<prefix>/share/ament_index/resource_index/
packages/nnac_ros``) and runs ``<prefix>/lib/nnac_ros/<node>`` directly, so that file must
be executable.  The files live in ``nnac_ros/ros/ament/``:

* ``resource_index/nnac_ros``: the (empty) marker;
* ``lib/{plant,controller,reference,recorder}_node``: one ``/bin/sh`` wrapper (four
  identical copies) that runs ``<prefix>/bin/python -m nnac_ros.ros.ament exec <node>``
  with the python of the environment it is installed in, whatever ``python3`` is on
  ``PATH``; :func:`exec_node` then runs the node's module, which it takes from
  :data:`nnac_ros.interface.NODE_MODULES` (the one list of the nodes).

A non-editable ``pip install .`` installs them into ``sys.prefix`` through
``[tool.setuptools.data-files]`` (the executable bit survives: wheels record file modes
and pip restores them).  An editable install (``pip install -e .``, PEP 660) installs no
data files at all; :func:`install_ament_layout` (``python -m nnac_ros.ros.ament install``)
copies them into the venv for that case.  Then::

    export AMENT_PREFIX_PATH=${AMENT_PREFIX_PATH:+$AMENT_PREFIX_PATH:}$VIRTUAL_ENV

(the venv last: the venv's share/ament_index also lists the ~70 packages of the ros wheels,
which must not shadow a system ROS install's own for the ``ros2`` command itself).
"""
from __future__ import annotations

import argparse
import os
import runpy
import shutil
import sys
from pathlib import Path

from nnac_ros.interface import EXIT_FAILED, EXIT_OK, EXIT_PARAMS, NODE_MODULES, NODES

PACKAGE = "nnac_ros"
EXECUTABLES = NODES
MARKER_DIR = Path("share", "ament_index", "resource_index", "packages")
SOURCE_DIR = Path(__file__).resolve().parent

EXPORT_LINE = "export AMENT_PREFIX_PATH=${AMENT_PREFIX_PATH:+$AMENT_PREFIX_PATH:}$VIRTUAL_ENV"


def layout_paths(prefix: str | os.PathLike | None = None) -> dict[str, Path]:
    """Where the marker and the executables go (or are) under ``prefix`` (default sys.prefix)."""
    root = Path(prefix or sys.prefix)
    paths = {"marker": root / MARKER_DIR / PACKAGE}
    for name in EXECUTABLES:
        paths[name] = root / "lib" / PACKAGE / name
    return paths


def install_ament_layout(prefix: str | os.PathLike | None = None) -> list[Path]:
    """Copy the marker and the wrappers into ``prefix`` (default: this venv); mode 0755."""
    paths = layout_paths(prefix)
    written = []
    paths["marker"].parent.mkdir(parents=True, exist_ok=True)
    shutil.copyfile(SOURCE_DIR / "resource_index" / PACKAGE, paths["marker"])
    written.append(paths["marker"])
    manifest = SOURCE_DIR.parents[2] / "package.xml"     # a source checkout (editable install)
    if manifest.is_file():      # share/<pkg>/package.xml, as the wheel's data files install it
        dst = Path(prefix or sys.prefix) / "share" / PACKAGE / "package.xml"
        dst.parent.mkdir(parents=True, exist_ok=True)
        shutil.copyfile(manifest, dst)
        written.append(dst)
    for name in EXECUTABLES:
        dst = paths[name]
        dst.parent.mkdir(parents=True, exist_ok=True)
        shutil.copyfile(SOURCE_DIR / "lib" / name, dst)
        dst.chmod(0o755)
        written.append(dst)
    return written


def check_ament_layout(prefix: str | os.PathLike | None = None) -> list[str]:
    """Problems that would keep ``ros2 run nnac_ros <node>`` from working (empty: none)."""
    problems = []
    paths = layout_paths(prefix)
    if not paths["marker"].is_file():
        problems.append(f"missing ament marker {paths['marker']}")
    for name in EXECUTABLES:
        p = paths[name]
        if not p.is_file():
            problems.append(f"missing {p}")
        elif not os.access(p, os.X_OK):
            problems.append(f"not executable: {p}")
    root = str(Path(prefix or sys.prefix))
    entries = [e for e in os.environ.get("AMENT_PREFIX_PATH", "").split(os.pathsep) if e]
    if not any(os.path.realpath(e) == os.path.realpath(root) for e in entries):
        problems.append(f"{root} is not on AMENT_PREFIX_PATH; run: {EXPORT_LINE}")
    return problems


def exec_node(name: str, args: list[str]) -> int:
    """Run node program ``name`` with ``args`` as ``python -m <its module>`` would (the
    wrappers' last step); returns only for a name that is no node of the package."""
    module = NODE_MODULES.get(name)
    if module is None:
        print(f"{name}: not an nnac_ros executable; executables: {', '.join(NODES)}", file=sys.stderr)
        return EXIT_PARAMS
    sys.argv = [name, *args]
    runpy.run_module(module, run_name="__main__", alter_sys=True)
    return EXIT_OK


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    if argv[:1] == ["exec"] and len(argv) >= 2:     # the wrappers: the rest are the node's own arguments
        return exec_node(argv[1], argv[2:])
    ap = argparse.ArgumentParser(prog="python -m nnac_ros.ros.ament", description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("command", choices=("install", "check"))
    ap.add_argument("--prefix", default=None, help="default: sys.prefix (the venv)")
    args = ap.parse_args(argv)
    if args.command == "install":
        if args.prefix is None and sys.prefix == sys.base_prefix:
            print("refusing to write into the system prefix outside a venv; pass --prefix",
                  file=sys.stderr)
            return EXIT_PARAMS
        for p in install_ament_layout(args.prefix):
            print(p)
        print(f"now: {EXPORT_LINE}")
        return EXIT_OK
    problems = check_ament_layout(args.prefix)
    for p in problems:
        print(p)
    return EXIT_FAILED if problems else EXIT_OK

