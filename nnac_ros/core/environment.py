"""What computed a run: the versions that decide its bits, and the machine that ran it.

A bag records this (``nnac.environment``) so that a replay can say why it differs.  The
bits of the law, the plants, the filters and the reference are those of
:mod:`nnac_ros.core.numerics`: IEEE arithmetic in a fixed order, the same on every CPU.
So :data:`BITS` (the versions of Python, numpy, scipy and nnac_ros) decide them, and the
rest (:data:`MACHINE`: the CPU, numpy's SIMD levels, the BLAS and its kernels, the
numerics backend) only tells where a run was made.
"""
from __future__ import annotations

import platform
from importlib import metadata

#: the fields that decide a run's bits, in the order a replay names a difference
BITS = ("nnac_ros", "python", "numpy", "scipy")
#: the fields that tell the machine (the same bits on any of them)
MACHINE = ("machine", "cpu", "simd", "blas", "numerics")


def _version(dist: str):
    try:
        return metadata.version(dist)
    except metadata.PackageNotFoundError:
        return None


def _cpu_model() -> str:
    try:
        with open("/proc/cpuinfo", encoding="utf-8", errors="replace") as f:
            for line in f:
                if line.startswith(("model name", "Model", "Hardware")):
                    return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or "unknown"


def _simd() -> list:
    """numpy's dispatched SIMD levels found on this CPU (what ``numpy.show_runtime()``
    calls "found"), after ``NPY_DISABLE_CPU_FEATURES``."""
    try:
        from numpy._core._multiarray_umath import __cpu_dispatch__, __cpu_features__
    except ImportError:       # numpy < 2
        from numpy.core._multiarray_umath import __cpu_dispatch__, __cpu_features__
    return [f for f in __cpu_dispatch__ if __cpu_features__.get(f)]


def _blas() -> str:
    """The BLAS libraries loaded in this process and the kernels each chose."""
    try:
        from threadpoolctl import threadpool_info
    except ImportError:
        return "unknown (threadpoolctl not installed)"
    libs = [f"{i.get('internal_api')} {i.get('version')} {i.get('architecture') or ''}".strip()
            for i in threadpool_info() if i.get("user_api") == "blas"]
    return ", ".join(sorted(libs)) or "none loaded"


def environment() -> dict:
    """This process's environment: :data:`BITS` and :data:`MACHINE`."""
    from . import numerics
    return {"python": platform.python_version(), "numpy": _version("numpy"), "scipy": _version("scipy"),
            "nnac_ros": _version("nnac-ros"), "machine": platform.machine(), "cpu": _cpu_model(),
            "simd": _simd(), "blas": _blas(), "numerics": numerics.backend()}


def first_difference(recorded: dict, here: dict):
    """``(field, recorded value, value here)`` of the first field of :data:`BITS`, then of
    :data:`MACHINE`, that differs (a field a bag does not hold is not compared); None."""
    for key in BITS + MACHINE:
        if key in recorded and recorded.get(key) != here.get(key):
            return key, recorded.get(key), here.get(key)
    return None


def same_bits(recorded: dict, here: dict) -> bool:
    """Whether a run recorded in ``recorded`` gives the same bits here: every field of
    :data:`BITS` the recording holds is equal (nnac_ros: where it holds one)."""
    return all(recorded.get(k) == here.get(k) for k in BITS if k in recorded or k != "nnac_ros")
