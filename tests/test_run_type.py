"""One run type: the simulator, the bag loader and the replay give the same
:class:`~nnac_ros.core.run.Run`, and for a lockstep network run the same arrays."""
from pathlib import Path

import numpy as np
import pytest

from nnac_ros import interface
from nnac_ros.analysis import load_run
from nnac_ros.core.run import Run
from nnac_ros.core.sim import simulate
from nnac_ros.replay import bag_scenario, replay

SAMPLES = Path(__file__).resolve().parents[1] / "bags" / "samples"
ARRAYS = ("t", "y", "ref", "u", "x", "delta", "u_age")


def _bits(a):
    return np.ascontiguousarray(a, dtype=np.float64).view(np.int64)


def _assert_same_arrays(a: Run, b: Run):
    for name in ARRAYS:
        np.testing.assert_array_equal(_bits(getattr(a, name)), _bits(getattr(b, name)), err_msg=name)
    assert list(a.diag) == list(b.diag) == list(interface.CONTROLLER_DIAG)
    for name in interface.CONTROLLER_DIAG:
        assert a.diag[name] is not None and b.diag[name] is not None, name
        np.testing.assert_array_equal(_bits(a.diag[name]), _bits(b.diag[name]), err_msg=f"diag[{name}]")


@pytest.mark.parametrize("sample", ["robust-lockstep-4s", "smc-lockstep-4s"])
def test_simulator_bag_and_replay_give_one_run_type_with_equal_arrays(sample):
    bag = SAMPLES / sample
    sim, rec, rep = simulate(bag_scenario(bag)), load_run(bag), replay(bag).run
    assert type(sim) is type(rec) is type(rep) is Run
    assert (sim.r, sim.timing, sim.td, sim.steps) == (rec.r, rec.timing, rec.td, rec.steps) == \
        (rep.r, rep.timing, rep.td, rep.steps)
    _assert_same_arrays(sim, rec)
    _assert_same_arrays(rep, rec)
    np.testing.assert_array_equal(_bits(sim.e), _bits(rec.e))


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
