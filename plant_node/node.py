"""plant_node: integrates the plant at Td and publishes y, the state and the true Delta.

lockstep (simulated time): the plant is the clock.  Step k: publish ``/clock`` = t_k,
``/y`` = y_k and the state; wait for u_k on ``/u``; publish Delta_k; integrate
x_(k+1) = RK4(x_k, u_k, Td); go to step k+1.  It runs as fast as the loop allows and
reproduces the offline simulator sample for sample.
realtime: a Td wall-clock timer; each tick integrates with the latest u (zero-order
hold), counts a stale step when no fresh u came since the last y, applies the safe
input u = 0 after ``u_timeout_periods`` periods without u, and publishes y.

Invalid u (non-finite, or |u| > u_bound) is never integrated: the safe input 0 is
applied instead, counted and reported.  The divergence guard ends the run with exit
status 3 and the message "diverged at t = ...".
"""
from __future__ import annotations

import math
import time

import numpy as np
from builtin_interfaces.msg import Time
from rosgraph_msgs.msg import Clock
from std_msgs.msg import Float64, String

from nnac_ros import topics as T
from nnac_ros.core.sim import build_plant, steps_for
from nnac_ros.ros.base import READY_QOS, NnacNode
from nnac_ros.ros.qos import DATA_QOS
from nnac_ros.ros.runner import EXIT_DIVERGED, EXIT_OK, StopNode, run_node

SETTLE_S = 0.3     # after every awaited node is ready, let the remaining matches settle


class PeriodStats:
    """Achieved step periods in a fixed-size histogram (1 us bins up to 100 ms, then an
    overflow bin): exact to 1 us, and constant memory however long the run (soak)."""

    BIN_US = 1.0
    N_BINS = 100_000

    def __init__(self):
        self.hist = np.zeros(self.N_BINS + 1, dtype=np.int64)
        self.max_ms = 0.0
        self.last = None

    def tick(self, now: float) -> None:
        if self.last is not None:
            d_us = (now - self.last) * 1e6
            self.hist[min(int(d_us / self.BIN_US), self.N_BINS)] += 1
            self.max_ms = max(self.max_ms, d_us * 1e-3)
        self.last = now

    @property
    def count(self) -> int:
        return int(self.hist.sum())

    def percentile_ms(self, q: float) -> float:
        c = np.cumsum(self.hist)
        i = int(np.searchsorted(c, q / 100.0 * c[-1]))
        return (i + 0.5) * self.BIN_US * 1e-3

    def error_percentile_ms(self, q: float, target_ms: float) -> float:
        centers = (np.arange(self.hist.size) + 0.5) * self.BIN_US * 1e-3
        err = np.abs(centers - target_ms)
        order = np.argsort(err)
        c = np.cumsum(self.hist[order])
        return float(err[order][int(np.searchsorted(c, q / 100.0 * c[-1]))])


