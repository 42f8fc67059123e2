"""Progress of long work on stderr: a tqdm bar on a terminal, a few plain lines otherwise.

One helper for every long command (``reproduce``, ``montecarlo``, ``sweep``, ``soak``,
``bench``)::

    with Progress("montecarlo robust", unit="run") as p:
        for k, row in enumerate(rows, 1):
            p(k, total)             # done so far, out of total

When stderr is a terminal the bar is redrawn in place; when it is not (a log file, CI,
a pipe) a line ``  <label>: <done>/<total> <unit>s`` is printed at most ``lines`` times
(every ``total / lines``) and at the end, so that a study of thousands of runs writes
tens of lines, not thousands.  :meth:`Progress.say` prints a message without breaking
the bar.  The commands' ``--progress bar|lines|off`` (or ``NNAC_PROGRESS``,
:data:`nnac_ros.runtime.settings.PROGRESS`) forces the style; a bad value is refused
(:class:`~nnac_ros.interface.UsageError`) naming the allowed ones.
"""
from __future__ import annotations

import math
import sys

from nnac_ros.runtime import settings

STYLE_VAR = settings.PROGRESS.name
STYLES = settings.PROGRESS_STYLES


def _style(stream) -> str:
    forced = settings.progress_style()
    if forced is not None:
        return forced
    try:
        return "bar" if stream.isatty() else "lines"
    except (AttributeError, ValueError):   # a closed or unusual stream
        return "lines"


class Progress:
    """``progress(done, total)``: a callable that shows how far a piece of work is.

    Parameters
    ----------
    label : str
        What is being done (``"montecarlo robust"``).
    total : float, optional
        How much there is to do; may also be given (or changed) with each call.
    unit : str
        The unit counted (``"run"``, ``"s"``, ``"benchmark"``).
    lines : int
        Plain style: at most this many intermediate lines.
    stream : file, optional
        Where to write (default: ``sys.stderr`` at the time of the call).
    """

    def __init__(self, label: str, total: float | None = None, unit: str = "run", lines: int = 20,
                 stream=None):
        self.label = label
        self.total = total
        self.unit = unit
        self.lines = max(1, int(lines))
        self.stream = stream if stream is not None else sys.stderr
        self.style = _style(self.stream)
        self.done = 0
        self._bar = None
        self._next_line = None
        self._closed = False

    # -- the callable --------------------------------------------------------------
    def __call__(self, done: float, total: float | None = None) -> None:
        if total is not None:
            self.total = total
        self.done = done
        if self.style == "off" or self._closed:
            return
        if self.style == "bar":
            self._draw_bar()
        else:
            self._maybe_line()

    def update(self, n: float = 1) -> None:
        """Count ``n`` more done."""
        self(self.done + n)

    def _draw_bar(self) -> None:
        if self._bar is None:
            from tqdm import tqdm
            self._bar = tqdm(total=self.total, desc=self.label, unit=self.unit, file=self.stream,
                             leave=False, dynamic_ncols=True)
        if self.total is not None and self._bar.total != self.total:
            self._bar.total = self.total
        self._bar.n = min(self.done, self.total) if self.total else self.done
        self._bar.refresh()

    def _maybe_line(self) -> None:
        total = self.total
        if total is None or not total > 0:
            return
        step = total / self.lines
        if self._next_line is None:
            self._next_line = step
        finished = self.done >= total
        if self.done + 1e-12 < self._next_line and not finished:
            return
        while self._next_line <= self.done + 1e-12:
            self._next_line += step
        shown = min(self.done, total)
        self._print(f"  {self.label}: {self._num(shown)}/{self._num(total)} {self._units(total)}")
        if finished:
            self._closed = True

    def _units(self, n) -> str:
        return self.unit if (self.unit == "s" or n == 1) else self.unit + "s"

    @staticmethod
    def _num(v) -> str:
        return f"{v:.0f}" if isinstance(v, float) and not math.isnan(v) else str(v)

    def _print(self, msg: str) -> None:
        print(msg, file=self.stream, flush=True)

    # -- messages and end ------------------------------------------------------------
    def say(self, msg: str, file=None) -> None:
        """A line of text (to ``file``, default the progress stream) above the bar."""
        file = self.stream if file is None else file
        if self._bar is not None:
            self._bar.write(msg, file=file)
        else:
            print(msg, file=file, flush=True)

    def close(self) -> None:
        if self._bar is not None:
            self._bar.close()
            self._bar = None
        self._closed = True

    def __enter__(self) -> "Progress":
        return self

    def __exit__(self, *exc) -> None:
        self.close()
