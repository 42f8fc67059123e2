"""The controller on a stand-in for a ros2_control robot (``plain_ros2_control_robot.py``:
plain rclpy, JointState of three joints at 2 ms, stamped; a Float64MultiArray command,
its middle entry joint2's effort, the last one held), through the controller's
ros2_control interfaces: ``y_interface:=joint_state`` (joint2's position, the step from
the header stamps) and ``u_interface:=float64_multi_array`` (u as entry 1 of 3), its /u
remapped to the forward command controller's ``/nnac_effort_controller/commands``.

:func:`run_ros2_control` is one run (as :func:`nnac_ros.bench.foreign.run_foreign`, whose
processes it starts); :func:`bench_ros2_control` compares fresh u (the robot's share of
periods with a new command) with nnac's own plant, run after run, as ``nnac bench foreign``
does for the plain Float64 plant."""
from __future__ import annotations

import tempfile
from pathlib import Path

import numpy as np

from .foreign import run_foreign

ROBOT = Path(__file__).resolve().with_name("plain_ros2_control_robot.py")
COMMANDS = "/nnac_effort_controller/commands"
#: the controller's parameters for the stand-in: joint2 of three, its position as y
INTERFACES = ("controller_node.y_interface=joint_state", "controller_node.joint=joint2",
              "controller_node.field=position", "controller_node.u_interface=float64_multi_array",
              "controller_node.u_size=3", "controller_node.u_index=1")


def run_ros2_control(workdir: Path, duration: float = 20.0, scenario: str = "robust", record: bool = True,
                     overrides=(), domain_id: int | None = None) -> dict:
    """One run against the stand-in; the robot's JSON summary (``steps``, ``fresh_pct``,
    ``longest_without_new_command``, ``max_abs_position``, ``diverged``) plus
    ``returncode``, ``logs`` and ``bag`` (see :func:`~nnac_ros.bench.foreign.run_foreign`)."""
    return run_foreign(workdir, duration, scenario, record=record, overrides=[*INTERFACES, *overrides],
                       domain_id=domain_id, plant=ROBOT, remap=(), controller_args=("-r", f"/u:={COMMANDS}"))


def bench_ros2_control(runs: int = 10, duration: float = 20.0, scenario: str = "robust", out=print,
                       domain_id: int | None = None) -> dict:
    """``runs`` pairs: a run on the stand-in, then one of nnac's own plant; the medians of
    fresh u and their difference [points]."""
    from nnac_ros.core import Scenario
    from nnac_ros.ros.launch import Launcher
    rows = []
    with tempfile.TemporaryDirectory(prefix="nnac_bench_ros2_control_") as tmp:
        for i in range(runs):
            f = run_ros2_control(Path(tmp) / f"r{i}", duration, scenario, record=False, domain_id=domain_id)
            res = Launcher(Scenario.load(scenario), "realtime", duration, bag=f"{tmp}/n{i}", record=False,
                           priority="normal", domain_id=domain_id).run()
            rows.append({"tracked": f.get("returncode") == 0 and not f.get("diverged", True),
                         "fresh_pct": f.get("fresh_pct"), "own_fresh_pct": res.summary.get("fresh_pct")})
            out(f"pair {i + 1}/{runs}: stand-in {'tracked' if rows[-1]['tracked'] else 'FAILED'}, new command in "
                f"{rows[-1]['fresh_pct']} % of periods; nnac's plant fresh u {rows[-1]['own_fresh_pct']} %")
    own = float(np.median([r["own_fresh_pct"] for r in rows if r["own_fresh_pct"] is not None] or [np.nan]))
    fresh = float(np.median([r["fresh_pct"] for r in rows if r["fresh_pct"] is not None] or [np.nan]))
    total = {"runs": runs, "tracked": sum(r["tracked"] for r in rows), "fresh_pct_median": fresh,
             "own_fresh_pct_median": own, "difference_points": own - fresh, "rows": rows}
    out(f"ros2_control stand-in: tracked {total['tracked']}/{runs}, new command median {fresh:.2f} %; nnac's plant "
        f"fresh u median {own:.2f} %; difference {own - fresh:.2f} points")
    return total
