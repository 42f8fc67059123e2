"""``/diagnostics``: every node's health as ``diagnostic_msgs/msg/DiagnosticArray``.

What ROS tools look for (rqt_robot_monitor, Foxglove's diagnostics panel, the
diagnostic_aggregator): each node publishes, at 1 Hz on a wall-clock timer of its ordinary
executor (never in the hot loop), one ``DiagnosticStatus`` named ``<node>: <function>``
with a level, a one-line message and key/values (the counters it keeps, the realtime
timing figures).  The machinery is in :class:`nnac_ros.ros.base.NnacNode`; each node only
says what its state is (``diagnostic_status()``).  A node publishes a last status when it
ends, so a run's final state (a divergence, a last invalid input) is on record.

Levels (``diagnostic_msgs/DiagnosticStatus``): OK, WARN (degraded: invalid inputs or
saturation in the last period, a design that fails the paper's conditions, a high share
of stale u), ERROR (the loop is not working: the plant diverged, or applies the safe
input because no u came), STALE (the controller's input y stopped).  A level that
reflects a transient compares the counter with its value one period ago, so it returns
to OK once the condition has cleared.

This module is free of rclpy (``nnac analyze`` uses it): the message is built in
``base``; :func:`worst_levels` reads the statuses out of a bag with ``mcap_ros2``.
"""
from __future__ import annotations

import os
from collections.abc import Mapping

from nnac_ros.interface import DIAGNOSTIC_ARRAY
from nnac_ros.interface import DIAGNOSTICS as TOPIC

TYPE = DIAGNOSTIC_ARRAY     # the message type of TOPIC

PERIOD_S = 1.0

OK, WARN, ERROR, STALE = 0, 1, 2, 3
LEVEL_NAMES = {OK: "OK", WARN: "WARN", ERROR: "ERROR", STALE: "STALE"}
#: severity order for "worst": OK < STALE < WARN < ERROR (STALE says the data is old, not
#: that the node misbehaves; rqt_robot_monitor also ranks it between OK and ERROR)
SEVERITY = {OK: 0, STALE: 1, WARN: 2, ERROR: 3}

#: a realtime plant warns when more than this share of the last period's steps had a stale u
STALE_WARN_SHARE = 0.10
#: the plant's /diagnostics go to ERROR when more than this share of a period's steps had a stale u
STALE_ERROR_SHARE = 0.5


def level_name(level: int) -> str:
    return LEVEL_NAMES.get(int(level), str(int(level)))


def fmt(value) -> str:
    """A key/value's value as text: integers plainly, floats to 6 significant digits."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, int):
        return str(value)
    if isinstance(value, float):
        return f"{value:.6g}"
    return str(value)


class Report:
    """A status being put together: :meth:`add` each condition found; the level is the
    worst one added, the message joins the messages of that level (``ok`` if none)."""

    def __init__(self, ok: str):
        self.ok = ok
        self.level = OK
        self.messages: list[str] = []

    def add(self, level: int, message: str) -> None:
        if SEVERITY[level] > SEVERITY[self.level]:
            self.level, self.messages = level, []
        if level == self.level and level != OK:
            self.messages.append(message)

    def result(self) -> tuple[int, str]:
        return self.level, "; ".join(self.messages) if self.messages else self.ok


class Deltas:
    """Counter increases over the last diagnostics period: :meth:`since` returns how much a
    counter grew since the previous :meth:`commit` (counters start at 0)."""

    def __init__(self):
        self._prev: dict[str, float] = {}
        self._now: dict[str, float] = {}

    def since(self, name: str, value) -> float:
        self._now[name] = value
        return value - self._prev.get(name, 0)

    def commit(self) -> None:
        self._prev.update(self._now)
        self._now.clear()


def node_of(status_name: str) -> str:
    """``plant_node: plant simulation`` -> ``plant_node``."""
    return status_name.split(":", 1)[0].strip()


def worst_levels(bag: str | os.PathLike) -> dict[str, dict]:
    """Per node (from each status's name), the worst level seen on ``/diagnostics`` in a
    bag: ``{node: {"level": "WARN", "message": <the first message at that level>,
    "statuses": <how many statuses the node published>, "last": <its last level>}}``.
    Empty when the bag has no ``/diagnostics`` (simulator bags, bags of older runs)."""
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory

    from nnac_ros.bag.reader import resolve_bag
    _, files, _ = resolve_bag(bag)
    out: dict[str, dict] = {}
    for f in files:
        with open(f, "rb") as fh:
            reader = make_reader(fh, decoder_factories=[DecoderFactory()])
            for _, _, _, msg in reader.iter_decoded_messages(topics=[TOPIC]):
                for st in msg.status:
                    node = node_of(st.name)
                    lev = st.level if isinstance(st.level, int) else st.level[0]    # byte: int or bytes
                    e = out.get(node)
                    if e is None:
                        out[node] = {"level": level_name(lev), "message": st.message, "statuses": 1,
                                     "last": level_name(lev), "_lev": lev}
                        continue
                    e["statuses"] += 1
                    e["last"] = level_name(lev)
                    if SEVERITY.get(lev, 3) > SEVERITY.get(e["_lev"], 3):
                        e.update(level=level_name(lev), message=st.message, _lev=lev)
    for e in out.values():
        del e["_lev"]
    return dict(sorted(out.items()))


def format_worst(levels: Mapping[str, dict]) -> str:
    """One line: ``controller_node OK, plant_node WARN (invalid u ...), ...``."""
    return ", ".join(f"{n} {e['level']}" + (f" ({e['message']})" if e["level"] != "OK" else "")
                     for n, e in levels.items())
