"""The ``nnac`` command line: one entry point, one subcommand per job.

Subcommands import what they need lazily, so ``nnac sim`` never loads rclpy.
"""
from __future__ import annotations

import argparse
import sys

from nnac_ros.cli import bag, bench, design, launch, montecarlo, record, reproduce, scenarios, sim, soak, sweep
from nnac_ros.interface import UsageError
from nnac_ros.runtime import args as cliargs
from nnac_ros.runtime import settings

#: the command modules, each with ``register(sub)``, in the order of ``nnac --help``
#: (:mod:`~nnac_ros.cli.bag` holds analyze, compare, bag and play)
COMMANDS = (scenarios, sim, bench, record, launch, montecarlo, sweep, design, reproduce, soak, bag)


def build_parser() -> argparse.ArgumentParser:
    ap = cliargs.Parser(prog="nnac", description=__doc__.splitlines()[0])
    sub = ap.add_subparsers(dest="cmd", required=True)
    for command in COMMANDS:
        command.register(sub)
    return ap


def _stdout_gone() -> int:
    """The reader of stdout went away (a pipe into ``head``): point stdout at /dev/null so
    that the interpreter's last flush stays quiet, and exit as a process killed by SIGPIPE
    would (141)."""
    import os
    import signal
    try:
        fd = os.open(os.devnull, os.O_WRONLY)
        os.dup2(fd, sys.stdout.fileno())
        os.close(fd)
    except (OSError, ValueError):
        pass
    return 128 + signal.SIGPIPE


def main(argv=None) -> int:
    """Parse ``argv`` and run its command.  Exit status: the command's; 2 for a bad
    argument (argparse's errors and :class:`~nnac_ros.interface.UsageError`, one line, no
    traceback: anything else is a bug and keeps it); 130 on Ctrl-C; 141 when stdout's
    reader left."""
    ap = build_parser()
    args, extra = ap.parse_known_args(argv)
    if extra:                        # name the subcommand, as every other usage error does
        ap.subcommands().get(cliargs.command_name(args), ap).error(f"unrecognized arguments: {' '.join(extra)}")
    try:
        with settings.overrides(progress=getattr(args, "progress", None)):
            return int(args.func(args) or 0)
    except KeyboardInterrupt:
        return 130
    except BrokenPipeError:          # `nnac ... | head`: the reader left; end quietly
        return _stdout_gone()
    except UsageError as exc:        # bad input only: anything else is a bug and keeps its traceback
        return cliargs.report(args, exc)


if __name__ == "__main__":
    sys.exit(main())
