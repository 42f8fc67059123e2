"""The single-hidden-layer tanh MLP of Lemma 1 and its regressors of Lemma 2.

``u_ad = w^T sigma(V^T zeta)`` with ``w`` in R^m, ``V`` in R^(N x m), ``zeta`` in R^N
(26).  With ``s = V^T zeta`` and ``sigma' = diag(1 - sigma^2)`` (tanh), Lemma 2 (35)
splits the approximation error along

* ``psi = sigma - sigma' s``            (an m-vector, multiplies ``w~``),
* ``Psi = zeta (w o sigma')^T``         (an N x m matrix, ``tr(V~^T Psi)``),

where ``Psi`` is exactly ``d u_ad / d V`` and ``psi + sigma' s = d u_ad / d w``.
"""
from __future__ import annotations

import numpy as np

from . import numerics
from .numerics import Tanh, VecMat


def mlp_forward(w: np.ndarray, V: np.ndarray, zeta: np.ndarray):
    """Return ``(s, sigma, u_ad)`` for input ``zeta``: ``s = V^T zeta``,
    ``sigma = tanh(s)``, ``u_ad = w^T sigma`` (Lemma 1), with the kernels of
    :mod:`~nnac_ros.core.numerics` (the controller's bits)."""
    zeta = np.ascontiguousarray(zeta, dtype=float)
    V = np.ascontiguousarray(V, dtype=float)
    n, m = V.shape
    s = VecMat(n, m)(zeta, V, np.zeros(m))
    sigma = Tanh(m)(s, np.zeros(m))
    return s, sigma, numerics.vdot(np.ascontiguousarray(w, dtype=float), sigma)


def regressors(w: np.ndarray, zeta: np.ndarray, s: np.ndarray, sigma: np.ndarray):
    """Return ``(psi, Psi)`` of Lemma 2, (35)."""
    dsig = 1.0 - sigma * sigma
    psi = sigma - dsig * s
    Psi = np.multiply.outer(zeta, w * dsig)
    return psi, Psi


def nn_input_size(n1: int, r: int) -> int:
    """Length N of ``zeta`` in (26): 1 + n1 outputs + (n1 - r) u_alpha + (n1 - r - 1) u_ad."""
    return 1 + n1 + (n1 - r) + (n1 - r - 1)


def initial_weights(n_in: int, hidden: int, scale: float, seed: int):
    """"Small random" initial weights (Section 5 leaves them open): independent
    N(0, scale^2) entries from ``numpy.random.default_rng(seed)``, V first, then w."""
    rng = np.random.default_rng(seed)
    V = scale * rng.standard_normal((n_in, hidden))
    w = scale * rng.standard_normal(hidden)
    return w, V
