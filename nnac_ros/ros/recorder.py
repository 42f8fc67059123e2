"""recorder_node: records every topic of the network to a rosbag2 bag (MCAP storage).

It subscribes (raw, no deserialisation) to the topics the scenario implies -- /clock,
the reference, y, u, the per-step records of the plant and the controller and the fault
counters -- plus any further Float64, Float64MultiArray or Clock topic that appears on
the graph, and
writes the serialized messages as they arrive.  It
announces readiness on ``/nnac/ready`` once every expected topic is matched, so the
plant starts only when nothing can be missed.  SIGINT/SIGTERM finalise the bag
(summary, statistics, metadata.yaml); the file is flushed every ``flush_period`` so a
SIGKILL loses at most the open chunk (``nnac bag recover`` restores the rest).
Log times: in lockstep, the simulated time of the step a message belongs to for the
loop's streams (``/y``, ``/plant/record``, ``/u``, ``/controller/record``, the reference:
the (k+1)-th message of the writer, by its publication sequence number, is step k's, at
t_k = k Td: in lockstep every writer of these publishes one sample per step from step 0),
of the ``/clock`` message itself for ``/clock``, and for every other topic the simulated
time of the latest ``/clock`` received (the plant publishes it every ``clock_every`` steps
and the recorder takes in batches, so that one may be some steps late; analysis aligns
lockstep bags by index); in realtime, the system time at receipt.

``ros2 run nnac_ros recorder_node --ros-args -p output:=bags/run1`` or ``nnac record``.
"""
from __future__ import annotations

import json
import struct
import sys
import time

from diagnostic_msgs.msg import DiagnosticArray
from rosgraph_msgs.msg import Clock
from std_msgs.msg import Float64, Float64MultiArray, String

from nnac_ros import interface
from nnac_ros.bag import BagWriter, TopicInfo, check_output_dir
from nnac_ros.bag.metadata import NETWORK_QOS
from nnac_ros.interface import EXIT_PARAMS
from nnac_ros.loop import diagnostics
from nnac_ros.ros.base import NnacNode
from nnac_ros.ros.fastloop import POLL_PERIOD_S
from nnac_ros.ros.qos import RECORDER_QOS
from nnac_ros.ros.runner import StopNode, run_node
from nnac_ros.runtime import lines

REPORT_MIN_S = 0.02     # the launcher's progress line at most this often
_CLOCK = struct.Struct("<iI")   # builtin_interfaces/Time after the 4-byte CDR header
TYPES = {interface.FLOAT64: Float64, interface.CLOCK: Clock, interface.STRING: String,
         interface.DIAGNOSTIC_ARRAY: DiagnosticArray, interface.FLOAT64_ARRAY: Float64MultiArray}


def _plant_environment(params_text: str) -> dict:
    """The plant's ``environment`` (its engine's version, its model's hash) from the run's
    parameters file, as this host resolves it (the launcher's nodes share the host), without
    building the plant; ``{}`` when the file does not tell."""
    import yaml

    from nnac_ros.core.plugins import plant_environment
    from nnac_ros.core.scenario import Scenario
    try:
        pp = Scenario("params_file", None, yaml.safe_load(params_text) or {}, nodes=()).params()["plant_node"]
    except (ValueError, yaml.YAMLError, AttributeError):
        return {}
    return plant_environment(pp["plant"], pp)


