"""The loop on two hosts through an impaired link (``nnac bench impair``; the tests in
``tests/netns/test_impair.py`` run the same cases once each).

The rig (:mod:`nnac_ros.bench.netrig`): the controller on host b, the plant, the reference
and the recorder on host a, realtime.  Cases:

========== =============================================================
none       the link as it is
loss1      1 % of the UDP packets lost each way (nftables)
loss5      5 % lost each way
part100ms  the link down for 100 ms at t = 5 s
part2s     the link down for 2 s at t = 5 s
cap1mbit   each way capped at 1 Mbit/s (tc tbf)
restart    the controller stopped (SIGINT) at t = 5 s and started again,
           resuming from the checkpoint it wrote at exit
restart-cold  the same, the new controller from the law's initial state
========== =============================================================

The restart cases run ``RESTART_SCENARIO`` (the relative-degree-1 plant, adaptive) with
``plant_node.u_stop_periods=0``: a new controller process needs seconds to start and join,
and the paper's plant does not survive 2 s of held u (docs/networks.md, "A loop on a real
network"); with it the plant's policy ends the run, as it should.

Per run: how it ended (``survived``, ``diverged``, ``stopped``: the plant's input policy
ended it, ``refused``: the start barrier refused the link), the fresh-u share, the
longest stale run, after a partition or a restart the periods from the link (or the
controller) coming back to the first fresh u, how long the launcher took to end after
the plant's last line, and whether the bag verifies.
"""
from __future__ import annotations

import os
import queue
import signal
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

import numpy as np

from nnac_ros.bench.netrig import Rig
from nnac_ros.interface import UsageError

CASES = ("none", "loss1", "loss5", "part100ms", "part2s", "cap1mbit", "restart", "restart-cold")
RESTART_SCENARIO = "first-order-adaptive"
EVENT_AT_S = 5.0


class _Stream:
    """A process's output lines, read in a thread, each with its arrival time."""

    def __init__(self, proc: subprocess.Popen):
        self.proc = proc
        self.lines: list[tuple[float, str]] = []
        self.q: queue.Queue = queue.Queue()
        self.t = threading.Thread(target=self._read, daemon=True)
        self.t.start()

    def _read(self):
        for line in self.proc.stdout:
            item = (time.monotonic(), line.rstrip("\n"))
            self.lines.append(item)
            self.q.put(item)
        self.q.put(None)

    def wait_for(self, pred, timeout: float):
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            try:
                item = self.q.get(timeout=max(0.01, end - time.monotonic()))
            except queue.Empty:
                return None
            if item is None:
                return None
            if pred(item[1]):
                return item
        return None

    def text(self) -> str:
        return "\n".join(ln for _, ln in self.lines)


def _launch_args(scenario: str, duration: float, sets=()) -> list[str]:
    out = ["--scenario", scenario, "--mode", "realtime", "--duration", str(duration)]
    for s in sets:
        out += ["--set", s]
    return out


