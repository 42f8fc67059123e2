"""What a node prints on stdout: protocol lines for its launcher, or lines for a person.

``nnac launch`` reads the nodes' ``PROGRESS``, ``RECORDED`` and ``SUMMARY`` lines
(``KIND {json}``, :func:`nnac_ros.interface.format_line`) and asks for them explicitly:
it sets ``NNAC_MACHINE_LINES=1`` (:data:`nnac_ros.interface.MACHINE_LINES_VAR`) in every
node's environment.  A node started by hand, without that variable, prints the same
facts as sentences instead: the plant's progress at every :data:`PROGRESS_EVERY_S` seconds
of simulated time and its result at the end, the recorder's count every
:data:`RECORDED_EVERY_S` seconds of wall time and the bag it wrote at the end.

The nodes call :func:`emit` where they would print a protocol line.  Imports no rclpy.
"""
from __future__ import annotations

import time

from nnac_ros import interface
from nnac_ros.runtime import settings

#: a node started by hand reports its progress this often (simulated seconds)
PROGRESS_EVERY_S = 5.0
#: and the recorder its count this often (wall seconds)
RECORDED_EVERY_S = 5.0

_last: dict[str, float] = {}


def machine_lines(environ=None) -> bool:
    """True when the launcher asked for protocol lines (``NNAC_MACHINE_LINES=1``)."""
    return settings.machine_lines(environ)


def _ms(fields: dict, key: str) -> str:
    v = fields.get(key)
    return f"{v:.3f} ms" if isinstance(v, (int, float)) else "-"


def human_line(kind: str, who: str, fields: dict) -> str | None:
    """The sentence a person sees for protocol line ``kind`` of node ``who`` (None: say
    nothing now, e.g. progress between two reports)."""
    if kind == interface.PROGRESS:
        t, of = float(fields.get("t", 0.0)), float(fields.get("of", 0.0))
        due = (t + 1e-9) // PROGRESS_EVERY_S           # at each multiple of PROGRESS_EVERY_S
        if due <= _last.get(kind, 0.0):
            return None
        _last[kind] = due
        return f"{who}: t = {t:.3f} s" + (f" of {of:.3f} s" if of else " (runs until stopped)")
    if kind == interface.RECORDED:
        now = time.monotonic()
        if now - _last.get(kind, -1e300) < RECORDED_EVERY_S:
            return None
        _last[kind] = now
        return f"{who}: {int(fields.get('total', 0)):,} messages recorded ({int(fields.get('y', 0)):,} of /y)"
    if kind != interface.SUMMARY:
        raise ValueError(f"protocol line kind {kind!r}; allowed: {', '.join(interface.LINE_KINDS)}")
    if "bag" in fields:           # the recorder's
        bag = fields["bag"]
        return (f"{who}: {int(fields.get('recorded', 0)):,} messages recorded in {bag}; "
                f"see the run with: nnac analyze {bag}")
    wall = float(fields.get("wall", 0.0))
    line = (f"{who}: done, {int(fields.get('steps', 0))} steps, t = {float(fields.get('t', 0.0)):.3f} s "
            f"in {wall:.2f} s wall ({float(fields.get('steps_per_s', 0.0)):,.0f} steps/s); "
            f"invalid u {int(fields.get('invalid_u', 0))}, u with no y outstanding {int(fields.get('extra_u', 0))}")
    if "fresh_pct" in fields:
        line += (f"; fresh u {float(fields['fresh_pct']):.2f} % of steps, longest stale run "
                 f"{int(fields.get('longest_stale_run', 0))}, safe input {int(fields.get('safe', 0))} steps, "
                 f"sampling error p99 {_ms(fields, 'sampling_error_p99_ms')}, "
                 f"y->u latency p99 {_ms(fields, 'latency_p99_ms')}")
    return line


def emit(kind: str, who: str, /, **fields) -> None:
    """Print protocol line ``kind`` with ``fields`` for the launcher when it asked for
    them (:func:`machine_lines`), else the sentence of :func:`human_line` (if any now),
    prefixed by the node's name ``who``."""
    if machine_lines():
        line = interface.format_line(kind, **fields)
    else:
        line = human_line(kind, who, fields)
        if line is None:
            return
    print(line, flush=True)
