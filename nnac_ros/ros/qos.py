"""The network's QoS profiles as rclpy ``QoSProfile`` objects.  They are defined, as
plain data, in :mod:`nnac_ros.interface` (``DATA_QOS``, ``LOOP_RT_QOS``,
``RECORDER_QOS``, ``READY_QOS``: why each is what it is is written there); this module only translates."""
from __future__ import annotations

from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

from .. import interface

_RELIABILITY = {"reliable": ReliabilityPolicy.RELIABLE, "best_effort": ReliabilityPolicy.BEST_EFFORT,
                "system_default": ReliabilityPolicy.SYSTEM_DEFAULT}
_DURABILITY = {"volatile": DurabilityPolicy.VOLATILE, "transient_local": DurabilityPolicy.TRANSIENT_LOCAL,
               "system_default": DurabilityPolicy.SYSTEM_DEFAULT}
_HISTORY = {"keep_last": HistoryPolicy.KEEP_LAST, "keep_all": HistoryPolicy.KEEP_ALL,
            "system_default": HistoryPolicy.SYSTEM_DEFAULT}


def profile(q: interface.Qos) -> QoSProfile:
    """The rclpy profile of an :class:`nnac_ros.interface.Qos`."""
    return QoSProfile(reliability=_RELIABILITY[q.reliability], durability=_DURABILITY[q.durability],
                      history=_HISTORY[q.history], depth=q.depth)


DATA_QOS = profile(interface.DATA_QOS)
LOOP_RT_QOS = profile(interface.LOOP_RT_QOS)
RECORDER_QOS = profile(interface.RECORDER_QOS)
READY_QOS = profile(interface.READY_QOS)


def loop_reader_qos(timing: str) -> QoSProfile:
    """The QoS a loop reader asks for: reliable in lockstep (every step, in order), best
    effort in realtime (the newest sample; a lost one is never waited for)."""
    return DATA_QOS if timing == "lockstep" else LOOP_RT_QOS