class PlantNode(NnacNode):
    node_name = "plant_node"

    def __init__(self):
        super().__init__()
        p = self.params
        self.sim = build_plant(p)
        self.td = p["td"]
        self.c = p["c"]
        self.K = steps_for(p["duration"], self.td) if p["duration"] > 0 else None
        self.lockstep = p["timing"] == "lockstep"
        self.pub_clock = self.create_publisher(Clock, T.CLOCK_TOPIC, DATA_QOS)
        self.pub_y = self.float_publisher(T.Y)
        self.pub_x = [self.float_publisher(t) for t in T.plant_state_topics(self.sim.plant.n_states)]
        self.pub_delta = self.float_publisher(T.PLANT_DELTA)
        self.pub_stale = self.float_publisher(T.PLANT_STALE)
        self.pub_invalid = self.float_publisher(T.PLANT_INVALID_U)
        self.pub_p99 = self.float_publisher(T.PLANT_PERIOD_P99)
        self.pub_diverged = self.float_publisher(T.PLANT_DIVERGED)
        self.sub_u = self.fast_subscription(Float64, T.U, self._on_u, DATA_QOS)
        self.ready = set()
        self.create_subscription(String, T.READY, self._on_ready, READY_QOS)
        self.started = False
        self.awaiting_u = False
        self.u_held = 0.0
        self.fresh_u = False
        self.no_u_periods = 0
        self.n_stale = 0
        self.n_invalid_u = 0
        self.n_safe = 0
        self.n_extra_u = 0
        self.periods = PeriodStats()
        self._warn_t = 0.0
        self._multi_pub_warned = False
        self._start_at = None
        self._t_wall0 = None
        self._t_end = None
        self._progress_every = max(1, int(round(1.0 / self.td)))
        self._start_timer = self.wall_timer(0.02, self._check_start)

    # -- start-up ---------------------------------------------------------------
    def _on_ready(self, msg):
        if msg.data not in self.ready:
            self.ready.add(msg.data)
            self.get_logger().info(f"{msg.data} is ready")

    def _check_start(self):
        if self.started:
            return
        waiting = [n for n in self.params["wait_for"] if n not in self.ready]
        if waiting or (self.params["wait_for"] and self.sub_u.get_publisher_count() < 1):
            return
        # every output must be matched by the recorder (when recording) before step 0
        outs = [(self.pub_y, 1 if "controller_node" in self.params["wait_for"] else 0)] + [
            (p, 0) for p in self.pub_x + [self.pub_delta, self.pub_stale, self.pub_invalid, self.pub_p99,
                                         self.pub_diverged]]
        if self.lockstep:
            outs.append((self.pub_clock, 1 if "reference_node" in self.params["wait_for"] else 0))
        if not self.outputs_matched(outs):
            return
        now = time.monotonic()
        if self._start_at is None:
            self._start_at = now + SETTLE_S
            return
        if now < self._start_at:
            return
        self._start_timer.cancel()
        self.started = True
        self._t_wall0 = time.perf_counter()
        self.get_logger().info(f"starting: {self.params['timing']}, "
                               f"{self.K if self.K is not None else 'unbounded'} steps of {self.td * 1e3:g} ms")
        if self.lockstep:
            self._emit()
        else:
            self._emit()
            self.fast_timer(self.td, self._on_tick)
        self.wall_timer(1.0, self._publish_counters)

    # -- one step ----------------------------------------------------------------
    def _emit(self):
        """Publish step k: /clock (lockstep), y_k, x_k."""
        k = self.sim.k
        if self.lockstep:
            ns = int(round(k * self.td * 1e9))
            self.pub_clock.publish(Clock(clock=Time(sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000)))
        m = Float64()
        m.data = self.sim.output()
        self.pub_y.publish(m)
        for pub, v in zip(self.pub_x, self.sim.x):
            m = Float64()
            m.data = v
            pub.publish(m)
        self.awaiting_u = True
        if k and k % self._progress_every == 0:
            print(f"PROGRESS t={k * self.td:.3f} of={self.K * self.td if self.K else 0:.3f}", flush=True)

    def _safe_u(self, u: float) -> float:
        if math.isfinite(u) and abs(u) <= self.params["u_bound"]:
            return u
        self.n_invalid_u += 1
        now = time.monotonic()
        if now - self._warn_t > 1.0:
            self._warn_t = now
            self.get_logger().warning(f"invalid u = {u!r} (non-finite or |u| > u_bound = {self.params['u_bound']}):"
                                      f" applying the safe input u = 0; {self.n_invalid_u} invalid so far")
        return 0.0

    def _advance(self, u: float):
        """Publish Delta_k, integrate to k+1, check the guard and the end."""
        m = Float64()
        m.data = self.sim.modelling_error(u, self.c)
        self.pub_delta.publish(m)
        self.sim.step(u)
        if self.sim.diverged:
            self._t_end = time.perf_counter()
            self.publish_float(self.pub_diverged, self.sim.t)
            self._publish_counters()
            raise StopNode(EXIT_DIVERGED, f"plant_node: diverged at t = {self.sim.t:.3f} s "
                           f"(state {tuple(round(v, 4) for v in self.sim.x)} non-finite or beyond "
                           f"divergence_bound = {self.params['divergence_bound']})")
        if self.K is not None and self.sim.k >= self.K:
            self._t_end = time.perf_counter()
            self._publish_counters()
            raise StopNode(EXIT_OK, "")

    def _on_u(self, msg):
        if not self._multi_pub_warned and self.sub_u.get_publisher_count() > 1:
            self._multi_pub_warned = True
            self.get_logger().error(f"{self.sub_u.get_publisher_count()} publishers on {T.U}: only one "
                                    "controller may command the plant")
        u = self._safe_u(msg.data)
        if self.lockstep:
            if not self.awaiting_u:
                self.n_extra_u += 1      # a u with no y outstanding: not this loop's
                return
            self.awaiting_u = False
            self._advance(u)
            self._emit()
        else:
            self.u_held = u
            self.fresh_u = True

    def _on_tick(self):
        self.periods.tick(time.perf_counter())
        if self.fresh_u:
            self.no_u_periods = 0
        else:
            self.n_stale += 1
            self.no_u_periods += 1
            if self.no_u_periods == self.params["u_timeout_periods"]:
                self.get_logger().warning(f"no u for {self.no_u_periods} periods: applying the safe input u = 0")
        u = self.u_held if self.no_u_periods < self.params["u_timeout_periods"] else 0.0
        if u == 0.0 and self.no_u_periods >= self.params["u_timeout_periods"]:
            self.n_safe += 1
        self.fresh_u = False
        self._advance(u)
        self._emit()

    # -- reporting -----------------------------------------------------------------
    def period_stats(self) -> dict:
        ps = self.periods
        if ps.count < 2:
            return {}
        return {"median_ms": ps.percentile_ms(50), "p99_ms": ps.percentile_ms(99), "max_ms": ps.max_ms,
                "p99_error_ms": ps.error_percentile_ms(99, self.td * 1e3)}

    def _publish_counters(self):
        self.publish_float(self.pub_stale, self.n_stale)
        self.publish_float(self.pub_invalid, self.n_invalid_u)
        st = self.period_stats()
        if st:
            self.publish_float(self.pub_p99, st["p99_ms"])

    def on_exit(self, context_ok):
        if not self.started:
            return
        if context_ok:
            self._publish_counters()
        wall = (self._t_end or time.perf_counter()) - self._t_wall0
        k = self.sim.k
        line = (f"SUMMARY steps={k} t={k * self.td:.3f} wall={wall:.3f} steps_per_s={k / wall if wall else 0:.1f} "
                f"invalid_u={self.n_invalid_u} extra_u={self.n_extra_u}")
        if not self.lockstep:
            st = self.period_stats()
            line += (f" stale={self.n_stale} fresh_pct={100.0 * (1 - self.n_stale / max(k, 1)):.3f} safe={self.n_safe}"
                     + "".join(f" period_{a}={b:.4f}" for a, b in st.items()))
        print(line, flush=True)


def main(args=None) -> int:
    return run_node(PlantNode, args)
