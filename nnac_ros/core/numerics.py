"""Sums that give the same bits on every Python version.

``sum()`` of floats adds with Neumaier compensation since Python 3.12, and plainly left to
right before: the same law would give other last bits on 3.12 than on 3.11, and a bag
recorded on one would not replay bit for bit on the other.  These add left to right, as
``sum()`` did before 3.12 (``0.0 + x0 + x1 + ...``, the same bits), on every version, in C
(``functools.reduce`` over ``map``)."""
from __future__ import annotations

from functools import reduce
from operator import add, mul


def total(xs) -> float:
    """x0 + x1 + ..., left to right."""
    return reduce(add, xs, 0.0)


def dot(a, b) -> float:
    """a0 b0 + a1 b1 + ..., left to right."""
    return reduce(add, map(mul, a, b), 0.0)
