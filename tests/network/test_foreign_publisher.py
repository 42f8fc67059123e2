"""Who may command the plant: a publisher of plausible values (u = 0.5 on /u, y = 0 on
/y) joins a realtime run mid-way.  With the default ``stop`` the run ends, naming it,
within a second of its discovery, and none of its samples is used; with ``warn`` the run
goes on and /diagnostics says ERROR while it publishes."""
import time

import numpy as np
import pytest
from std_msgs.msg import Float64

from helpers import Background
from nnac_ros import interface
from nnac_ros.analysis.replay import replay
from nnac_ros.bag import read_bag, verify_bag
from nnac_ros.ros.qos import DATA_QOS

pytestmark = pytest.mark.slow
SCENARIO = "first-order-adaptive"


def _f(v):
    m = Float64()
    m.data = float(v)
    return m


def _statuses(bag, node):
    """(level name, message) of every /diagnostics status of ``node`` in the bag."""
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory

    from nnac_ros.bag.reader import resolve_bag
    from nnac_ros.loop.diagnostics import level_name, node_of
    out = []
    for f in resolve_bag(bag)[1]:
        with open(f, "rb") as fh:
            for _, _, _, msg in make_reader(fh, decoder_factories=[DecoderFactory()]).iter_decoded_messages(
                    topics=["/diagnostics"]):
                for st in msg.status:
                    if node_of(st.name) == node:
                        lev = st.level if isinstance(st.level, int) else st.level[0]
                        out.append((level_name(lev), st.message))
    return out


def _join_midway(peer, tmp_path, topic, value, overrides=()):
    """A 6 s realtime run; 1 s after the plant started, this peer publishes ``value`` on
    ``topic`` every 2 ms until the run ends.  Returns (result, wall time the node under
    test matched the peer's publisher, samples sent)."""
    run = Background(SCENARIO, tmp_path, duration=6.0, overrides=list(overrides))
    peer.spin_for(1.0)                  # (pacing: mid-way into the run)
    pub = peer.node.create_publisher(Float64, topic, DATA_QOS)
    t_matched, sent = None, 0
    while run.thread.is_alive():
        # the first reader matched (the node under test or the recorder: discovered together;
        # a plant that stops at once can end the run before the second one matches the peer)
        if t_matched is None and pub.get_subscription_count() >= 1:
            t_matched = time.time()
        pub.publish(_f(value))
        sent += 1
        peer.spin_for(0.002)
    return run.join(), t_matched, sent


def test_a_foreign_u_publisher_stops_the_run_naming_it(peer, tmp_path):
    res, t_matched, sent = _join_midway(peer, tmp_path, interface.U, 0.5)
    assert res.code == 6, res.reason
    assert "not the paired controller" in res.reason and "nnac_test_peer" in res.reason and "no u of it" in res.reason
    assert t_matched is not None and sent > 0
    bag = res.bag
    assert verify_bag(bag).ok
    prec = read_bag(bag)[interface.PLANT_RECORD]
    t_last = prec.log_time_ns[-1] * 1e-9
    assert t_last - t_matched < 1.0, (t_last - t_matched)    # the run ended within 1 s of the discovery
    assert not np.any(prec.field("u_applied") == 0.5)        # no u of it was integrated
    r = replay(bag)
    # the plant, the reference and the law replay exactly; /u holds the peer's samples too
    assert r.identical or (r.first_difference[0] == interface.U and r.first_difference[2] == 0.5), r.message()


def test_a_foreign_u_publisher_with_warn_is_an_error_while_it_publishes(peer, tmp_path):
    res, t_matched, sent = _join_midway(peer, tmp_path, interface.U, 0.5, ["plant_node.foreign_u=warn"])
    assert res.code == 0, res.reason
    assert t_matched is not None
    st = _statuses(res.bag, "plant_node")
    assert any(lev == "ERROR" and "foreign publisher on /u" in msg and "nnac_test_peer" in msg for lev, msg in st), st
    assert "nnac_test_peer" in " ".join(res.summary.get("foreign_u", []))


def test_a_foreign_y_publisher_stops_the_controller_naming_it(peer, tmp_path):
    res, t_matched, sent = _join_midway(peer, tmp_path, interface.Y, 0.0)
    assert res.code == 6, res.reason
    assert "controller_node" in res.reason and "not the paired plant" in res.reason and "nnac_test_peer" in res.reason
    assert verify_bag(res.bag).ok


def test_a_foreign_y_publisher_with_warn_is_an_error_while_it_publishes(peer, tmp_path):
    res, t_matched, sent = _join_midway(peer, tmp_path, interface.Y, 0.0, ["controller_node.foreign_y=warn"])
    assert res.code == 0, res.reason
    st = _statuses(res.bag, "controller_node")
    assert any(lev == "ERROR" and "foreign publisher on /y" in msg and "nnac_test_peer" in msg for lev, msg in st), st
