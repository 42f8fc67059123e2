"""The same bits on any CPU: every packaged scenario's run and every sample bag's replay,
in subprocesses whose numpy SIMD dispatch, OpenBLAS kernels or glibc libm variants are
those of other CPUs, against the default run (``nnac_ros.core.numerics``).

A setting counts only where it took effect here, as the subprocess itself reports
(numpy's SIMD levels found, the BLAS kernels, libm's bits); every setting of
:data:`SETTINGS` is run, and at least the ones any x86-64 or aarch64 machine can emulate
must take effect."""
import json
import os
import platform
import subprocess
import sys
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import pytest

from nnac_ros.core import numerics

ROOT = Path(__file__).resolve().parents[2]
SAMPLES = ROOT / "bags" / "samples"
PROBE = ROOT / "tests" / "dispatch_probe.py"


def _cpu_flags() -> set:
    try:
        text = Path("/proc/cpuinfo").read_text()
    except OSError:
        return set()
    for line in text.splitlines():
        if line.startswith(("flags", "Features")):
            return set(line.split(":", 1)[1].split())
    return set()


def settings() -> dict:
    """Emulated CPUs: name -> environment.  OpenBLAS kernels that need instructions this
    CPU lacks are left out (they would not run)."""
    flags = _cpu_flags()
    out = {f"NPY_DISABLE_CPU_FEATURES={f}": {"NPY_DISABLE_CPU_FEATURES": f}
           for f in ("X86_V3", "X86_V4", "AVX512_ICL", "AVX512_SPR", "ASIMDHP", "ASIMDDP")}
    cores = ["Prescott", "Sandybridge"] + (["Haswell", "Zen"] if "avx2" in flags else []) + \
        (["SkylakeX"] if "avx512f" in flags else [])
    if platform.machine() == "aarch64":
        cores = ["ARMV8", "NEOVERSEN1"]
    out.update({f"OPENBLAS_CORETYPE={c}": {"OPENBLAS_CORETYPE": c} for c in cores})
    out["glibc without AVX2/FMA"] = {"GLIBC_TUNABLES": "glibc.cpu.hwcaps=-AVX2,-FMA,-AVX512F"}
    out["all at once"] = {"NPY_DISABLE_CPU_FEATURES": "X86_V3", "OPENBLAS_CORETYPE": "Prescott",
                          "GLIBC_TUNABLES": "glibc.cpu.hwcaps=-AVX2,-FMA,-AVX512F"}
    return out


def _probe(backend: str, extra: dict) -> dict:
    env = {k: v for k, v in os.environ.items()
           if k not in ("NPY_DISABLE_CPU_FEATURES", "OPENBLAS_CORETYPE", "GLIBC_TUNABLES")}
    env.update(extra)
    p = subprocess.run([sys.executable, str(PROBE), backend, str(SAMPLES)], env=env, capture_output=True,
                       text=True, timeout=300)
    assert p.returncode == 0, f"{extra}: {p.stderr[-2000:]}"
    return json.loads(p.stdout.strip().splitlines()[-1])


BACKENDS = ["c", "numpy"] if numerics.backend() == "c" else ["numpy"]


@pytest.mark.slow
@pytest.mark.parametrize("backend", BACKENDS)
def test_the_same_bits_under_every_emulated_cpu(backend):
    base = _probe(backend, {})
    assert base["numerics"] == backend
    assert set(base["bags"]) >= {"robust-lockstep-4s", "smc-lockstep-4s", "linear-lockstep-4s",
                                 "robust-unmodelled-lockstep-4s"}
    assert all(v == "identical" for v in base["bags"].values()), base["bags"]
    cases = settings()
    with ThreadPoolExecutor(max_workers=2) as pool:
        got = dict(zip(cases, pool.map(lambda e: _probe(backend, e), cases.values())))
    effective = [name for name, g in got.items()
                 if (g["simd"], g["blas"], g["libm"]) != (base["simd"], base["blas"], base["libm"])]
    for name in effective:
        g = got[name]
        assert g["runs"] == base["runs"], (name, [k for k in base["runs"] if g["runs"][k] != base["runs"][k]])
        assert g["bags"] == base["bags"], (name, g["bags"])
    # what any machine of this architecture can emulate must have taken effect
    must = ["OPENBLAS_CORETYPE=Prescott", "OPENBLAS_CORETYPE=Sandybridge", "all at once"] \
        if platform.machine() == "x86_64" else []
    if "avx2" in _cpu_flags():
        must += ["NPY_DISABLE_CPU_FEATURES=X86_V3", "glibc without AVX2/FMA"]
    assert set(must) <= set(effective), (must, effective)
    print(f"{backend}: {len(effective)} emulated CPUs took effect, all give the default bits: {effective}")


def test_the_numpy_backend_gives_the_c_backend_bits():
    """The numerics kernels in C (where built) and in numpy: one closed-loop run each."""
    if numerics.backend() != "c":
        pytest.fail("nnac_ros.core._fixed is not built: pip install needs a C compiler (docs/install.md)")
    from nnac_ros.core import Scenario, simulate
    runs = {}
    try:
        for b in ("c", "numpy"):
            numerics.set_backend(b)
            r = simulate(Scenario.load("robust"), duration=1.0)
            runs[b] = [r.y.tobytes(), r.u.tobytes(), *(r.diag[k].tobytes() for k in r.diag)]
    finally:
        numerics.set_backend("c")
    assert runs["c"] == runs["numpy"]
