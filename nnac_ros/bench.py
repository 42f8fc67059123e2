"""``nnac bench``: the entry point of the benchmarks, which live outside the package.

The benchmarks are the top-level ``benchmarks/`` package of the source checkout (not
installed).  :func:`load_benchmarks` finds it in the current directory (or one of its
parents) or in the checkout an editable install points to, and imports it by its path;
without one, ``nnac bench`` exits 2 saying to run it from a source checkout.

``nnac bench`` prints every figure (``--json``: one JSON object on stdout, the lines on
stderr); ``nnac bench realtime`` runs N realtime runs (:mod:`benchmarks.network`) beside
the machine's floor, ``nnac bench floor`` the floor alone (:mod:`benchmarks.floor`).
"""
from __future__ import annotations

import importlib.util
import json
import sys
from pathlib import Path

from . import cliargs

MARKER = "NNAC_BENCHMARKS"


def _is_checkout(d: Path) -> bool:
    init = d / "benchmarks" / "__init__.py"
    try:
        return (d / "nnac_ros").is_dir() and init.is_file() and MARKER in init.read_text()
    except OSError:
        return False


#: where this package was installed from: the checkout for an editable install,
#: site-packages (no benchmarks/ there) otherwise
INSTALL_ROOT = Path(__file__).resolve().parents[1]


def _candidates() -> list[Path]:
    cwd = Path.cwd()
    return [cwd, *cwd.parents, INSTALL_ROOT]


def find_checkout() -> Path | None:
    """The source checkout whose ``benchmarks/`` package to use, or None."""
    return next((d for d in _candidates() if _is_checkout(d)), None)


def load_benchmarks(root=None):
    """Import ``benchmarks`` from ``root`` (default: :func:`find_checkout`) by its path,
    whatever else ``sys.path`` holds; ``ValueError`` when there is none."""
    root = Path(root) if root is not None else find_checkout()
    if root is None or not _is_checkout(root):
        looked = ", ".join(dict.fromkeys(str(d) for d in (Path.cwd(), INSTALL_ROOT)))
        raise ValueError(f"the benchmarks/ package was not found (looked in {looked}): nnac bench runs from a "
                         "source checkout of nnac_ros; cd into one (git clone, then nnac bench)")
    init = (root / "benchmarks" / "__init__.py").resolve()
    mod = sys.modules.get("benchmarks")
    if mod is not None and Path(getattr(mod, "__file__", "") or "").resolve() == init:
        return mod
    for name in [m for m in sys.modules if m == "benchmarks" or m.startswith("benchmarks.")]:
        del sys.modules[name]           # another package of that name: ours wins
    spec = importlib.util.spec_from_file_location("benchmarks", init, submodule_search_locations=[str(init.parent)])
    mod = importlib.util.module_from_spec(spec)
    sys.modules["benchmarks"] = mod
    spec.loader.exec_module(mod)
    return mod


def run_bench(args) -> int:
    from .core import Scenario
    from .progress import Progress
    if args.what != "all":
        Scenario.load(args.scenario)    # a bad scenario fails before the package is looked for
    if args.domain_id is None:
        from .ros.env import domain_id_from_env
        domain_id_from_env()            # a ROS_DOMAIN_ID that is no domain id fails before anything runs
    load_benchmarks()
    dom = {"domain_id": args.domain_id}
    if args.runs is None:
        args.runs = 1 if args.what == "floor" else 10
    text = sys.stderr if args.json else sys.stdout

    def run(label: str, unit: str, bench, *pos, **kw) -> int:
        """One benchmark under a progress bar, its lines as text, its figures as JSON."""
        with Progress(label, unit=unit) as bar:
            figures = bench(*pos, out=lambda line: bar.say(line, file=text), progress=bar, **kw)
        if args.json:
            print(json.dumps(figures, indent=2))
        return 0

    if args.what == "foreign":
        from benchmarks.foreign import bench_foreign
        return run("bench foreign", "pair", bench_foreign, args.runs, args.duration, args.scenario, not args.no_bag,
                   **dom)
    if args.what == "impair":
        from benchmarks.impair import bench_impair
        return run("bench impair", "run", bench_impair, args.runs, args.duration, args.scenario, **dom)
    if args.what == "floor":
        from benchmarks.floor import bench_floor
        return run("bench floor", "run", bench_floor, args.runs, args.td or 0.002, args.duration, **dom)
    if args.what == "realtime":
        from benchmarks.network import bench_realtime
        return run("bench realtime", "run", bench_realtime, args.runs, args.load, args.scenario, args.duration,
                   not args.no_bag, td=args.td, **dom)
    from benchmarks.suite import run_suite
    with Progress("nnac bench", unit="benchmark") as bar:
        figures = run_suite(args.steps, args.quick, args.mc_seeds, say=lambda line: bar.say(line, file=text),
                            progress=bar, **dom)
    if args.json:
        print(json.dumps(figures, indent=2))
    return 0

def register(sub) -> None:
    p = sub.add_parser("bench", help="benchmarks that print figures (from a source checkout; `nnac bench realtime` "
                                     "for realtime runs)")
    p.add_argument("what", nargs="?", choices=("all", "realtime", "floor", "foreign", "impair"), default="all",
                   help="all (default): core, bags, Monte Carlo, network; realtime: N realtime runs with recording "
                        "and the machine's floor measured beside them; floor: the floor alone (two bare rclpy "
                        "processes: an absolute-deadline sleep loop's lateness, a paced ping-pong at --td); "
                        "foreign: N pairs of runs, the controller against a plain-rclpy plant "
                        "(examples/plain_rclpy_plant.py) and against nnac's own plant; impair: the two-host rig "
                        "(root) with loss, partitions, a bandwidth cap and a controller restart, N runs each")
    p.add_argument("--steps", type=cliargs.number(int, 100, 10**7), default=10000,
                   help="controller steps to time (default 10000)")
    p.add_argument("--mc-seeds", type=cliargs.number(int, 2, 100000), default=40,
                   help="Monte Carlo runs timed locally and on the LocalCluster (default 40)")
    p.add_argument("--quick", action="store_true", help="skip the ROS benchmarks")
    p.add_argument("--runs", type=cliargs.number(int, 1, 1000), default=None,
                   help="realtime, floor, foreign, impair: number of runs (1-1000, default 10; floor 1)")
    p.add_argument("--load", type=cliargs.number(int, 0, 64), default=0,
                   help="realtime: busy-loop processes competing for the cores (0-64, default 0)")
    p.add_argument("--scenario", default="robust", help="realtime: scenario (default robust)")
    p.add_argument("--duration", type=cliargs.number(float, 0.1, 3600.0), default=20.0,
                   help="realtime, floor: seconds per run (0.1-3600, default 20)")
    p.add_argument("--no-bag", action="store_true", help="realtime: do not record (for comparison)")
    p.add_argument("--td", type=cliargs.number(float, 0.0001, 1.0), default=None, metavar="S",
                   help="realtime, floor: the loop period Td in seconds (0.0001-1; default: the scenario's, "
                        "0.002 for floor)")
    p.add_argument("--json", action="store_true",
                   help="print every figure as one JSON object on stdout (the text lines go to stderr)")
    p.add_argument("--domain-id", type=cliargs.domain_id, default=None,
                   help="ROS_DOMAIN_ID of every process the benchmarks start (default: $ROS_DOMAIN_ID, else a "
                        "free one per run)")
    p.set_defaults(func=run_bench)
