"""A short version of the soak run (the 10-minute one is `nnac soak`): realtime with
recording, memory of every process flat after the warm-up, every step in the bag."""
from nnac_ros.studies.soak import soak


def test_short_soak(tmp_path):
    out = soak(duration=24.0, baseline=8.0, scenario="first-order-adaptive", bag=str(tmp_path / "soak"),
               sample_every=2.0)
    assert out["code"] == 0, out["reason"]
    assert set(out["processes"]) == {"plant_node", "controller_node", "reference_node", "recorder_node"}
    for name, p in out["processes"].items():
        assert p["growth_pct"] <= 10.0, (name, p)
    assert out["bag"]["whole"] and not out["bag"]["lost_y"], out["bag"]
    assert out["bag"]["per_step_counts"]["/y"] == 12000
