"""The reported peaks: of the cubic Hermite interpolant between the points, not of the samples alone."""
import numpy as np
import pytest

from colloc_balance.transcription.outcomes import peak_of, peaks_of


def test_peak_of_a_cubic_is_exact_between_samples():
    """A cubic is its own Hermite interpolant, so its maximum is found exactly, wherever it falls."""
    t = np.array([0.0, 0.3, 0.7, 1.0])
    y = lambda s: -(s - 0.5) ** 3 + -(s - 0.5) ** 2 + 2.0  # noqa: E731
    dy = lambda s: -3 * (s - 0.5) ** 2 - 2 * (s - 0.5)  # noqa: E731
    peak = peak_of(t, y(t), dy(t))
    dense = np.linspace(0, 1, 100001)
    assert peak.value == pytest.approx(y(dense).max(), abs=1e-12)
    # an interior maximum: y = 1 - (s - 0.45)^2 has its top between samples 0.3 and 0.7
    peak = peak_of(t, 1 - (t - 0.45) ** 2, -2 * (t - 0.45))
    assert peak.value == pytest.approx(1.0, abs=1e-12) and peak.k == 1
    assert max(1 - (t - 0.45) ** 2) < 1 - 0.02  # the samples alone miss it by 0.0225


def test_peaks_of_reads_the_interpolant_with_rates_and_the_samples_without():
    t = np.linspace(0.0, 1.0, 11)
    w = 2 * np.pi * 1.15  # a peak of each sign between samples
    q = np.vstack([np.radians(10) * np.sin(w * t)] * 3)
    rq = np.vstack([np.radians(10) * w * np.cos(w * t)] * 3)
    coords = ["ankle_dorsiflexion", "knee_flexion", "hip_flexion"]
    x, xd = 2.0 * np.sin(w * t), 2.0 * w * np.cos(w * t)
    sampled = peaks_of(coords, q, x, np.zeros_like(t))
    smooth = peaks_of(coords, q, x, np.zeros_like(t), times=t,
                      rates={"q": rq, "x_cm": xd, "theta_rad": np.zeros_like(t)})
    for k in ("knee_flexion_deg", "hip_flexion_deg", "ankle_dorsiflexion_deg", "ankle_plantarflexion_deg"):
        assert smooth[k] == pytest.approx(10.0, abs=0.01), k  # the true peak; Hermite error ~h^4
        assert sampled[k] < 10.0 - 0.05, k
    assert smooth["com_cm"] == pytest.approx(2.0, abs=0.002)
    assert smooth["trunk_deg"] == 0.0
