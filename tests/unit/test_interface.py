"""The contracts of nnac_ros.interface: protocol lines round-trip, old bags' custom_data
keys are read under the current ones, and a simulated bag declares the QoS and the keys
a recording does."""
import math
import subprocess
import sys

import numpy as np
import pytest
import yaml

from nnac_ros import interface as I


def test_protocol_lines_round_trip():
    fields = {"steps": 2000, "t": 4.0, "wall": 1.25, "fresh_pct": float("nan"), "ages": {"0": 1990, "1": 10},
              "n": np.int64(3), "x": np.float64(0.5), "bag": "bags/a b"}
    line = I.format_line(I.SUMMARY, **fields)
    assert "\n" not in line and line.startswith("SUMMARY {")
    kind, got = I.parse_line(line + "\n")
    assert kind == I.SUMMARY and got["steps"] == 2000 and got["ages"] == {"0": 1990, "1": 10}
    assert got["n"] == 3 and got["x"] == 0.5 and got["bag"] == "bags/a b" and math.isnan(got["fresh_pct"])
    assert I.parse_line(I.format_line(I.PROGRESS, t=1.0, of=4.0)) == (I.PROGRESS, {"t": 1.0, "of": 4.0})
    for other in ("", "SUMMARY steps=3", "PROGRESS", "[INFO] [1.0] [plant_node]: SUMMARY {}", "RECORDED {bad"):
        assert I.parse_line(other) is None, other
    with pytest.raises(ValueError, match="kind"):
        I.format_line("DONE")


def test_old_custom_data_keys_are_read_under_the_current_ones():
    old_rec = {"timing": "realtime", "td": "0.002", "relative_degree": "2", "plant": "paper",
               "recorded_by": "nnac_ros recorder_node"}
    c = I.read_custom_data(old_rec)
    assert (c[I.BAG_TIMING_MODE], c[I.BAG_TD], c[I.BAG_RELATIVE_DEGREE], c[I.BAG_PLANT]) == \
        ("realtime", "0.002", "2", "paper")
    old_sim = I.read_custom_data({"nnac.scenario": "robust", "nnac.td": "0.002"})
    assert old_sim[I.BAG_TIMING_MODE] == "lockstep" and old_sim[I.BAG_TD] == "0.002"
    assert I.read_custom_data({I.BAG_TIMING_MODE: "realtime", "timing": "lockstep"})[I.BAG_TIMING_MODE] == "realtime"
    assert I.read_custom_data(None) == {}


def test_node_lists_agree():
    assert I.NODES[0] == I.RECORDER_NODE and I.NODES[-1] == I.PLANT_NODE     # start order: the plant last
    assert set(I.NODE_MODULES) == set(I.NODE_ENTRY_POINTS) == set(I.NODES)
    assert set(I.network_topics(2, "realtime")) - set(I.network_topics(2)) == {(I.PLANT_TIMING, I.STRING)}


def test_interface_imports_nothing_of_the_project():
    code = ("import sys, nnac_ros.interface; bad = sorted(m for m in sys.modules if m.startswith(('rclpy', 'numpy'))"
            " or (m.startswith('nnac_ros.') and m != 'nnac_ros.interface')); assert not bad, bad")
    subprocess.run([sys.executable, "-c", code], check=True)


def test_a_simulated_bag_declares_what_a_recording_does(tmp_path):
    from nnac_ros.bag import write_sim_bag
    from nnac_ros.bag.metadata import NETWORK_QOS, load_metadata
    from nnac_ros.core import Scenario, simulate
    bag = write_sim_bag(tmp_path / "sim", simulate(Scenario.load("robust"), 0.02))
    info = load_metadata(bag)
    for t in info["topics_with_message_count"]:
        assert t["topic_metadata"]["offered_qos_profiles"] == yaml.safe_load(NETWORK_QOS), t["topic_metadata"]["name"]
    assert yaml.safe_load(NETWORK_QOS)[0]["depth"] == I.DATA_QOS.depth
    c = info["custom_data"]
    for key in (I.BAG_TIMING_MODE, I.BAG_TD, I.BAG_RELATIVE_DEGREE, I.BAG_DURATION, I.BAG_WRITTEN_BY):
        assert key in c, key
    assert c[I.BAG_TIMING_MODE] == "lockstep" and float(c[I.BAG_TD]) == 0.002