def impair_run(case: str, workdir: Path, duration: float = 20.0, scenario: str = "robust", domain_id: int | None = None,
               sets=()) -> dict:
    """One run of ``case`` on a fresh rig; see the module doc for what it returns.

    Long because the rig's set-up, the impairment's timeline and the checks of the bag
    read as one script, in the order they happen."""
    if case not in CASES:
        raise UsageError(f"impairment {case!r}; allowed: {', '.join(CASES)}")
    from nnac_ros.analysis.runs import load_run
    from nnac_ros.bag import verify_bag
    from nnac_ros.interface import EXIT_DIVERGED, EXIT_LINK, EXIT_NO_INPUT
    from nnac_ros.runtime.env import domain_id_from_env, pick_domain_id
    workdir = Path(workdir)
    workdir.mkdir(parents=True, exist_ok=True)
    did = domain_id if domain_id is not None else domain_id_from_env()
    did = did if did is not None else pick_domain_id()
    bag = workdir / "bag"
    ckpt = workdir / "controller.ckpt.npz"
    restart = case.startswith("restart")
    if restart:
        scenario = RESTART_SCENARIO
        sets = list(sets) + ["plant_node.u_stop_periods=0"]
    # the controller's host records nothing itself, but the rig's recorder must see its first
    # records (a restarted controller's too): recording=true makes it wait for that match
    ctrl_sets = list(sets) + ["all.recording=true"] + ([f"controller_node.checkpoint={ckpt}"] if restart else [])
    rig_sets = list(sets)
    out: dict = {"case": case, "scenario": scenario, "duration": duration}
    events: dict = {}
    with Rig(f"{os.getpid() % 10000}{case[:2]}") as rig:
        if case.startswith("loss"):
            rig.loss(int(case[4:]))
        elif case == "cap1mbit":
            rig.rate(1000)
        ctrl = _Stream(rig.launch("b", did, *_launch_args(scenario, duration, ctrl_sets), "--only", "controller_node",
                                  "--no-bag"))
        plant = _Stream(rig.launch("a", did, *_launch_args(scenario, duration, rig_sets), "--only", "reference_node",
                                   "plant_node", "recorder_node", "--bag", str(bag)))
        t_event = None
        ctrl2 = None
        try:
            if case.startswith("part") or restart:
                # the launcher's progress line at t = 5 s of the run
                got = plant.wait_for(lambda ln: ln.startswith(f"t = {EVENT_AT_S:.3f}"), duration + 90)
                if got is not None:
                    t_event = time.time()
                    if case == "part100ms":
                        rig.partition(0.1)
                    elif case == "part2s":
                        rig.partition(2.0)
                    else:
                        ctrl.proc.send_signal(signal.SIGINT)
                        ctrl.proc.wait(timeout=30)
                        from nnac_ros.core.checkpoint import read_checkpoint
                        if ckpt.exists():       # (the new controller overwrites it when it ends)
                            out["w_norm_checkpoint"] = float(read_checkpoint(ckpt).state["last"][6])
                        resume = [f"controller_node.resume_from={ckpt}"] if case == "restart" else []
                        ctrl2 = _Stream(rig.launch("b", did, *_launch_args(scenario, duration, ctrl_sets + resume),
                                                   "--only", "controller_node", "--no-bag"))
                        events["up"] = time.time()      # the new controller's process started
            plant.proc.wait(timeout=duration + 120)
            t_exit = time.monotonic()
            plant.t.join(timeout=5)
            rig.join_events()
            events.update(rig.events)
        finally:
            for s in (ctrl, ctrl2):
                if s is not None and s.proc.poll() is None:
                    s.proc.send_signal(signal.SIGINT)
                    try:
                        s.proc.wait(timeout=30)
                    except subprocess.TimeoutExpired:
                        s.proc.kill()
            if plant.proc.poll() is None:
                plant.proc.kill()
    code = plant.proc.returncode
    out["code"] = code
    out["outcome"] = {0: "survived", EXIT_DIVERGED: "diverged", EXIT_NO_INPUT: "stopped",
                      EXIT_LINK: "refused"}.get(code, f"failed ({code})")
    text = plant.text()
    out["message"] = next((ln for ln in reversed(text.splitlines()) if ln.startswith("nnac launch:")), "")
    plant_lines = [t for t, ln in plant.lines if ln.startswith(("plant:", "[plant_node] plant_node:", "plant_node:"))
                   or "diverged at" in ln or "stopped at" in ln or "refusing to start" in ln]
    out["launcher_after_plant_s"] = (t_exit - plant_lines[0]) if plant_lines else None
    out["log"] = text[-4000:]
    out["controller_log"] = ctrl.text()[-3000:] + ("\n--- restarted ---\n" + ctrl2.text()[-3000:] if ctrl2 else "")
    if bag.exists() and any(bag.glob("*.mcap")):
        v = verify_bag(str(bag))
        out["bag_ok"] = bool(v.ok)
        out["bag_problems"] = [str(p) for p in getattr(v, "problems", [])][:5]
        try:
            run = load_run(bag)
        except Exception as exc:  # noqa: BLE001  (report what the bag allows)
            out["analysis_error"] = str(exc)
            return out
        ages = run.u_age[np.isfinite(run.u_age)] if run.u_age is not None else np.zeros(0)
        out["steps"] = int(run.steps)
        out["fresh_pct"] = float(100.0 * np.mean(ages == 0)) if ages.size else None
        stale = ages > 0
        runs, cur = [], 0
        for s in stale:
            cur = cur + 1 if s else 0
            runs.append(cur)
        out["longest_stale_run"] = int(max(runs, default=0))
        if t_event is not None:
            back = events.get("up", t_event)
            k_back = int(np.searchsorted(run.log_time_ns, int(back * 1e9)))
            fresh_after = np.flatnonzero(ages[k_back:] == 0)
            out["resumed_after_periods"] = int(fresh_after[0]) if fresh_after.size else None
            out["event_step"] = int(np.searchsorted(run.log_time_ns, int(t_event * 1e9)))
        if restart:
            from nnac_ros.bag import read_bag
            from nnac_ros.core import Scenario
            from nnac_ros.core.sim import build_controller
            crec = read_bag(bag).get("/controller/record")
            if crec is not None and len(crec.values):
                steps, w = crec.field("y_step"), crec.field("w_norm")
                # the new controller's first record: the first after a gap of the restart's length in the steps
                gaps = np.flatnonzero(np.diff(steps) > 100)
                if gaps.size:
                    i = int(gaps[0]) + 1
                    out["w_norm_before_restart"] = float(w[i - 1])
                    out["w_norm_after_restart"] = float(w[i])
            sc = Scenario.load(scenario, list(sets)).params()["controller_node"]
            out["w_norm_initial"] = float(build_controller(sc).last.w_norm)
    return out


