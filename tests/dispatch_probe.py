"""Run by tests/unit/test_dispatch.py in a subprocess under an emulated CPU (environment
variables that change numpy's SIMD dispatch, OpenBLAS's kernels or glibc's libm
variants): prints, as JSON, a hash of every packaged scenario's simulated run (2 s: its
arrays and metrics), the replay verdict of every sample bag, and what the settings did
to this process (numpy's SIMD levels found, the BLAS kernels, a hash of libm results).

    python tests/dispatch_probe.py BACKEND SAMPLES_DIR
"""
import hashlib
import json
import math
import struct
import sys
from pathlib import Path

import numpy as np


def _hash(arrays) -> str:
    d = hashlib.sha256()
    for a in arrays:
        if a is not None:
            d.update(np.ascontiguousarray(np.asarray(a, dtype=np.float64)).tobytes())
    return d.hexdigest()[:16]


def main(backend: str, samples: Path) -> dict:
    from nnac_ros.analysis.replay import replay
    from nnac_ros.core import Scenario, numerics, simulate
    from nnac_ros.core.scenario import list_scenarios
    from nnac_ros.interface import environment
    numerics.set_backend(backend)
    runs = {}
    for name in list_scenarios():
        r = simulate(Scenario.load(name), duration=2.0)
        metrics = [v for _, v in sorted(r.metrics.items()) if isinstance(v, float)]
        runs[name] = _hash([r.y, r.u, r.ref, r.x, *r.diag.values(), r.delta, metrics])
    bags = {}
    for bag in sorted(p for p in samples.iterdir() if p.is_dir()):
        res = replay(bag)
        bags[bag.name] = "identical" if res.identical else res.message()
    libm = hashlib.sha256(b"".join(struct.pack("d", f(0.001 * i - 7.0)) for i in range(20000)
                                   for f in (math.sin, math.exp, math.tanh))).hexdigest()[:16]
    env = environment()
    return {"runs": runs, "bags": bags, "simd": env["simd"], "blas": env["blas"], "libm": libm,
            "numerics": numerics.backend()}


if __name__ == "__main__":
    print(json.dumps(main(sys.argv[1], Path(sys.argv[2]))))
