"""Argument checking for the ``nnac`` CLI: one line on stderr and exit status 2 for any
bad input, never a traceback.

* :class:`Parser` -- an ``ArgumentParser`` whose usage errors are one line
  (``nnac <cmd>: error: <what>``) instead of the usage block plus the message.
* Validators for ``type=`` (ranges, output paths), given where each option is
  declared: they raise ``argparse.ArgumentTypeError``, so argparse names the option.
  :func:`checked` makes one from a library check that raises ``ValueError``, so that
  the CLI and a caller from Python reject the same values with the same words.
* :func:`error_line` turns an exception caused by bad input
  (:class:`~nnac_ros.interface.UsageError`, which the checks raise; ``BagError`` is one)
  into that one line.
"""
from __future__ import annotations

import argparse
import math
import re
import sys
from pathlib import Path

#: Image formats matplotlib's Agg backend writes (``--plot FILE``).
IMAGE_SUFFIXES = (".png", ".pdf", ".svg", ".svgz", ".eps", ".ps", ".jpg", ".jpeg", ".tif", ".tiff", ".webp")


class Parser(argparse.ArgumentParser):
    """Usage errors in one line on stderr, exit status 2 (argparse's status); knows its
    subcommand parsers (:meth:`subcommands`), so an error found after parsing can be
    reported by the parser of the subcommand it belongs to."""

    commands = None     # the action add_subparsers returned, if it was called

    def format_help(self) -> str:
        """argparse's help, in plain text: the reStructuredText of a docstring used as a
        description (````nnac````, ``:func:`x```) shown without its markup."""
        return plain_text(super().format_help())

    def format_usage(self) -> str:
        return plain_text(super().format_usage())

    def error(self, message: str):
        self.exit(2, f"{self.prog}: error: {' '.join(message.split())} (see {self.prog} --help)\n")

    def refuse(self, exc: BaseException) -> int:
        """A bad input found after parsing (a value of the environment, a check of the
        library): the same one line on stderr; returns exit status 2."""
        print(f"{self.prog}: error: {error_line(exc)}", file=sys.stderr, flush=True)
        return 2

    def add_subparsers(self, **kwargs):
        self.commands = super().add_subparsers(**kwargs)
        return self.commands

    def subcommands(self) -> dict[str, argparse.ArgumentParser]:
        """Every subcommand parser by its command name (``bag verify`` for a nested one)."""
        out = {}
        for name, sp in (self.commands.choices if self.commands is not None else {}).items():
            out[name] = sp
            if isinstance(sp, Parser):
                out.update({f"{name} {k}": v for k, v in sp.subcommands().items()})
        return out


_ROLE = re.compile(r":[a-z]+:`~?([^`]+)`")
_LITERAL = re.compile(r"``([^`]+)``")


def plain_text(text: str) -> str:
    """``text`` without reStructuredText inline markup: ````x```` and ``:role:`x``` become x."""
    return _LITERAL.sub(r"\1", _ROLE.sub(r"\1", text))


def _bad(value, allowed: str):
    return argparse.ArgumentTypeError(f"{value!r} is invalid; allowed: {allowed}")


def number(kind=float, lo=None, hi=None, *, lo_open=False, hi_open=False):
    """A ``type=`` callable: ``kind`` (int or float), finite, within [lo, hi] (open ends
    with ``lo_open`` / ``hi_open``)."""
    name = "integer" if kind is int else "number"
    lb = "" if lo is None else f"{'>' if lo_open else '>='} {lo:g}"
    ub = "" if hi is None else f"{'<' if hi_open else '<='} {hi:g}"
    allowed = f"{name} " + (" and ".join(b for b in (lb, ub) if b) or "(finite)")

    def conv(s):
        try:
            v = kind(s)
        except (TypeError, ValueError):
            raise _bad(s, allowed) from None
        if kind is float and not math.isfinite(v):
            raise _bad(s, allowed)
        if lo is not None and (v < lo or (lo_open and v == lo)):
            raise _bad(s, allowed)
        if hi is not None and (v > hi or (hi_open and v == hi)):
            raise _bad(s, allowed)
        return v
    conv.__name__ = name          # argparse's "invalid <name> value" fallback
    return conv


