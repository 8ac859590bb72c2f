"""The importer's least squares: as accurate as LAPACK's, and the same bits wherever it runs."""
from __future__ import annotations

import numpy as np
import pytest

from colloc_balance.model import least_squares, path_fit


def _path_like_problem(n_coords: int = 3, degree: int = 5, n: int = 400):
    """A path-fit design (lengths and moment arms of a smooth made-up path) on fixed postures (rad, m)."""
    q = np.random.default_rng(7).uniform(-1.5, 1.5, (n, n_coords))
    exps = path_fit.monomial_exponents(n_coords, degree)
    a = np.vstack([path_fit.design_matrix(q, exps)] + [path_fit.gradient_matrix(q, exps, j) for j in range(n_coords)])
    length = 0.3 + 0.05 * np.sin(q).sum(axis=1) + 0.01 * q[:, 0] * q[:, -1]
    arms = -0.05 * np.cos(q)
    arms[:, 0] -= 0.01 * q[:, -1]
    arms[:, -1] -= 0.01 * q[:, 0]
    return a, np.concatenate([length] + [-arms[:, j] for j in range(n_coords)])


def test_solution_equals_lapacks_to_round_off():
    """Both are backward stable; the scaled design is well conditioned (cond < 1e3), so they agree to 1e-13."""
    a, b = _path_like_problem()
    x = least_squares.solve(a, b)
    scale = np.linalg.norm(a, axis=0)
    ref = np.linalg.lstsq(a / scale, b, rcond=None)[0] / scale
    assert np.linalg.cond(a / scale) < 1e3
    np.testing.assert_allclose(x, ref, rtol=0, atol=1e-13 * np.max(np.abs(ref)))


def test_polyfit_equals_numpys():
    x = np.linspace(-0.2, 2.1, 131)
    y = 0.1 + 0.02 * np.sin(3 * x) - 0.004 * x ** 3
    np.testing.assert_allclose(least_squares.polyfit(x, y, 6), np.polynomial.polynomial.polyfit(x, y, 6),
                               rtol=0, atol=1e-12)


def test_helpers_do_what_numpy_does():
    rng = np.random.default_rng(3)
    x = rng.normal(size=257)
    assert least_squares.int_power(x, 0).tolist() == [1.0] * x.size
    np.testing.assert_allclose(least_squares.int_power(x, 5), x ** 5, rtol=1e-15)
    np.testing.assert_allclose(least_squares.dot(x, x[::-1]), float(x @ x[::-1]), rtol=1e-14)
    a = rng.normal(size=(9, 4))
    np.testing.assert_allclose(least_squares.matvec(a, [1.0, -2.0, 0.5, 3.0]), a @ [1.0, -2.0, 0.5, 3.0], rtol=1e-14)
    np.testing.assert_allclose(least_squares.column_sums(a), a.sum(axis=0), rtol=1e-14)


def test_the_same_bits_on_every_machine():
    """The fit's bits, as computed where this suite was written: any CPU, BLAS or thread count gives them, because
    only IEEE elementwise operations in a written order enter (a BLAS or LAPACK call, or numpy's SIMD ``power``,
    would differ between CPUs in the last bits)."""
    a, b = _path_like_problem(n_coords=2, degree=4, n=60)
    x = least_squares.solve(a, b)
    assert [v.hex() for v in x[:4]] == EXPECTED_BITS


#: Written by this code on the machine it was developed on (x86-64, OpenBLAS).
EXPECTED_BITS = ['0x1.332866e766559p-2', '0x1.9336ebbb7589cp-5', '0x1.92be8a3f997fbp-5', '0x1.fcbeda64d0191p-14']


def test_a_rank_deficient_design_is_refused():
    a = np.ones((5, 2))
    with pytest.raises(ValueError, match="combination of the ones before it"):
        least_squares.solve(a, np.arange(5.0))
    with pytest.raises(ValueError, match="at least as many rows"):
        least_squares.solve(np.ones((1, 2)), np.ones(1))
