"""/diagnostics: one DiagnosticStatus per node at 1 Hz (what `ros2 topic echo /diagnostics
--once` shows during a launch, here read by an rclpy subscriber), levels that follow the
node's state (a fault injected turns it WARN, and it is OK again once the fault is over),
recorded in the bag in the layout rosbag2 writes (decoded by rosbags and mcap_ros2), and
the worst level per node in `nnac analyze`."""
import json
import math
import re
import subprocess
import sys
from pathlib import Path

import pytest
from diagnostic_msgs.msg import DiagnosticArray
from std_msgs.msg import Float64

from helpers import Background
from nnac_ros import interface
from nnac_ros.bag import DEFINITIONS, TYPE_HASHES
from nnac_ros.loop import diagnostics as D
from nnac_ros.ros.qos import DATA_QOS

ROOT = Path(__file__).resolve().parents[2]
NODES = ("plant_node", "controller_node", "reference_node", "recorder_node")


def _level(st) -> int:
    return st.level if isinstance(st.level, int) else st.level[0]


class Statuses:
    """Every /diagnostics status a test subscriber receives, per node, in order."""

    def __init__(self, node):
        self.by_node: dict[str, list] = {}
        node.create_subscription(DiagnosticArray, D.TOPIC, self._on, DATA_QOS)

    def _on(self, msg):
        for st in msg.status:
            self.by_node.setdefault(D.node_of(st.name), []).append(
                (_level(st), st.name, st.message, {kv.key: kv.value for kv in st.values}))

    def summary(self):
        return {n: [(D.level_name(s[0]), s[2]) for s in v] for n, v in self.by_node.items()}

    def levels(self, node):
        return [s[0] for s in self.by_node.get(node, [])]


def _share(pkg_type: str) -> Path:
    import diagnostic_msgs
    share = Path(diagnostic_msgs.__file__).resolve().parents[4] / "share"
    if not (share / "diagnostic_msgs").is_dir():       # (a layout with python under lib/pythonX.Y)
        share = Path(sys.prefix) / "share"
    pkg, name = pkg_type.split("/")[0], pkg_type.split("/")[-1]
    return share / pkg / "msg" / f"{name}"


def _rosbag2_text(root: str) -> str:
    """The ros2msg text rosbag2 (MessageDefinitionCache::get_full_text) writes for
    ``root``, from the installed .msg files: root text, then each dependency depth first
    in sorted order, ``'=' * 80`` + ``MSG: pkg/Type``; comments and blank lines dropped as
    in nnac's DEFINITIONS."""
    seen = set()

    def strip(text):
        lines = [re.sub(r"\s*#.*$", "", ln).strip() for ln in text.splitlines()]
        return "".join(ln + "\n" for ln in lines if ln)

    def deps(text, pkg):
        out = set()
        for ln in text.splitlines():
            m = re.match(r"^\s*([A-Za-z0-9_/]+)(?:\[[^\]]*\])?\s+", ln)
            if m and m.group(1) not in ("bool", "byte", "char", "float32", "float64", "int8", "uint8", "int16",
                                        "uint16", "int32", "uint32", "int64", "uint64", "string"):
                t = m.group(1)
                out.add(t if "/" in t else f"{pkg}/{t}")
        return sorted(out)

    def rec(t):
        pkg = t.split("/")[0]
        text = _share(t).with_suffix(".msg").read_text()
        out = strip(text)
        for d in deps(text, pkg):
            if d not in seen:
                seen.add(d)
                out += "\n" + "=" * 80 + "\nMSG: " + d + "\n" + rec(d)
        return out
    return rec(root)


def test_definition_and_hash_are_the_installed_ones():
    assert DEFINITIONS[D.TYPE] == _rosbag2_text(D.TYPE)
    desc = json.loads(_share(D.TYPE).with_suffix(".json").read_text())
    hashes = {h["type_name"]: h["hash_string"] for h in desc["type_hashes"]}
    assert TYPE_HASHES[D.TYPE] == hashes[D.TYPE]


def test_report_levels_and_deltas():
    r = D.Report("fine")
    assert r.result() == (D.OK, "fine")
    r.add(D.WARN, "a")
    r.add(D.STALE, "s")         # less severe than WARN: dropped
    r.add(D.WARN, "b")
    assert r.result() == (D.WARN, "a; b")
    r.add(D.ERROR, "e")
    assert r.result() == (D.ERROR, "e")
    d = D.Deltas()
    assert d.since("n", 3) == 3
    d.commit()
    assert d.since("n", 3) == 0 and d.since("n", 5) == 2
    d.commit()
    assert d.since("n", 5) == 0


