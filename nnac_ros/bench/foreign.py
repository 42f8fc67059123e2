"""nnac's controller against a plant that is not nnac's (``nnac bench foreign``).

One foreign run: ``nnac_ros/bench/plain_rclpy_plant.py`` (plain rclpy, the paper's plant on
``/robot/y`` and ``/robot/u``, 2 ms wall-clock timer, latest u held, no handshake) is
started first; the reference and the controller (remapped with ``--ros-args -r
/y:=/robot/y -r /u:=/robot/u``, realtime) and optionally the recorder join while it
runs.  The plant's own count says in which share of its periods a new u arrived since its
previous y (from the first u on).

``bench_foreign`` alternates foreign runs with runs of nnac's own plant
(:class:`nnac_ros.ros.launch.Launcher`, realtime, same scenario, same recording choice, every
process at normal priority as in the foreign runs), so both are measured on the machine in
the same state.  Its figure is the difference of the
two fresh shares: nnac's plant counts a step fresh when the u it applies answers this
step's y, the foreign plant when a new u came in the period; both are 100 % for a loop
that answers every y within its period.
"""
from __future__ import annotations

import json
import signal
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np

PLANT = Path(__file__).resolve().with_name("plain_rclpy_plant.py")
REMAP = ["-r", "/y:=/robot/y", "-r", "/u:=/robot/u"]


def _node(module: str, params: Path, *extra: str, remap=tuple(REMAP)) -> list[str]:
    return [sys.executable, "-m", module, "--ros-args", "--params-file", str(params), *remap, *extra]


def run_foreign(workdir: Path, duration: float = 20.0, scenario: str = "robust", step_at: float = 6.0,
                record: bool = True, overrides=(), domain_id: int | None = None, plant: Path = PLANT,
                remap=tuple(REMAP), controller_args=()) -> dict:
    """One run against the plain-rclpy plant; returns the plant's JSON summary (``steps``,
    ``fresh_pct``, ``longest_without_new_u``, ``max_abs_y``, ``diverged``) plus
    ``returncode``, ``logs`` (the nodes' output) and ``bag`` (when recording).

    ``step_at``: the reference's step time [s of the plant's time, from its first y]: the
    controller joins a plant that has been running for 2-5 s, and a step already taken when
    it joins is a step with no pre-filter (yd = 1, yd' = yd'' = 0).  Every process runs in
    ``domain_id`` (default ``ROS_DOMAIN_ID``, else a free one of the run's own: a process of
    an earlier run still ending must not join it).  ``plant`` (a plain-rclpy program taking
    ``--duration``), ``remap`` (every nnac node's) and ``controller_args`` (the controller's
    own ROS arguments) say what plant and how it is reached (:mod:`nnac_ros.bench.ros2_control`)."""
    from nnac_ros.core import Scenario
    workdir = Path(workdir)
    workdir.mkdir(parents=True, exist_ok=True)
    # recording: the reference and the controller wait for the recorder's readers before they
    # publish (their first samples would otherwise be lost for the bag: all start together)
    sc = Scenario.load(scenario, ["all.timing=realtime", f"all.duration={duration}",
                                  f"all.recording={'true' if record else 'false'}",
                                  f"reference_node.start_time={step_at}", *overrides])
    params = sc.write(workdir / "params.yaml")
    from nnac_ros.runtime.env import run_domain
    with run_domain(domain_id) as domain:
        return _run_foreign(workdir, duration, params, record, domain, plant, list(remap), list(controller_args))


