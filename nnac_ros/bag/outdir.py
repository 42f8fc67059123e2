"""Can a bag be created here? Checked before anything is written or any node starts."""
from __future__ import annotations

import os
from pathlib import Path

from .errors import BagError

__all__ = ["check_bag_dir", "check_output_dir"]


def check_bag_dir(path: str | os.PathLike) -> None:
    """Check, without creating anything, that a bag directory can be made at ``path``.

    Raises
    ------
    BagError
        If ``path`` exists and is not an empty directory, an existing ancestor is a
        file, or the nearest existing directory is not writable.
    """
    path = Path(path)
    if path.exists():
        if not path.is_dir():
            raise BagError(f"{path}: exists and is not a directory")
        if any(path.iterdir()):
            raise BagError(f"{path}: bag directory exists and is not empty")
        probe = path
    else:
        probe = path.parent
        while not probe.exists():
            probe = probe.parent
        if not probe.is_dir():
            raise BagError(f"{path}: {probe} is not a directory")
    if not os.access(probe, os.W_OK | os.X_OK):
        raise BagError(f"{path}: directory {probe} is not writable")


def check_output_dir(path: str | os.PathLike) -> None:
    """Fail early, with a clear message, when the recorder cannot create a bag at ``path``.

    :func:`check_bag_dir`, then the directory (and its parents) are really created and a
    probe file written, then everything this check created is removed again (a
    read-only file system or a full quota shows only when writing).

    Raises
    ------
    ValueError
        ``recorder: cannot record to PATH: why``.
    """
    p = Path(path)
    try:
        check_bag_dir(p)
    except BagError as exc:
        raise ValueError(f"recorder: cannot record to {path}: {exc}") from None
    created = []
    probe = p / ".nnac_write_probe"
    try:
        q = p
        while not q.exists():
            created.append(q)
            q = q.parent
        p.mkdir(parents=True, exist_ok=True)
        probe.write_bytes(b"")
        probe.unlink()
    except OSError as exc:
        raise ValueError(f"recorder: cannot record to {path}: {exc.strerror or exc}") from None
    finally:
        for d in created:               # deepest first
            try:
                os.rmdir(d)
            except OSError:
                pass