def bench_impair(runs: int = 1, duration: float = 20.0, scenario: str = "robust", cases=CASES, out=print,
                 progress=None, domain_id: int | None = None) -> dict:
    """``runs`` runs of every case (in ``domain_id``, default ``ROS_DOMAIN_ID``, else a free
    one per run); one line per run and a table of the medians."""
    from nnac_ros.bench.netrig import unavailable
    why = unavailable(need_nft=True)
    if why:
        raise SystemExit(f"nnac bench impair: {why}")
    rows = []
    total = runs * len(cases)
    with tempfile.TemporaryDirectory(prefix="nnac_bench_impair_") as tmp:
        for case in cases:
            for i in range(runs):
                r = impair_run(case, Path(tmp) / f"{case}{i}", duration, scenario, domain_id=domain_id)
                r.pop("log", None)
                r.pop("controller_log", None)
                rows.append(r)
                out(f"{case} run {i + 1}/{runs}: {r['outcome']}, fresh u {_f(r.get('fresh_pct'))} %, longest stale "
                    f"run {r.get('longest_stale_run')}, resumed after {r.get('resumed_after_periods', '-')} periods, "
                    f"launcher ended {_f(r.get('launcher_after_plant_s'))} s after the plant, bag verifies: "
                    f"{r.get('bag_ok')}" + ("" if r["code"] == 0 else f"  [{r['message']}]"))
                if progress:
                    progress(len(rows), total)
    table = {}
    for case in cases:
        rs = [r for r in rows if r["case"] == case]
        fresh = [r["fresh_pct"] for r in rs if r.get("fresh_pct") is not None]
        table[case] = {"runs": len(rs), "outcomes": {o: sum(r["outcome"] == o for r in rs) for o in
                                                    sorted({r["outcome"] for r in rs})},
                       "fresh_pct_median": float(np.median(fresh)) if fresh else None,
                       "fresh_pct_min": min(fresh) if fresh else None,
                       "longest_stale_run_max": max((r.get("longest_stale_run") or 0 for r in rs), default=0)}
        t = table[case]
        out(f"{case:10s} {t['outcomes']}  fresh u median {_f(t['fresh_pct_median'])} % (min {_f(t['fresh_pct_min'])}), "
            f"longest stale run {t['longest_stale_run_max']}")
    return {"runs": runs, "duration": duration, "scenario": scenario, "table": table, "rows": rows}


def _f(v, nd: int = 2) -> str:
    return "n/a" if v is None or v != v else f"{v:.{nd}f}"


if __name__ == "__main__":
    import json
    res = impair_run(sys.argv[1], Path(sys.argv[2]), float(sys.argv[3]) if len(sys.argv) > 3 else 20.0)
    print(json.dumps({k: v for k, v in res.items() if k not in ("log",)}, indent=1))
