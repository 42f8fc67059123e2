"""The report's section on a MuJoCo model as the plant: ``nnac montecarlo`` of the
``mujoco-pendulum`` scenario, nominal and with its masses, damping and friction loss
perturbed, rendered from ``templates/mujoco.md.j2`` and put into ``report/REPORT.md``
between its markers (``report.insert_section``, as the sensitivity study's).

``python -m nnac_ros.report.mujoco [--out report] [--seeds 20] [--perturb 0.2] [--jobs J]``
runs the study (needs the mujoco extra) and writes ``OUT/mujoco.json`` and the section;
``--from-json OUT/mujoco.json`` renders it again without running (``nnac reproduce``
does that after it rewrites the report).
"""
from __future__ import annotations

import json
import sys
from pathlib import Path

BEGIN = "<!-- begin: MuJoCo plant (nnac_ros/report/mujoco.py) -->"
END = "<!-- end: MuJoCo plant -->"
SCENARIO = "mujoco-pendulum"
SEEDS = 20
PERTURB = 0.2
JSON = "mujoco.json"
FRICTIONLESS = 1e-6     # the friction loss factor of the run that tells the friction's share of the error


def study(seeds: int = SEEDS, perturb: float = PERTURB, jobs: int | None = None, progress=None) -> dict:
    """The Monte Carlo runs (nominal and perturbed) and what the section states of the plant."""
    from nnac_ros.core import Scenario, simulate
    from nnac_ros.core.plugins import make_plant
    from nnac_ros.studies.montecarlo import montecarlo
    sc = Scenario.load(SCENARIO)
    pp = sc.params()["plant_node"]
    plant = make_plant(pp["plant"], params=pp)
    env = plant.environment()
    studies = []
    for p in (0.0, perturb):
        s = montecarlo(SCENARIO, seeds, p, jobs, progress=progress)
        s["tracked"] = sum(not r["diverged"] for r in s["runs"])
        studies.append(s)
    # seed 0 with the friction loss all but removed (its factors 1e-6): what of the error left is the friction's
    names = plant.coefficient_names()
    k = [FRICTIONLESS if n.startswith("frictionloss:") else 1.0 for n in names]
    ov = ["plant_node.coefficients=[" + ", ".join(f"{v:.7f}" for v in k) + "]"]     # (YAML reads 1e-06 as a string)
    m0 = simulate(sc, None).metrics
    seed0 = {"with": m0["rms_e_last5"],
             "without": simulate(Scenario.load(SCENARIO, ov), None).metrics["rms_e_last5"]}
    first = sc.path.read_text().splitlines()[0].lstrip("# ")
    return {"scenario": SCENARIO, "description": first.split(": ", 1)[-1], "seeds": seeds, "perturb": perturb,
            "duration": pp["duration"], "td": pp["td"], "substeps": pp["substeps"], "mujoco": env["mujoco"],
            "model": env["model"], "model_sha256": env["model_sha256"], "coefficients": plant.coefficient_names(),
            "frictionloss": float(plant.model.dof_frictionloss[0]), "studies": studies,
            "all_tracked": all(s["tracked"] == s["seeds"] for s in studies), "friction_seed0": seed0,
            "settling_seed0": m0["settling_time_2pct"]}


def section(data: dict) -> str:
    from nnac_ros.report import render
    return render("mujoco.md.j2", data=data, begin=BEGIN, end=END)


def insert_section(report: Path, text: str, before: str = "## Observations beyond the paper") -> None:
    """Put ``text`` into ``report`` between BEGIN and END (first time: before ``before``)."""
    from nnac_ros.report import insert_section as insert
    insert(report, text, BEGIN, END, before)


def reinsert(out: Path) -> bool:
    """Put the section of ``out/mujoco.json`` (if there is one) into ``out/REPORT.md`` again."""
    f, report = Path(out) / JSON, Path(out) / "REPORT.md"
    if not (f.is_file() and report.is_file()):
        return False
    insert_section(report, section(json.loads(f.read_text())))
    return True


def main(argv=None) -> int:
    from nnac_ros.interface import UsageError
    from nnac_ros.runtime.args import Parser, count, fraction, output_dir
    ap = Parser(prog="python -m nnac_ros.report.mujoco",
                description="The report's section on a MuJoCo model as the plant (Monte Carlo, offline).")
    ap.add_argument("--out", type=output_dir, default="report", help="report directory (default: report/)")
    ap.add_argument("--seeds", type=count, default=SEEDS)
    ap.add_argument("--perturb", type=fraction, default=PERTURB)
    ap.add_argument("--jobs", type=count, default=None)
    ap.add_argument("--from-json", dest="from_json", default=None, metavar="JSON",
                    help="render the section from a study already computed (no runs)")
    args = ap.parse_args(argv)
    out = Path(args.out)
    try:
        if args.from_json:
            try:
                data = json.loads(Path(args.from_json).read_text())
            except (OSError, ValueError) as exc:       # the file the user named (UnicodeError, JSON)
                raise UsageError(f"--from-json {args.from_json}: {getattr(exc, 'strerror', None) or exc}") from None
        else:
            from nnac_ros.runtime.progress import Progress
            with Progress("mujoco", unit="run") as bar:
                data = study(args.seeds, args.perturb, args.jobs, progress=bar)
            out.mkdir(parents=True, exist_ok=True)
            (out / JSON).write_text(json.dumps(data, indent=1))
    except UsageError as exc:
        print(f"python -m nnac_ros.report.mujoco: error: {' '.join(str(exc).split())}", file=sys.stderr)
        return 2
    report = out / "REPORT.md"
    if report.exists():
        insert_section(report, section(data))
        print(report)
    else:
        print(section(data))
    return 0


if __name__ == "__main__":
    sys.exit(main())
