"""Polynomial path fits: exact recovery of a polynomial, and moment arms are -dl/dq."""
from __future__ import annotations

import numpy as np

from colloc_balance.model import path_fit


def test_fit_recovers_a_known_polynomial():
    rng = np.random.default_rng(0)
    q = rng.uniform(-1, 1, (200, 2))
    exps = path_fit.monomial_exponents(2, 3)
    coef = rng.normal(size=len(exps)) * 0.01
    length = path_fit.evaluate(q, exps, coef)
    arms = path_fit.moment_arms(q, exps, coef)
    res = path_fit.fit_path(q, length, arms, q, length, arms)
    assert res.rms_length_mm < 1e-9 and res.rms_moment_arm_mm < 1e-9


def test_moment_arms_are_minus_length_gradient():
    rng = np.random.default_rng(1)
    exps = path_fit.monomial_exponents(3, 4)
    coef = rng.normal(size=len(exps))
    q = rng.uniform(-1, 1, (5, 3))
    h = 1e-6
    for j in range(3):
        dq = np.zeros(3)
        dq[j] = h
        fd = -(path_fit.evaluate(q + dq, exps, coef) - path_fit.evaluate(q - dq, exps, coef)) / (2 * h)
        np.testing.assert_allclose(path_fit.moment_arms(q, exps, coef)[:, j], fd, rtol=1e-7, atol=1e-8)


def test_exponent_count():
    assert len(path_fit.monomial_exponents(2, 3)) == 10  # C(5, 2)
    assert path_fit.monomial_exponents(0, 5) == [()]