positive = number(float, 0.0, lo_open=True)
non_negative = number(float, 0.0)
fraction = number(float, 0.0, 1.0, hi_open=True)
count = number(int, 1)
non_negative_int = number(int, 0)


def checked(check, convert=float):
    """A ``type=`` callable: ``convert(s)``, then ``check(value)`` (a library check that
    raises ``ValueError`` saying what is allowed; what it returns, if not None, is the
    value).  Both errors become argparse's, which names the option."""
    name = {int: "integer", float: "number"}.get(convert, getattr(convert, "__name__", "value"))

    def conv(s):
        try:
            v = convert(s)
        except (TypeError, ValueError):
            raise _bad(s, name) from None
        try:
            out = check(v)
        except ValueError as exc:
            raise argparse.ArgumentTypeError(str(exc)) from None
        return v if out is None else out
    conv.__name__ = name
    return conv


def domain_id(s):
    from nnac_ros.runtime.env import MAX_DOMAIN_ID
    return number(int, 0, MAX_DOMAIN_ID)(s)


def _existing_parent(p: Path) -> Path:
    q = p.parent if str(p.parent) else Path(".")
    while not q.exists():
        q = q.parent
    return q


def output_dir(s):
    """A directory to write into: existing, or creatable (no file in the way)."""
    p = Path(s)
    if p.exists() and not p.is_dir():
        raise _bad(s, "a directory (this is an existing file)")
    if not p.exists() and not _existing_parent(p).is_dir():
        raise _bad(s, f"a directory ({_existing_parent(p)} is a file)")
    return s


def new_bag_dir(s):
    """A bag directory to create: must not exist, or be an empty directory."""
    from nnac_ros.bag import BagError, check_bag_dir
    try:
        check_bag_dir(Path(s))
    except BagError as exc:
        raise argparse.ArgumentTypeError(f"{exc}; allowed: a new or empty directory") from None
    return s


def image_file(s):
    """A figure file to write: its directory exists, a matplotlib image suffix."""
    p = Path(s)
    allowed = f"a file ending in {', '.join(IMAGE_SUFFIXES)} in an existing directory"
    if p.is_dir() or p.suffix.lower() not in IMAGE_SUFFIXES:
        raise _bad(s, allowed)
    parent = p.parent if str(p.parent) else Path(".")
    if not parent.is_dir():
        raise _bad(s, allowed + f" ({parent} is not a directory)")
    return s


def add_progress(p) -> None:
    """``--progress bar|lines|off`` for a command that shows :class:`~nnac_ros.runtime.progress.Progress`
    (the ``nnac`` entry point applies it: :func:`nnac_ros.runtime.settings.overrides`)."""
    from nnac_ros.runtime.settings import PROGRESS_STYLES
    p.add_argument("--progress", choices=PROGRESS_STYLES, default=None,
                   help="progress on stderr: bar, lines or off (default: $NNAC_PROGRESS, else a bar on a "
                        "terminal, plain lines otherwise)")


def error_line(exc: BaseException) -> str:
    """One line saying what was wrong with the input (for ``nnac <cmd>: error: ...``)."""
    import yaml
    if isinstance(exc, yaml.YAMLError):
        mark = getattr(exc, "problem_mark", None)
        where = f"{mark.name}: line {mark.line + 1}, column {mark.column + 1}: " if mark is not None else ""
        msg = f"{where}invalid YAML: {getattr(exc, 'problem', None) or exc}"
    elif isinstance(exc, OSError) and exc.filename is not None:
        msg = f"{exc.filename}: {exc.strerror or exc}"
    elif isinstance(exc, UnicodeDecodeError):
        msg = f"not a text file ({exc.reason} at byte {exc.start})"
    else:
        msg = str(exc) or type(exc).__name__
    return " ".join(msg.split())


def command_name(args) -> str:
    """``sim``, ``bag verify``, ... from parsed arguments."""
    name = getattr(args, "cmd", None) or "nnac"
    sub = getattr(args, "bag_cmd", None) if name == "bag" else None
    return f"{name} {sub}" if sub else name


def report(args, exc: BaseException) -> int:
    print(f"nnac {command_name(args)}: error: {error_line(exc)}", file=sys.stderr, flush=True)
    return 2
