"""``nnac reproduce``: the command line of :mod:`nnac_ros.report.reproduce` (run Section 5,
write the report; ``--json``: print the report's data instead of its path)."""
from __future__ import annotations

import json
import time
from pathlib import Path

from nnac_ros.report import reproduce
from nnac_ros.report.offline import Steps
from nnac_ros.runtime import args as cliargs


def cmd_reproduce(args) -> int:
    from nnac_ros.runtime.progress import Progress
    t0 = time.monotonic()
    with Progress("reproduce", total=reproduce.progress_total(), unit="step") as bar:
        data = reproduce.report_data(reproduce.run_all(Path(args.out), args.seeds, args.jobs, args.bags, progress=bar))
    report = reproduce.write_report(data, Path(args.out))
    if args.samples:
        reproduce.write_samples()
    Steps().say(f"report: {report} ({time.monotonic() - t0:.0f} s)")
    print(json.dumps(data, indent=1) if args.json else report)
    return 0


def register(sub) -> None:
    p = sub.add_parser("reproduce", help="run Section 5 through the node network and write the report")
    p.add_argument("--out", type=cliargs.output_dir, default="report", help="report directory (default: report/)")
    p.add_argument("--seeds", type=cliargs.count, default=100, help="Monte Carlo runs per study")
    p.add_argument("--jobs", type=cliargs.count, default=None)
    p.add_argument("--samples", action="store_true", help="also rewrite the sample bags in bags/samples/")
    p.add_argument("--bags", default=None, metavar="DIR",
                   help="where the runs' bags go (default: bags/reproduce/; replaced run by run)")
    p.add_argument("--json", action="store_true",
                   help="print the report's data (JSON: what the template reads) instead of the report's path")
    cliargs.add_progress(p)
    p.set_defaults(func=cmd_reproduce)
