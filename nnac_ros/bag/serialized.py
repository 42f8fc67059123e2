"""Read a bag's messages as their serialized (CDR) bytes, in log-time order.

For republishing a bag as it was recorded (``nnac play``): nothing is deserialised, so
every message type works, not only the ones :func:`~nnac_ros.bag.read_bag` decodes.
"""
from __future__ import annotations

import os
from collections.abc import Iterable
from typing import NamedTuple

import numpy as np

from ._scan import scan
from .errors import BagError
from .reader import resolve_bag

__all__ = ["SerializedMessages", "read_serialized"]


class SerializedMessages(NamedTuple):
    """Messages of a bag in log-time order (file order among equal times).

    Attributes
    ----------
    types : dict of topic -> type name
        Every topic of the bag, read or not.
    names : list of str
        The topics read, sorted; ``topic_index`` indexes this list.
    log_time_ns : ndarray of int64
    topic_index : ndarray of int64
    payloads : list of bytes
        The CDR payloads, including the 4-byte encapsulation header.
    """

    types: dict[str, str]
    names: list[str]
    log_time_ns: np.ndarray
    topic_index: np.ndarray
    payloads: list[bytes]


def read_serialized(path: str | os.PathLike, topics: Iterable[str] | None = None
                    ) -> SerializedMessages:
    """Read the serialized messages of ``topics`` (default: every topic) of a whole bag.

    Topics of ``topics`` that the bag lacks are ignored; ask ``types`` which it has.

    Raises
    ------
    BagError
        If the bag is missing, unreadable or not whole (truncated / corrupt).
    """
    _, files, _ = resolve_bag(path)
    scans = []
    types: dict[str, str] = {}
    for f in files:
        s = scan(f)
        if not s.whole:
            raise BagError(f"{f}: {s.stop_reason}; the bag is not whole "
                           f"(run `nnac bag recover {path}` first)")
        scans.append(s)
        for cid in s.channels:
            topic, typ = s.topic_type(cid)
            types.setdefault(topic, typ)
    names = sorted(types if topics is None else set(topics) & set(types))
    pos = {t: i for i, t in enumerate(names)}
    times, index, payloads = [], [], []
    for s in scans:
        for b, idx in zip(s.blocks, s.topic_positions(pos)):
            keep = np.flatnonzero(idx >= 0)
            times.append(b.log_time[keep])
            index.append(idx[keep])
            payloads += [b.payload(i) for i in keep.tolist()]
    t = np.concatenate(times) if times else np.zeros(0, np.int64)
    ix = np.concatenate(index) if index else np.zeros(0, np.int64)
    order = np.argsort(t, kind="stable")
    return SerializedMessages(types, names, t[order], ix[order],
                              [payloads[i] for i in order.tolist()])