def _decode_bag(bag):
    """The /diagnostics of a bag decoded by rosbags and by mcap_ros2: lists of
    (name, level, {key: value}) per message, in bag order."""
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory
    from rosbags.highlevel import AnyReader
    a = []
    with AnyReader([Path(bag)]) as r:
        conns = [c for c in r.connections if c.topic == D.TOPIC]
        assert conns and conns[0].msgtype == D.TYPE
        for c, _, raw in r.messages(connections=conns):
            m = r.deserialize(raw, c.msgtype)
            a += [(s.name, _level(s), {kv.key: kv.value for kv in s.values}) for s in m.status]
    b = []
    for f in sorted(Path(bag).glob("*.mcap")):
        with open(f, "rb") as fh:
            for _, ch, _, m in make_reader(fh, decoder_factories=[DecoderFactory()]).iter_decoded_messages(
                    topics=[D.TOPIC]):
                assert ch.metadata["topic_type_hash"] == TYPE_HASHES[D.TYPE]
                b += [(s.name, _level(s), {kv.key: kv.value for kv in s.values}) for s in m.status]
    return a, b


@pytest.mark.slow
def test_launch_publishes_a_status_per_node_and_records_it(peer, tmp_path):
    seen = Statuses(peer.node)
    # 12 s: the lockstep run steps for about 3 s, longer than this peer may take to discover
    # a new node (its periodic announcement), so statuses published during the run reach it
    run = Background("first-order-adaptive", tmp_path, mode="lockstep", duration=12.0)
    # `ros2 topic echo /diagnostics --once` during the launch: a status from every node
    peer.spin_until(lambda: all(seen.by_node.get(n) for n in NODES), 30,
                    lambda: f"a status from every node; seen: {seen.summary()}")
    res = run.join()
    assert res.code == 0, res.reason
    # the last status is the run's final state: every step counted (taken now: the
    # subscriber's queue held it while the test waited for the launcher)
    peer.spin_until(lambda: all(seen.by_node[n][-1][3]["steps"] == "6000" for n in ("plant_node", "controller_node")),
                    10, lambda: f"the final statuses (steps = 6000); seen: {seen.summary()}")
    names = {n: seen.by_node[n][-1][1] for n in NODES}
    assert names == {"plant_node": "plant_node: plant simulation",
                     "controller_node": "controller_node: adaptive controller",
                     "reference_node": "reference_node: reference generator",
                     "recorder_node": "recorder_node: rosbag2 recorder"}
    keys = {"plant_node": {"steps", "t", "invalid_u", "extra_u"},
            "controller_node": {"steps", "invalid_inputs", "saturated", "y_timeout", "design"},
            "reference_node": {"samples"}, "recorder_node": {"recorded", "topics"}}
    for n in NODES:
        assert keys[n] <= set(seen.by_node[n][-1][3]), (n, seen.by_node[n][-1])
        assert set(seen.levels(n)) == {D.OK}, (n, seen.by_node[n])
    assert seen.by_node["controller_node"][-1][3]["design"] == "passes"
    # recorded, in the layout both readers decode, with the same content
    a, b = _decode_bag(res.bag)
    assert a == b and {D.node_of(name) for name, _, _ in a} == set(NODES)
    assert [s for s in a if s[0].startswith("plant_node")][-1][2]["steps"] == "6000"
    p = subprocess.run([sys.executable, "-m", "nnac_ros.cli", "analyze", res.bag, "--json"], cwd=ROOT,
                       capture_output=True, text=True, timeout=120)
    assert p.returncode == 0, p.stderr
    worst = json.loads(p.stdout)["diagnostics"]
    assert {n: e["level"] for n, e in worst.items()} == {n: "OK" for n in NODES}
    assert worst["plant_node"]["statuses"] >= 2


