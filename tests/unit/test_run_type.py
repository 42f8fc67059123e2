"""One run type: the simulator, the bag loader and the replay give the same
:class:`~nnac_ros.core.run.Run`, and for a lockstep network run the same arrays."""
import json
from pathlib import Path

import numpy as np
import pytest

from nnac_ros import interface
from nnac_ros.analysis.replay import bag_scenario, replay
from nnac_ros.analysis.runs import load_run
from nnac_ros.bag.reader import resolve_bag
from nnac_ros.core.run import Run
from nnac_ros.core.sim import simulate

SAMPLES = Path(__file__).resolve().parents[2] / "bags" / "samples"
ARRAYS = ("t", "y", "ref", "u", "x", "delta", "u_age")


def _bits(a):
    return np.ascontiguousarray(a, dtype=np.float64).view(np.int64)


def _assert_same_arrays(a: Run, b: Run, exact: bool = True):
    """Bit for bit; or, for runs computed with other versions of Python, numpy, scipy or
    nnac_ros (the last bits may differ: ``interface.BAG_ENVIRONMENT``), equal to 1e-9 relative."""
    def same(x, y, what):
        if exact:
            np.testing.assert_array_equal(_bits(x), _bits(y), err_msg=what)
        else:
            np.testing.assert_allclose(x, y, rtol=1e-9, atol=1e-12, err_msg=what)
    for name in ARRAYS:
        same(getattr(a, name), getattr(b, name), name)
    assert list(a.diag) == list(b.diag) == list(interface.CONTROLLER_DIAG)
    for name in interface.CONTROLLER_DIAG:
        assert a.diag[name] is not None and b.diag[name] is not None, name
        same(a.diag[name], b.diag[name], f"diag[{name}]")


def _recorded_here(bag) -> bool:
    """The bag was computed with this process's Python, numpy, scipy and nnac_ros versions
    (interface.BITS; the CPU does not decide the bits: tests/unit/test_dispatch.py)."""
    from nnac_ros.interface import environment, same_bits
    custom = interface.read_custom_data((resolve_bag(bag)[2] or {}).get("custom_data"))
    recorded = custom.get(interface.BAG_ENVIRONMENT)
    assert recorded, f"{bag}: no {interface.BAG_ENVIRONMENT} in its custom data"
    return same_bits(json.loads(recorded), environment())


@pytest.mark.parametrize("sample", ["robust-lockstep-4s", "smc-lockstep-4s"])
def test_simulator_bag_and_replay_give_one_run_type_with_equal_arrays(sample):
    bag = SAMPLES / sample
    replayed = replay(bag)
    sim, rec, rep = simulate(bag_scenario(bag)), load_run(bag), replayed.run
    assert type(sim) is type(rec) is type(rep) is Run
    assert (sim.r, sim.timing, sim.td, sim.steps) == (rec.r, rec.timing, rec.td, rec.steps) == \
        (rep.r, rep.timing, rep.td, rep.steps)
    here = _recorded_here(bag)       # bit for bit with the versions that recorded it
    _assert_same_arrays(sim, rec, exact=here)
    _assert_same_arrays(rep, rec, exact=here)
    assert replayed.identical or not here, replayed.message()


def test_a_late_u_is_the_same_run_from_the_simulator_the_bag_and_the_replay(tmp_path):
    """With a timing model the bag's u is the one the plant held (the simulator's
    u_applied), and the diagnostics are those of that u's step, in the replay too."""
    import yaml

    from nnac_ros.bag.sim_bag import write_sim_bag
    from nnac_ros.core.scenario import Scenario
    from nnac_ros.core.timing import Outage, TimingModel
    sc = Scenario.load("robust")
    sim = simulate(sc, 1.0, timing=TimingModel.synthetic(500, 0.002, stale=0.05, outages=[Outage(0.5, 20, "hold")]))
    rec = load_run(write_sim_bag(tmp_path / "b", sim, yaml.safe_dump(sc.raw)))
    rep = replay(tmp_path / "b")
    assert rep.identical, rep.message()
    _assert_same_arrays(rep.run, rec)
    np.testing.assert_array_equal(_bits(rec.u), _bits(sim.u_applied))
    np.testing.assert_array_equal(_bits(rec.u_age), _bits(sim.u_age))
    assert sim.u_age.max() == 20 and rec.u_applied is None
