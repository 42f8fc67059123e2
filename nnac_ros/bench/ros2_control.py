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

from pathlib import Path

from .foreign import bench_foreign, run_foreign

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
    f = run_foreign(workdir, duration, scenario, record=record, overrides=[*INTERFACES, *overrides],
                    domain_id=domain_id, plant=ROBOT, remap=(), controller_args=("-r", f"/u:={COMMANDS}"))
    # under the foreign plant's names too, for bench_foreign's rows
    f.setdefault("longest_without_new_u", f.get("longest_without_new_command"))
    f.setdefault("max_abs_y", f.get("max_abs_position"))
    return f


def bench_ros2_control(runs: int = 10, duration: float = 20.0, scenario: str = "robust", record: bool = False,
                       out=print, progress=None, domain_id: int | None = None) -> dict:
    """``runs`` pairs: a run on the stand-in, then one of nnac's own plant, alternating
    (:func:`~nnac_ros.bench.foreign.bench_foreign`'s figures: the medians of the fresh
    shares and their difference [points])."""
    return bench_foreign(runs, duration, scenario, record, out, progress, domain_id, run_one=run_ros2_control,
                         what="ros2_control stand-in")