class RecorderNode(NnacNode):
    node_name = "recorder_node"
    diagnostic_function = "rosbag2 recorder"

    def __init__(self):
        super().__init__()
        self.loop.take_in_batches(POLL_PERIOD_S)     # the recorder does not wake for each message
        p = self.params
        if not p["output"]:
            raise StopNode(EXIT_PARAMS, "recorder_node: parameter 'output' (bag directory) is required")
        try:
            check_output_dir(p["output"])
        except ValueError as exc:
            raise StopNode(EXIT_PARAMS, str(exc)) from None
        self.expected = interface.network_topics(p["relative_degree"], p["timing"])
        self.gating = {t for t, _ in self.expected} - set(interface.STATUS_TOPICS)
        custom = {interface.BAG_TIMING_MODE: p["timing"], interface.BAG_TD: repr(p["td"]),
                  interface.BAG_RELATIVE_DEGREE: str(p["relative_degree"]), interface.BAG_PLANT: p["plant"],
                  interface.BAG_WRITTEN_BY: "nnac_ros recorder_node",
                  interface.BAG_ENVIRONMENT: interface.environment_json()}
        if p["duration"] > 0:
            custom[interface.BAG_DURATION] = repr(float(p["duration"]))
        if p["params_file"]:
            try:
                with open(p["params_file"]) as f:
                    custom[interface.BAG_PARAMS] = f.read()
            except OSError as exc:
                raise StopNode(EXIT_PARAMS, f"recorder_node: parameter 'params_file' = {p['params_file']!r}: "
                               f"{exc.strerror or exc}") from None
            env = _plant_environment(custom[interface.BAG_PARAMS])
            if env:
                custom[interface.BAG_PLANT_ENVIRONMENT] = json.dumps(env, sort_keys=True)
        self.bag = BagWriter(p["output"], custom_data=custom)
        self.subs = {}
        self._timing = None
        self.lockstep = p["timing"] == "lockstep"
        self._now_ns = 0
        #: the loop's streams, whose publication sequence numbers go into the bag (BAG_SEQUENCES)
        self.sequenced = {interface.Y, interface.U, interface.PLANT_RECORD, interface.CONTROLLER_RECORD,
                          *interface.reference_topics(p["relative_degree"])}
        self.sequences = {}
        #: lockstep: stamped at their step's simulated time (the writers count steps from 0)
        self.step_stamped = ({interface.Y, interface.PLANT_RECORD, interface.U, interface.CONTROLLER_RECORD,
                              *interface.reference_topics(p["relative_degree"])} if self.lockstep else set())
        self._td = p["td"]
        for name, typ in self.expected:
            self._subscribe(name, typ)
        self._ready = False
        self._reported_total, self._reported_at = -1, 0.0
        self._ready_timer = self.wall_timer(0.02, self._check_ready)
        self.wall_timer(0.5, self._discover)
        self.wall_timer(p["flush_period"], self.bag.flush)
        self.wall_timer(0.1, self._report)

    def after_take(self):
        """After each batch (every ``POLL_PERIOD_S``): progress for the launcher, at most
        every ``REPORT_MIN_S`` and only when the count grew, so that it sees the recorder
        catch up with the run's end within a batch or two, not a slow turn (0.1 s) later."""
        total = sum(self.bag.counts.values())
        now = time.monotonic()
        if total != self._reported_total and now - self._reported_at >= REPORT_MIN_S:
            self._report()

    def _report(self):
        """Progress for the launcher, which stops the recorder only once it has caught up."""
        c = self.bag.counts
        total = sum(c.values())
        self._reported_total, self._reported_at = total, time.monotonic()
        lines.emit(interface.RECORDED, interface.RECORDER_NODE, y=c.get(interface.Y, 0),
                   plant_record=c.get(interface.PLANT_RECORD, 0), total=total,
                   data=total - c.get(diagnostics.TOPIC, 0))     # data: without /diagnostics

    def diagnostic_status(self):
        """/diagnostics: the messages recorded (the recorder has no fault state of its own)."""
        c = self.bag.counts
        total = sum(c.values())
        kv = {"recorded": total, "topics": len(c), "y": c.get(interface.Y, 0), "bag": str(self.bag.path)}
        recent = int(self.diag_since("total", total))
        return diagnostics.OK, f"{total} messages recorded ({recent} in the last period)", kv

    def _subscribe(self, name: str, typ: str) -> None:
        self.bag.add_topic(TopicInfo(name, typ, NETWORK_QOS))
        write = self.bag.write
        if name == interface.CLOCK_TOPIC:
            def cb(data):
                # log time in lockstep = the simulated time carried by /clock itself
                sec, nsec = _CLOCK.unpack_from(data, 4)
                self._now_ns = sec * 1_000_000_000 + nsec
                write(interface.CLOCK_TOPIC, data, self._now_ns)
        elif name == interface.PLANT_TIMING:
            def cb(data, now=time.time_ns):
                write(interface.PLANT_TIMING, data, now())
                self._timing = data        # the last summary goes into custom_data (BAG_TIMING)
        elif self.lockstep:
            def cb(data, name=name):
                write(name, data, self._now_ns)
        else:
            def cb(data, name=name, now=time.time_ns):
                write(name, data, now())
        if name in self.sequenced:          # the loop's streams: which samples the bag holds
            seqs = self.sequences[name] = [0, 0, []]

            if name in self.step_stamped:
                def cb(data, seq, name=name, td=self._td):
                    write(name, data, int(round((seq - 1) * td * 1e9)))     # as the plant's /clock of step k

            def with_seq(data, seq, _cb=cb, seqs=seqs, by_seq=name in self.step_stamped):
                if seqs[0] == 0:
                    seqs[0] = seq
                elif seq != seqs[1] + 1 and seq > seqs[1]:
                    seqs[2].append((seqs[1] + 1, seq - 1))      # never delivered to the recorder
                seqs[1] = max(seqs[1], seq)
                if by_seq:
                    _cb(data, seq)
                else:
                    _cb(data)
            self.subs[name] = self.fast_subscription(TYPES[typ], name, with_seq, RECORDER_QOS, raw=True,
                                                     with_info=True)
            return
        self.subs[name] = self.fast_subscription(TYPES[typ], name, cb, RECORDER_QOS, raw=True)

    def _discover(self):
        taken = set(self.subs) | {s.topic_name for s in self.subs.values()}     # (remapped names too)
        for name, types in self.get_topic_names_and_types():
            if name not in taken and len(types) == 1 \
                    and types[0] in (interface.FLOAT64, interface.CLOCK, interface.FLOAT64_ARRAY) \
                    and not name.startswith("/nnac/"):      # the network's own handshakes
                self._subscribe(name, types[0])

    def _check_ready(self):
        if all(self.subs[t].get_publisher_count() >= 1 for t in self.gating):
            self._ready_timer.cancel()
            self.announce_ready()

    def on_exit(self, context_ok):
        self.bag.custom_data[interface.BAG_SEQUENCES] = json.dumps(
            {t: [a, b, [list(g) for g in gaps]] for t, (a, b, gaps) in self.sequences.items() if a})
        if self._timing is not None:
            from nnac_ros.bag.messages import decode_string
            self.bag.custom_data[interface.BAG_TIMING] = decode_string(self._timing)
        self.bag.close()
        total = sum(self.bag.counts.values())
        lines.emit(interface.SUMMARY, interface.RECORDER_NODE, recorded=total, bag=str(self.bag.path))


def main(args=None) -> int:
    return run_node(RecorderNode, args, drain_on_signal=True)


if __name__ == "__main__":
    sys.exit(main())
