"""Support-surface translation (formulation section 2): analytic ramp-and-hold or a measured trace.

Ramp and hold: a sin^2 acceleration pulse up to the peak velocity, a constant-velocity
cruise, a mirrored sin^2 deceleration pulse, then hold. The acceleration is continuous
(C^1 in fact), and the three published numbers are met exactly:

    pulse duration  T1 = 2 V / A          (sin^2 pulse: mean = A / 2)
    pulse distance  V T1 / 2              (each of the two pulses)
    cruise          Tc = (D - V T1) / V   (must be >= 0)

All functions return SI values (m, m/s, m/s^2) along the platform axis; ``direction``
-1 is a backward translation.
"""
from __future__ import annotations

import csv
import math
from dataclasses import dataclass
from functools import cached_property
from pathlib import Path

import numpy as np
from scipy.interpolate import CubicSpline

G0 = 9.80665  # standard gravity (m/s^2), to turn "0.4 g" into SI


class PerturbationError(ValueError):
    """The perturbation cannot meet its parameters or its trace file is unusable."""


@dataclass(frozen=True)
class RampHold:
    """Smooth ramp-and-hold translation; parameters SI (m/s^2, m/s, m, s)."""

    peak_acceleration_m_s2: float
    peak_velocity_m_s: float
    displacement_m: float
    onset_s: float = 0.0
    direction: float = -1.0

    def __post_init__(self):
        a, v, d = self.peak_acceleration_m_s2, self.peak_velocity_m_s, self.displacement_m
        if min(a, v, d) <= 0:
            raise PerturbationError("peak acceleration, peak velocity and displacement must all be > 0")
        if d < v * self.pulse_s:
            raise PerturbationError(
                f"displacement {d} m is shorter than the {v * self.pulse_s:.4f} m the two acceleration pulses "
                f"need at {a} m/s^2 and {v} m/s; raise the displacement or the acceleration")

    @property
    def pulse_s(self) -> float:
        return 2.0 * self.peak_velocity_m_s / self.peak_acceleration_m_s2

    @property
    def cruise_s(self) -> float:
        return (self.displacement_m - self.peak_velocity_m_s * self.pulse_s) / self.peak_velocity_m_s

    @property
    def duration_s(self) -> float:
        return 2.0 * self.pulse_s + self.cruise_s

    def evaluate(self, t) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(position m, velocity m/s, acceleration m/s^2) of the platform at times t (s)."""
        values = np.array([self.at(float(ti)) for ti in np.atleast_1d(np.asarray(t, float))]).reshape(-1, 3)
        return values[:, 0], values[:, 1], values[:, 2]

    def at(self, t: float) -> np.ndarray:
        """[position m, velocity m/s, acceleration m/s^2] at one time t (s). Phase 1 is the
        acceleration pulse a = A sin^2(pi s / T1) = A/2 (1 - cos(w s)), phase 2 the cruise at peak
        velocity, phase 3 the mirrored deceleration pulse, then the hold."""
        a_pk, v_pk, t1, tc = self.peak_acceleration_m_s2, self.peak_velocity_m_s, self.pulse_s, self.cruise_s
        s, w = t - self.onset_s, 2 * math.pi / t1
        x1 = 0.25 * a_pk * t1 ** 2
        if s <= 0:
            out = (0.0, 0.0, 0.0)
        elif s <= t1:
            out = (0.5 * a_pk * (s * s / 2 + (math.cos(w * s) - 1) / w ** 2), 0.5 * a_pk * (s - math.sin(w * s) / w),
                   0.5 * a_pk * (1 - math.cos(w * s)))
        elif s <= t1 + tc:
            out = (x1 + v_pk * (s - t1), v_pk, 0.0)
        elif s <= 2 * t1 + tc:
            r = s - t1 - tc
            out = (x1 + v_pk * tc + v_pk * r - 0.5 * a_pk * (r * r / 2 + (math.cos(w * r) - 1) / w ** 2),
                   v_pk - 0.5 * a_pk * (r - math.sin(w * r) / w), -0.5 * a_pk * (1 - math.cos(w * r)))
        else:
            out = (self.displacement_m, 0.0, 0.0)
        return self.direction * np.array(out)


@dataclass(frozen=True)
class Still:
    """No platform motion (``type: none``): a start off balance (``start_offset_deg``) is then the whole
    perturbation."""

    def evaluate(self, t) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        z = np.zeros(np.atleast_1d(np.asarray(t, float)).shape)
        return z, z.copy(), z.copy()

    def at(self, t: float) -> np.ndarray:
        return np.zeros(3)


@dataclass(frozen=True)
class Trace:
    """A measured displacement trace, interpolated by a C^2 cubic spline (m, s)."""

    time_s: np.ndarray
    displacement_m: np.ndarray
    source: str = ""

    @cached_property
    def _spline(self) -> CubicSpline:
        return CubicSpline(self.time_s, self.displacement_m, bc_type="clamped")

    def evaluate(self, t) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        t = np.atleast_1d(np.asarray(t, float))
        spline = self._spline
        tc = np.clip(t, self.time_s[0], self.time_s[-1])
        x = spline(tc)
        inside = (t >= self.time_s[0]) & (t <= self.time_s[-1])
        return x, np.where(inside, spline(tc, 1), 0.0), np.where(inside, spline(tc, 2), 0.0)

    def at(self, t: float) -> np.ndarray:
        """[position m, velocity m/s, acceleration m/s^2] at one time t (s)."""
        return np.array([v[0] for v in self.evaluate(t)])


_UNITS = {"m": 1.0, "cm": 0.01, "mm": 0.001}


def load_trace(path: str | Path) -> Trace:
    """Read a CSV with a header ``time_s,displacement_<m|cm|mm>`` and one row per sample."""
    path = Path(path)
    if not path.is_file():
        raise PerturbationError(f"{path}: no such trace file (CSV with columns time_s, displacement_m|cm|mm)")
    try:
        with path.open(newline="") as fh:
            rows = list(csv.reader(fh))
    except UnicodeDecodeError as exc:
        raise PerturbationError(f"{path}: binary data; expected a CSV text file") from exc
    if not rows:
        raise PerturbationError(f"{path}: empty trace file")
    header = [h.strip() for h in rows[0]]
    if len(header) != 2 or header[0] != "time_s" or not header[1].startswith("displacement_") \
            or header[1].split("_", 1)[1] not in _UNITS:
        raise PerturbationError(f"{path}: header {header}; expected 'time_s,displacement_m' "
                                "(or displacement_cm / displacement_mm)")
    scale = _UNITS[header[1].split("_", 1)[1]]
    try:
        data = np.array([[float(c) for c in r] for r in rows[1:] if r], float)
    except ValueError as exc:
        raise PerturbationError(f"{path}: non-numeric value ({exc})") from exc
    if data.ndim != 2 or data.shape[0] < 4 or data.shape[1] != 2:
        raise PerturbationError(f"{path}: expected at least 4 rows of two numbers")
    if not np.all(np.isfinite(data)):
        raise PerturbationError(f"{path}: non-finite value (nan or inf) in row {int(np.argmax(~np.all(np.isfinite(data), axis=1))) + 2}")
    if np.any(np.diff(data[:, 0]) <= 0):
        raise PerturbationError(f"{path}: time_s must increase strictly")
    return Trace(data[:, 0], data[:, 1] * scale, str(path))
