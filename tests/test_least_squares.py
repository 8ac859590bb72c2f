"""The importer's least squares: as accurate as LAPACK's, and the same bits wherever it runs."""
from __future__ import annotations

import numpy as np
import pytest

from colloc_balance.model import least_squares, path_fit


def _path_like_problem(n_coords: int = 3, degree: int = 5, n: int = 400):
    """A path-fit design (lengths and moment arms of a made-up path of degree 7) on fixed postures (rad, m), built
    from elementwise products and sums only, so that its bits are the same on every machine too."""
    q = np.random.default_rng(7).uniform(-1.5, 1.5, (n, n_coords))
    exps = path_fit.monomial_exponents(n_coords, degree)
    a = np.vstack([path_fit.design_matrix(q, exps)] + [path_fit.gradient_matrix(q, exps, j) for j in range(n_coords)])
    length = np.full(n, 0.3) + 0.01 * q[:, 0] * q[:, -1]
    arms = np.zeros((n, n_coords))
    for j in range(n_coords):
        x = q[:, j]
        length = length + 0.05 * (x - x * x * x / 6 + x * x * x * x * x / 120 - x * x * x * x * x * x * x / 5040)
        arms[:, j] = -0.05 * (1 - x * x / 2 + x * x * x * x / 24 - x * x * x * x * x * x / 720)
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
    b, v = rng.normal(size=(4, 3)), rng.normal(size=4)
    np.testing.assert_allclose(least_squares.matmul(a, b), a @ b, rtol=1e-14)
    np.testing.assert_allclose(least_squares.matmul(a, v), a @ v, rtol=1e-14)
    np.testing.assert_allclose(least_squares.matmul(v, b), v @ b, rtol=1e-14)
    assert least_squares.matmul(v, v) == pytest.approx(float(v @ v), rel=1e-14)


def test_the_same_bits_on_every_machine():
    """The fit's bits, as computed where this suite was written: any CPU, BLAS or thread count gives them, because
    only IEEE elementwise operations in a written order enter (a BLAS or LAPACK call, or numpy's SIMD ``power``,
    would differ between CPUs in the last bits)."""
    a, b = _path_like_problem(n_coords=2, degree=4, n=60)
    x = least_squares.solve(a, b)
    assert [v.hex() for v in x[:4]] == EXPECTED_BITS


#: Written by this code on the machine it was developed on (x86-64, OpenBLAS).
EXPECTED_BITS = ['0x1.332870fa280d0p-2', '0x1.933c554501678p-5', '0x1.92c548d3b1259p-5', '0x1.fa3186795345bp-14']


def test_a_rank_deficient_design_is_refused():
    x = np.linspace(0.0, 1.0, 9)
    for a in (np.ones((5, 2)), np.stack([x, x * x, x + x * x], axis=1)):  # exactly, and to round-off
        with pytest.raises(ValueError, match="combination of the ones before it"):
            least_squares.solve(a, np.ones(a.shape[0]))
    with pytest.raises(ValueError, match="at least as many rows"):
        least_squares.solve(np.ones((1, 2)), np.ones(1))