@pytest.mark.slow
def test_injected_faults_turn_the_level_warn_and_back(peer, tmp_path):
    """Bad values on /u (plant) and /yd (controller) during a run: the plant's and the
    controller's status go WARN in the period that saw them, and OK again after.  Lockstep,
    so that no level depends on the machine's load (a realtime plant on a busy machine
    warns about stale u, rightly); the run is stopped once both have been seen."""
    node = peer.node
    seen = Statuses(node)
    pub_yd = node.create_publisher(Float64, interface.YD, DATA_QOS)
    # the peer's /u is a second publisher: foreign_u = warn lets the run go on (ERROR while it is there)
    run = Background("first-order-adaptive", tmp_path, mode="lockstep", duration=600.0,
                     overrides=["plant_node.foreign_u=warn"])

    def stepping_ok(n):
        return any(lev == D.OK and int(kv.get("steps", "0")) > 0 for lev, _, _, kv in seen.by_node.get(n, []))

    peer.spin_until(lambda: stepping_ok("plant_node") and stepping_ok("controller_node"), 30,
                    lambda: f"plant and controller stepping, level OK; seen: {seen.summary()}")
    before = {n: len(seen.by_node[n]) for n in ("plant_node", "controller_node")}
    pub_u = node.create_publisher(Float64, interface.U, DATA_QOS)
    peer.spin_until(lambda: pub_u.get_subscription_count() >= 2, 20, "the peer's /u matched (plant, recorder)")
    for v in (math.nan, math.inf, 1e12) * 2:
        pub_u.publish(Float64(data=v))
        pub_yd.publish(Float64(data=v))
        peer.spin_once(0.02)

    node.destroy_publisher(pub_u)       # the foreign publisher leaves: the plant's ERROR for it clears

    def warned_then_ok(n):
        lv = seen.levels(n)[before[n]:]
        bad = [i for i, v in enumerate(lv) if v in (D.WARN, D.ERROR)]
        return bad and D.OK in lv[bad[0]:]

    peer.spin_until(lambda: warned_then_ok("plant_node") and warned_then_ok("controller_node"), 30,
                    lambda: f"WARN then OK from plant and controller; seen: {seen.summary()}")
    run.la.request_stop()
    res = run.join()
    assert res.code == 130, res.reason          # (stopped as by Ctrl-C)
    plant = seen.by_node["plant_node"][before["plant_node"]:]
    warn = next(s for s in plant if s[0] in (D.WARN, D.ERROR) and "invalid u in the last period" in s[2])
    assert int(warn[3]["invalid_u"]) >= 1
    after = plant[plant.index(warn) + 1:]
    assert any(s[0] == D.OK and s[3]["invalid_u"] == warn[3]["invalid_u"] for s in after)  # counter kept, level cleared
    ctrl = seen.by_node["controller_node"][before["controller_node"]:]
    warn = next(s for s in ctrl if s[0] == D.WARN)
    assert "invalid inputs in the last period" in warn[2] and int(warn[3]["invalid_inputs"]) >= 1
    after = ctrl[ctrl.index(warn) + 1:]
    assert any(s[0] == D.OK and s[3]["invalid_inputs"] == warn[3]["invalid_inputs"] for s in after)
    worst = D.worst_levels(res.bag)
    pw = worst["plant_node"]        # invalid u (WARN), or the foreign publisher (ERROR) if a status saw it
    msg = pw["message"]
    assert pw["level"] in ("WARN", "ERROR") and ("invalid u" in msg or "foreign publisher" in msg), pw
    assert worst["controller_node"]["level"] == "WARN"
    assert worst["reference_node"]["level"] == "OK" and worst["recorder_node"]["level"] == "OK"


@pytest.mark.slow
def test_realtime_plant_reports_its_timing(peer, tmp_path):
    """In realtime the plant's status carries the timing figures of /plant/timing (the
    level depends on the machine's load here: not asserted)."""
    seen = Statuses(peer.node)
    run = Background("first-order-adaptive", tmp_path, mode="realtime", duration=3.0)
    res = run.join()
    assert res.code == 0, res.reason
    peer.spin_until(lambda: seen.by_node.get("plant_node") and seen.by_node["plant_node"][-1][3]["steps"] == "1500",
                    10, lambda: f"the plant's final status (steps = 1500); seen: {seen.summary()}")
    kv = seen.by_node["plant_node"][-1][3]
    for key in ("fresh_pct", "stale", "longest_stale_run", "safe", "sampling_error_p99_ms", "latency_median_ms",
                "latency_p99_ms", "period_p99_ms", "in_timeout"):
        assert key in kv, (key, kv)
    assert 0.0 <= float(kv["fresh_pct"]) <= 100.0 and kv["timing"] == "realtime"
    assert int(kv["stale"]) == round(1500 * (1 - float(kv["fresh_pct"]) / 100))


@pytest.mark.slow
def test_divergence_and_a_failed_design_in_the_worst_levels(diverged_linear_run):
    """The linear scenario diverges at t = 1.34 s (lockstep, well within the first second
    of wall time; the run is shared with test_faults.py): the plant's final status is
    ERROR; its design fails the paper's conditions, so the controller reports WARN
    throughout."""
    res = diverged_linear_run
    assert res.code == 3, res.reason
    worst = D.worst_levels(res.bag)
    assert worst["plant_node"]["level"] == "ERROR" and "diverged at t = 1.340 s" in worst["plant_node"]["message"]
    assert worst["plant_node"]["last"] == "ERROR"
    assert worst["controller_node"]["level"] == "WARN" and "design fails" in worst["controller_node"]["message"]
