"""Any MuJoCo model as nnac's plant (``plant: mujoco``, the optional extra
``pip install 'nnac-ros[mujoco]'``): the plant is in :mod:`nnac_ros.mujoco.plant`, the
example models in ``models/`` and their scenarios in ``scenarios/``.

This package is light: it imports MuJoCo only in :func:`plant_class`, so that a process
that only records a MuJoCo run (the recorder: :func:`environment_of`) or resolves a model
file (:func:`resolve_model`) does not load the engine.
"""
from __future__ import annotations

import hashlib
from importlib import metadata, resources
from pathlib import Path

SPEC = "mujoco"
#: the plant_node parameters plant mujoco reads (declared in nnac_ros.core.params.MUJOCO)
PARAMETERS = ("mujoco_model", "mujoco_actuator", "mujoco_output", "u_map", "mujoco_keyframe", "mujoco_qpos",
              "mujoco_qvel")
#: ``mujoco_model: pkg:PACKAGE/PATH``: the file PATH inside the installed Python package PACKAGE
PKG_PREFIX = "pkg:"


def plant_class():
    """:class:`~nnac_ros.mujoco.plant.MujocoPlant` (imports MuJoCo: ``ImportError`` without the extra)."""
    from .plant import MujocoPlant
    return MujocoPlant


def scenario_dir() -> Path:
    """The example scenarios of plant mujoco (``nnac sim --scenario mujoco-pendulum``)."""
    return Path(str(resources.files(__name__) / "scenarios"))


def resolve_model(spec: str) -> Path:
    """The model file ``mujoco_model`` names: ``pkg:PACKAGE/PATH`` inside an installed
    Python package, else a path (``~`` expanded; relative to the working directory, as
    every path parameter of the nodes).  ``PlantSpecError`` naming ``mujoco_model`` when
    it names no file."""
    from ..core.plugins import PlantSpecError

    def bad(why):
        return PlantSpecError(SPEC, why, "mujoco_model")

    spec = str(spec).strip()
    if not spec:
        raise bad("is empty: plant mujoco needs a model file (MJCF .xml or .mjb), a path or pkg:PACKAGE/PATH")
    if spec.startswith(PKG_PREFIX):
        package, _, inner = spec[len(PKG_PREFIX):].partition("/")
        if not package or not inner:
            raise bad(f"expected pkg:PACKAGE/PATH (a package name, a slash, a file inside it), got {spec!r}")
        try:
            path = Path(str(resources.files(package))) / inner
        except (ImportError, TypeError, ValueError) as exc:
            raise bad(f"no installed Python package {package!r} ({type(exc).__name__})") from None
    else:
        path = Path(spec).expanduser()
        path = path if path.is_absolute() else Path.cwd() / path
    if not path.is_file():
        raise bad(f"no such model file: {path}" + (" (a directory)" if path.is_dir() else ""))
    return path


def sha256_file(path: Path) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for chunk in iter(lambda: f.read(1 << 20), b""):
            h.update(chunk)
    return h.hexdigest()


def mujoco_version() -> str | None:
    """The installed MuJoCo's version (its distribution's metadata: MuJoCo is not imported)."""
    try:
        return metadata.version("mujoco")
    except metadata.PackageNotFoundError:
        return None


def environment_of(params: dict) -> dict:
    """What besides nnac's versions decides a MuJoCo plant's bits, for a bag's
    ``nnac.plant_environment``: the MuJoCo version, the model as named and found here
    and the sha256 of its file (not of the meshes or files it includes).  ``ValueError``
    when the model file is not found."""
    spec = str(params.get("mujoco_model", ""))
    path = resolve_model(spec)
    return {"mujoco": mujoco_version(), "model": spec, "model_path": str(path), "model_sha256": sha256_file(path)}