def _run_foreign(workdir: Path, duration: float, params: Path, record: bool, domain: int, plant: Path = PLANT,
                 remap=tuple(REMAP), controller_args=()) -> dict:
    from nnac_ros.runtime.env import ros_env
    env = ros_env(domain_id=domain)
    procs: dict[str, subprocess.Popen] = {}
    out = {"bag": str(workdir / "bag") if record else None}
    try:
        if record:
            procs["recorder"] = subprocess.Popen(
                _node("nnac_ros.ros.recorder", params, "-p", f"output:={workdir / 'bag'}", "-p",
                      f"params_file:={params}", remap=remap),
                env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
        procs["plant"] = subprocess.Popen([sys.executable, str(plant), "--duration", str(duration)], env=env,
                                          stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        for name, module in (("reference", "reference_node"), ("controller", "controller_node")):
            extra = controller_args if name == "controller" else ()
            procs[name] = subprocess.Popen(_node(module, params, *extra, remap=remap), env=env,
                                           stdout=subprocess.PIPE,
                                           stderr=subprocess.STDOUT, text=True)
        plant_out, plant_err = procs["plant"].communicate(timeout=duration + 60)
        out["returncode"] = procs["plant"].returncode
        lines = [ln for ln in plant_out.splitlines() if ln.startswith("{")]
        out.update(json.loads(lines[-1]) if lines else {"error": plant_err[-2000:]})
    finally:
        for p in procs.values():
            if p.poll() is None:
                p.send_signal(signal.SIGINT)
        out["logs"] = {}
        for name, p in procs.items():
            if name == "plant" and p.returncode is not None:
                continue                    # (its output was read above)
            try:
                text = p.communicate(timeout=30)[0] or ""
            except subprocess.TimeoutExpired:
                p.kill()
                text = p.communicate()[0] or ""
            if name != "plant":
                out["logs"][name] = text
    return out


def bench_foreign(runs: int = 10, duration: float = 20.0, scenario: str = "robust", record: bool = False,
                  out=print, progress=None, domain_id: int | None = None, run_one=None,
                  what: str = "foreign plant") -> dict:
    """``runs`` pairs: a run against the plain-rclpy plant (or ``run_one``, with
    :func:`run_foreign`'s signature: :func:`nnac_ros.bench.ros2_control.run_ros2_control`),
    then one of nnac's own plant, in ``domain_id`` (see :func:`run_foreign`)."""
    run_one = run_one or run_foreign
    from nnac_ros.core import Scenario
    from nnac_ros.ros.launch import Launcher
    rows = []
    with tempfile.TemporaryDirectory(prefix="nnac_bench_foreign_") as tmp:
        for i in range(runs):
            f = run_one(Path(tmp) / f"f{i}", duration, scenario, record=record, domain_id=domain_id)
            tracked = f.get("returncode") == 0 and not f.get("diverged", True)
            # at the foreign run's scheduling: every process at normal priority (the launcher would
            # give the loop nodes nice -10 and a short slice, which the foreign plant does not have)
            res = Launcher(Scenario.load(scenario), "realtime", duration, bag=f"{tmp}/n{i}", record=record,
                           priority="normal", domain_id=domain_id).run()
            own = res.summary.get("fresh_pct")
            rows.append({"run": i, "foreign_tracked": tracked, "foreign_fresh_pct": f.get("fresh_pct"),
                         "foreign_longest_without_new_u": f.get("longest_without_new_u"),
                         "foreign_max_abs_y": f.get("max_abs_y"), "own_survived": res.code == 0,
                         "own_fresh_pct": own})
            out(f"pair {i + 1}/{runs}: {what} {'tracked' if tracked else 'FAILED'}, new u in "
                f"{_f(f.get('fresh_pct'))} % of periods (longest gap {f.get('longest_without_new_u')}); "
                f"nnac's plant {'survived' if res.code == 0 else 'FAILED'}, fresh u {_f(own)} %")
            if progress:
                progress(i + 1, runs)

    def med(key):
        v = [r[key] for r in rows if r.get(key) is not None]
        return float(np.median(v)) if v else float("nan")

    total = {"runs": runs, "duration": duration, "scenario": scenario, "recording": record,
             "foreign_tracked": sum(r["foreign_tracked"] for r in rows),
             "own_survived": sum(r["own_survived"] for r in rows),
             "foreign_fresh_pct_median": med("foreign_fresh_pct"), "own_fresh_pct_median": med("own_fresh_pct"),
             "rows": rows}
    total["difference_points"] = total["own_fresh_pct_median"] - total["foreign_fresh_pct_median"]
    out(f"{what}: tracked {total['foreign_tracked']}/{runs}, "
        f"new u median {_f(total['foreign_fresh_pct_median'])} %; "
        f"nnac's plant: survived {total['own_survived']}/{runs}, fresh u median {_f(total['own_fresh_pct_median'])} %; "
        f"difference {_f(total['difference_points'])} points")
    return total


def _f(v, nd: int = 2) -> str:
    return "n/a" if v is None or v != v else f"{v:.{nd}f}"
