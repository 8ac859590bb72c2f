"""Least squares and small matrix products whose every bit is the same on every machine (numpy and the standard
library only).

The importer's fits, merged inertias and frames are written into model files whose text is hashed, so they must
not depend on the CPU or on BLAS: LAPACK's solvers, BLAS products and numpy's SIMD ``power`` round differently
with the kernel a CPU selects and with the thread count. Here every operation is an IEEE elementwise one (add,
multiply, divide, square root: correctly rounded on every machine), and every sum runs in an order written here
(numpy's own reductions may pick their order by the CPU's vector width).
"""
from __future__ import annotations

import math

import numpy as np


def int_power(x: np.ndarray, p: int) -> np.ndarray:
    """``x ** p`` for an integer ``p >= 0`` by repeated multiplication (numpy's ``power`` may use a SIMD routine
    whose last bit depends on the CPU)."""
    out = np.ones_like(x, dtype=float)
    for _ in range(p):
        out = out * x
    return out


def column_sums(p: np.ndarray) -> np.ndarray:
    """Sums over the first axis, pairwise (error of order log2(rows) units of the last place), in a fixed order."""
    p = np.asarray(p, dtype=float)
    while p.shape[0] > 1:
        if p.shape[0] % 2:
            p = np.concatenate([p, np.zeros((1,) + p.shape[1:])])
        p = p[0::2] + p[1::2]
    return p[0] if p.shape[0] else np.zeros(p.shape[1:])


def dot(x: np.ndarray, y: np.ndarray) -> float:
    """The sum of the elementwise products, by ``column_sums``."""
    return float(column_sums(np.asarray(x, float) * np.asarray(y, float)))


def matvec(a: np.ndarray, x) -> np.ndarray:
    """``a @ x``, accumulated column by column in a fixed order."""
    out = np.zeros(a.shape[0])
    for k, xk in enumerate(np.asarray(x, float)):
        out = out + a[:, k] * xk
    return out


def matmul(a, b):
    """``a @ b`` for vectors and matrices (a float for two vectors), every sum accumulated term by term in a fixed
    order (BLAS's small-matrix kernels round differently on different CPUs)."""
    a, b = np.asarray(a, float), np.asarray(b, float)
    a2, b2 = (a if a.ndim == 2 else a[None, :]), (b if b.ndim == 2 else b[:, None])
    out = np.zeros((a2.shape[0], b2.shape[1]))
    for j in range(a2.shape[1]):
        out = out + a2[:, j:j + 1] * b2[j:j + 1, :]
    if a.ndim == 1 and b.ndim == 1:
        return float(out[0, 0])
    return out[0] if a.ndim == 1 else out[:, 0] if b.ndim == 1 else out


def solve(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """The least-squares solution of ``a x = b`` (``a`` of shape (m, n), m >= n, full column rank).

    Columns are scaled to unit norm, then Householder QR and back substitution, every inner product by
    ``column_sums``.
    On well-conditioned problems it agrees with LAPACK's to a few units of the last place times the condition
    number. Raises ValueError for a rank-deficient ``a`` (a column whose part independent of the ones before it
    is round-off of its unit norm), which a fit's design never is.
    """
    a = np.array(a, dtype=float)
    r = np.array(b, dtype=float)
    m, n = a.shape
    if m < n:
        raise ValueError(f"least squares needs at least as many rows as columns ({m} < {n})")
    scale = np.sqrt(column_sums(a * a))
    scale[scale == 0] = 1.0
    a = a / scale
    for k in range(n):
        v = a[k:, k].copy()
        norm = math.sqrt(dot(v, v))
        if norm <= m * np.finfo(float).eps:  # of the column's unit norm: what is left of it is round-off
            raise ValueError(f"least squares: column {k} is a combination of the ones before it")
        alpha = -norm if v[0] >= 0 else norm
        v[0] -= alpha
        vv = dot(v, v)
        a[k:, k:] = a[k:, k:] - np.multiply.outer(v, 2.0 * column_sums(v[:, None] * a[k:, k:]) / vv)
        r[k:] = r[k:] - (2.0 * dot(v, r[k:]) / vv) * v
    x = np.zeros(n)
    for i in range(n - 1, -1, -1):
        x[i] = (r[i] - dot(a[i, i + 1:n], x[i + 1:n])) / a[i, i]
    return x / scale


def polyfit(x: np.ndarray, y: np.ndarray, degree: int) -> np.ndarray:
    """Coefficients c_0..c_degree (lowest first) of the least-squares polynomial, like
    ``numpy.polynomial.polynomial.polyfit`` but the same on every machine."""
    x = np.asarray(x, dtype=float)
    return solve(np.stack([int_power(x, p) for p in range(degree + 1)], axis=1), y)
