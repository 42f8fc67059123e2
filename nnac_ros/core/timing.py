"""Network timing as data: which u the plant applies at each step, and statistics of it.

In a realtime run the controller answers every ``y_j`` with ``u_j`` (in order), and at
the end of step k the plant integrates ``x_(k+1) = RK4(x_k, u_applied_k, Td)`` with
the latest u it has received: ``u_applied_k = u_(k - a_k)``, the **age** ``a_k >= 0``
counted in periods (0 = the answer to this step's y arrived in time, as in lockstep).
Before any u has arrived (``k - a_k < 0``) the plant holds 0; after
``u_timeout_periods`` periods without a fresh u it applies its ``u_timeout_action``
(:class:`InputPolicy`: hold the last u, apply 0, or stop).

A :class:`TimingModel` holds ``a_k`` and the steps where 0 was applied instead, so the
offline simulator (:func:`nnac_ros.core.sim.simulate`) reproduces a realtime run given
its timing, and Monte Carlo studies can inject synthetic timing faults:

* ``stale`` P: each step, with probability P, the fresh u is missed (the previous u is
  held one period longer);
* outages ``T:N:hold`` / ``T:N:zero``: from t = T, N consecutive steps with no fresh
  u, holding the last u or applying 0;
* a recorded pattern (``nnac montecarlo --timing-from BAG``).

Also: fixed-size histograms for per-step wall-clock figures (period, sampling error,
latency) with O(1) cost per sample, for the realtime plant node.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from nnac_ros.interface import UsageError

OUTAGE_MODES = ("hold", "zero")


@dataclass(frozen=True)
class Outage:
    """N consecutive steps from t = ``start`` [s] without a fresh u."""

    start: float
    steps: int
    mode: str = "hold"

    @classmethod
    def parse(cls, text: str) -> "Outage":
        """``T:N:hold`` or ``T:N:zero`` (T seconds >= 0, N steps >= 1)."""
        parts = text.split(":")
        if len(parts) != 3:
            raise UsageError(f"--outage {text!r}: expected T:N:hold or T:N:zero (start [s], steps, mode)")
        try:
            start, steps = float(parts[0]), int(parts[1])
        except ValueError:
            raise UsageError(f"--outage {text!r}: T must be a number of seconds and N a whole number of "
                             "steps") from None
        if not (math.isfinite(start) and start >= 0):
            raise UsageError(f"--outage {text!r}: start T must be >= 0 s")
        if steps < 1:
            raise UsageError(f"--outage {text!r}: N must be >= 1 step")
        if parts[2] not in OUTAGE_MODES:
            raise UsageError(f"--outage {text!r}: mode must be one of {', '.join(OUTAGE_MODES)}")
        return cls(start, steps, parts[2])


@dataclass(frozen=True)
class TimingModel:
    """Per step k: the age ``ages[k]`` of the u the plant applies, and ``zero[k]``
    where it applies 0 instead.  Steps beyond the arrays are on time (age 0)."""

    ages: np.ndarray
    zero: np.ndarray

    def __post_init__(self):
        a = np.asarray(self.ages, dtype=np.int64)
        z = np.asarray(self.zero, dtype=bool)
        if a.ndim != 1 or z.shape != a.shape:
            raise ValueError("timing model: ages and zero must be 1-D arrays of the same length")
        if a.size and a.min() < 0:
            raise ValueError("timing model: ages must be >= 0")
        object.__setattr__(self, "ages", a)
        object.__setattr__(self, "zero", z)

    @classmethod
    def synthetic(cls, steps: int, td: float, stale: float = 0.0, outages=(), seed: int = 0,
                  timeout_periods: int | None = None) -> "TimingModel":
        """Random isolated misses with probability ``stale`` (``default_rng(seed)``),
        then the ``outages`` on top; with ``timeout_periods`` (the plant's
        ``u_timeout_periods``) the safe input 0 is applied once a held u is that old,
        as the realtime plant does."""
        if not 0.0 <= stale < 1.0:
            raise UsageError(f"--stale must be in [0, 1), got {stale}")
        miss = np.random.default_rng(seed).random(steps) < stale if stale > 0 else np.zeros(steps, bool)
        zero = np.zeros(steps, bool)
        for o in outages:
            k0 = int(round(o.start / td))
            miss[k0:k0 + o.steps] = True
            if o.mode == "zero":
                zero[k0:k0 + o.steps] = True
        ages = ages_from_misses(miss)
        if timeout_periods is not None:
            zero |= ages >= timeout_periods
        return cls(ages, zero)

    @classmethod
    def recorded(cls, ages, timeout_periods: int, action: str) -> "TimingModel":
        """A realtime bag's age pattern under the plant's ``u_timeout_action`` of that
        run: with zero, 0 was applied where the age reached ``u_timeout_periods``; with
        hold, the last u was held (nothing replaced); with stop, the run ended there, so
        the recorded pattern ends there too (nothing replaced)."""
        if action not in TIMEOUT_ACTIONS:
            raise UsageError(f"u_timeout_action {action!r}; allowed: {', '.join(TIMEOUT_ACTIONS)}")
        a = np.asarray(ages, dtype=np.int64)
        return cls(a, a >= timeout_periods if action == "zero" else np.zeros(a.shape, bool))

    def at(self, k: int) -> tuple[int, bool]:
        if k < self.ages.size:
            return int(self.ages[k]), bool(self.zero[k])
        return 0, False


def ages_from_misses(miss) -> np.ndarray:
    """Age per step when the steps flagged in ``miss`` get no fresh u: 0 on a fresh
    step, one more than the step before on a missed one."""
    miss = np.asarray(miss, bool)
    idx = np.arange(miss.size)
    last_fresh = np.maximum.accumulate(np.where(miss, -1, idx)) if miss.size else idx
    return idx - last_fresh       # before any fresh step: k + 1 (no u yet, the plant holds 0)


def age_summary(ages) -> dict:
    """Fresh-u share, longest run of stale steps and the histogram of ages."""
    a = np.asarray(ages, dtype=np.int64)
    if a.size == 0:
        return {"steps": 0, "fresh_pct": float("nan"), "longest_stale_run": 0, "age_histogram": {}}
    stale = a > 0
    longest = 0
    if stale.any():
        # run lengths of consecutive stale steps
        edges = np.diff(np.concatenate(([0], stale.astype(np.int8), [0])))
        longest = int((np.flatnonzero(edges == -1) - np.flatnonzero(edges == 1)).max())
    vals, counts = np.unique(a, return_counts=True)
    return {"steps": int(a.size), "fresh_pct": 100.0 * float((~stale).mean()), "longest_stale_run": longest,
            "age_histogram": {int(v): int(c) for v, c in zip(vals, counts)}}


class Histogram:
    """Non-negative durations in fixed bins (``bin_us`` wide up to ``max_ms``, then one
    overflow bin): O(1) per sample, constant memory for any run length, percentiles
    exact to one bin."""

    def __init__(self, bin_us: float = 5.0, max_ms: float = 200.0):
        self.bin_s = bin_us * 1e-6
        self.n_bins = int(round(max_ms * 1e3 / bin_us))
        self.hist = np.zeros(self.n_bins + 1, dtype=np.int64)
        self.count = 0
        self.max_s = 0.0

    def add(self, seconds: float) -> None:
        if seconds < 0:
            seconds = -seconds
        i = int(seconds / self.bin_s)
        self.hist[i if i < self.n_bins else self.n_bins] += 1
        self.count += 1
        if seconds > self.max_s:
            self.max_s = seconds

    def percentile_ms(self, q: float) -> float:
        """The q-th percentile [ms], as the centre of its bin (the max if it overflows)."""
        if not self.count:
            return float("nan")
        c = np.cumsum(self.hist)
        i = int(np.searchsorted(c, q / 100.0 * self.count))
        if i >= self.n_bins:
            return self.max_s * 1e3
        return min((i + 0.5) * self.bin_s, self.max_s) * 1e3

    def summary(self) -> dict:
        """median, p99 and max [ms]."""
        if not self.count:
            return {}
        return {"median_ms": self.percentile_ms(50), "p99_ms": self.percentile_ms(99), "max_ms": self.max_s * 1e3}


#: what the realtime plant applies once its u is lost (``u_timeout_action``)
TIMEOUT_ACTIONS = ("hold", "zero", "stop")


class InputPolicy:
    """The realtime plant's input policy: a zero-order hold of the latest u, and what
    to do once it is lost.

    The plant is told, for each u that arrives, the index j of the y it answers (from the
    controller's record, or an estimate for a controller that sends none: the newest y
    published when it arrived).  At the end of step k it applies the latest u, of age
    ``k - j`` periods (``k + 1`` before any u arrived, when it holds 0).  Once the age
    reaches ``timeout_periods`` the u counts as lost and ``action`` applies:

    * ``hold``: go on holding the last u;
    * ``zero``: apply the safe input 0 until a fresh u comes;
    * ``stop``: end the run at once.

    With ``hold`` or ``zero``, an age of ``stop_periods`` (> 0) ends the run too.  A u
    that comes back is applied at once: the loop resumes within the period.
    """

    def __init__(self, timeout_periods: int, action: str = "hold", stop_periods: int = 0):
        if action not in TIMEOUT_ACTIONS:
            raise UsageError(f"u_timeout_action {action!r}; allowed: {', '.join(TIMEOUT_ACTIONS)}")
        self.timeout = int(timeout_periods)
        self.action = action
        self.stop_periods = int(stop_periods)
        self.j = -1           # index of the y that the latest u answers
        self.u = 0.0

    def receive(self, u: float, j: int) -> bool:
        """A u answering ``y_j`` arrived; False (and ignored) if it is not newer than the
        one held."""
        if j <= self.j:
            return False
        self.u, self.j = u, j
        return True

    def apply(self, k: int) -> tuple[float, int, bool, bool]:
        """(u to integrate over step k, its age, replaced by the safe 0, stop the run)."""
        age = k - self.j
        stop = self.stop_periods > 0 and age >= self.stop_periods and self.action != "stop"
        if age >= self.timeout:
            if self.action == "stop":
                return self.u if self.j >= 0 else 0.0, age, False, True
            if self.action == "zero":
                return 0.0, age, True, stop
        return (self.u if self.j >= 0 else 0.0), age, False, stop


#: the groups of the printed u-age histogram [periods]: 0, 1, 2-4, 5-24, >= 25
AGE_GROUPS = ((0, 0), (1, 1), (2, 4), (5, 24), (25, None))


def group_ages(hist: dict) -> dict[str, int]:
    """An age histogram ``{age: steps}`` (keys int or str, ``">1000"`` for the overflow)
    grouped as :data:`AGE_GROUPS`: ``{"0": n, "1": n, "2-4": n, "5-24": n, ">=25": n}``
    (empty groups left out)."""
    out: dict[str, int] = {}
    for key, n in hist.items():
        a = int(str(key).lstrip(">"))
        for lo, hi in AGE_GROUPS:
            if a >= lo and (hi is None or a <= hi):
                label = str(lo) if lo == hi else (f">={lo}" if hi is None else f"{lo}-{hi}")
                out[label] = out.get(label, 0) + int(n)
                break
    order = [str(lo) if lo == hi else (f">={lo}" if hi is None else f"{lo}-{hi}") for lo, hi in AGE_GROUPS]
    return {g: out[g] for g in order if g in out}


class TimingStats:
    """What a realtime run's timing was, accumulated per step at O(1) cost.

    * ages of the applied u: fresh share, histogram, longest run of stale steps;
    * sampling error ``|t_k - t_0 - k Td|`` of each step's sampling instant;
    * achieved period between consecutive steps;
    * y -> u latency: from publishing ``y_j`` to receiving the ``u_j`` that answers it.
    """

    MAX_AGE = 1000

    def __init__(self, td: float):
        self.td = td
        self.ages = np.zeros(self.MAX_AGE + 2, dtype=np.int64)   # last bin: older
        self.steps = 0
        self.stale_run = 0
        self.longest_stale_run = 0
        self.n_safe = 0
        self.sampling = Histogram()
        self.period = Histogram()
        self.latency = Histogram()
        self._last_t = None

    def step(self, late: float, now: float, age: int, safe: bool) -> None:
        """One step: sampled ``late`` seconds after its grid instant ``t_0 + k Td``, at
        ``now`` (any monotonic clock, for the period), with a u of ``age`` periods."""
        self.sampling.add(late)
        if self._last_t is not None:
            self.period.add(now - self._last_t)
        self._last_t = now
        self.ages[age if age <= self.MAX_AGE else self.MAX_AGE + 1] += 1
        self.steps += 1
        self.n_safe += safe
        if age > 0:
            self.stale_run += 1
            if self.stale_run > self.longest_stale_run:
                self.longest_stale_run = self.stale_run
        else:
            self.stale_run = 0

    def summary(self) -> dict:
        n = self.steps
        nz = np.flatnonzero(self.ages)
        out = {"steps": n, "fresh_pct": 100.0 * self.ages[0] / n if n else float("nan"),
               "stale": int(n - self.ages[0]), "longest_stale_run": self.longest_stale_run, "safe": self.n_safe,
               "age_histogram": {(str(int(i)) if i <= self.MAX_AGE else f">{self.MAX_AGE}"): int(self.ages[i])
                                 for i in nz}}
        for name, h in (("sampling_error", self.sampling), ("period", self.period), ("latency", self.latency)):
            for key, v in h.summary().items():
                out[f"{name}_{key}"] = v
        return out
