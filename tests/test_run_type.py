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
