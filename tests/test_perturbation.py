"""Perturbation: the ramp-and-hold meets 0.4 g, 0.35 m/s and 0.10 m exactly, with continuous acceleration."""
from __future__ import annotations

import numpy as np
import pytest

from colloc_balance.problem import perturbation as pert


@pytest.fixture
def ramp():
    return pert.RampHold(0.4 * pert.G0, 0.35, 0.10, onset_s=0.0, direction=-1.0)


def test_three_numbers_exact(ramp):
    t = np.linspace(-0.1, 1.5, 160001)
    x, v, a = ramp.evaluate(t)
    assert np.max(np.abs(a)) == pytest.approx(0.4 * pert.G0, rel=1e-8)  # peak sampled at 10 us
    assert np.max(np.abs(v)) == pytest.approx(0.35, rel=1e-12)          # the cruise phase is exact
    assert x[-1] == pytest.approx(-0.10, abs=1e-15)                       # backward, exact at the hold
    assert np.all(x[t <= 0] == 0) and v[t <= 0].max() == 0


def test_profile_is_smooth_and_consistent(ramp):
    t = np.linspace(0, 1.0, 200001)
    x, v, a = ramp.evaluate(t)
    dt = t[1] - t[0]
    assert np.max(np.abs(np.diff(a))) < 1e-3  # continuous acceleration: no jumps on a 5 us grid
    # v and x are the exact integrals of a and v (trapezoid rule error O(dt^2))
    np.testing.assert_allclose(np.cumsum((a[1:] + a[:-1]) / 2) * dt, v[1:], atol=1e-8)
    np.testing.assert_allclose(np.cumsum((v[1:] + v[:-1]) / 2) * dt, x[1:], atol=1e-9)


def test_impossible_profile_is_refused():
    with pytest.raises(pert.PerturbationError, match="shorter"):
        pert.RampHold(1.0, 0.35, 0.05)


def test_trace_loader(tmp_path, ramp):
    t = np.linspace(0, 1.5, 1501)
    x, v, a = ramp.evaluate(t)
    f = tmp_path / "trace.csv"
    f.write_text("time_s,displacement_cm\n" + "\n".join(f"{ti},{xi * 100}" for ti, xi in zip(t, x)))
    tr = pert.load_trace(f)
    xt, vt, at = tr.evaluate(np.linspace(0.01, 1.4, 300))
    x2, v2, a2 = ramp.evaluate(np.linspace(0.01, 1.4, 300))
    # a cubic spline through 1 ms samples: its error is O(h^4) in x and O(h^3) in v, well under these; the bounds
    # are what a measured trace needs (0.1 um, 0.1 mm/s)
    np.testing.assert_allclose(xt, x2, atol=1e-7)
    np.testing.assert_allclose(vt, v2, atol=1e-4)
    np.testing.assert_allclose(at, a2, atol=0.05)  # spline second derivative of 1 ms samples


@pytest.mark.parametrize("text,match", [
    ("t,x\n0,0\n", "header"),
    ("time_s,displacement_m\n0,0\n1,0\n", "at least 4 rows"),
    ("time_s,displacement_m\n0,0\n1,0\n0.5,0\n2,0\n", "increase"),
    ("time_s,displacement_m\n0,a\n1,0\n2,0\n3,0\n", "non-numeric"),
])
def test_bad_trace_files(tmp_path, text, match):
    f = tmp_path / "bad.csv"
    f.write_text(text)
    with pytest.raises(pert.PerturbationError, match=match):
        pert.load_trace(f)
