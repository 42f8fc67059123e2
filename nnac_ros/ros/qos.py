"""QoS profiles of the network (documented in the README).

Every data topic is reliable, volatile, keep-last with a depth that covers the
reference's lead and bursts: in lockstep mode a lost or overwritten sample would break
determinism, and in realtime mode the depth only bounds memory.  ``/clock`` uses the
same reliable profile (a lockstep run must never skip a step)."""
from __future__ import annotations

from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

DATA_DEPTH = 1000       # publisher history bounds how far a (recording) reader may lag
RECORDER_DEPTH = 100000     # a whole 20 s lockstep run per topic: a recorder behind loses nothing

DATA_QOS = QoSProfile(reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.VOLATILE,
                      history=HistoryPolicy.KEEP_LAST, depth=DATA_DEPTH)
RECORDER_QOS = QoSProfile(reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.VOLATILE,
                          history=HistoryPolicy.KEEP_LAST, depth=RECORDER_DEPTH)
