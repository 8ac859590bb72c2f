"""De Groote et al. (2016) Hill-type musculotendon model, as in OpenSim's DeGrooteFregly2016Muscle.

Works on CasADi SX/MX or plain floats (only ``exp``, ``log``, ``sqrt``, ``sinh``,
``asinh`` are used, through ``casadi``'s overloads). Normalised quantities carry a
tilde in the literature; here they are suffixed ``_n``: fibre length / optimal
fibre length, fibre velocity / (max contraction velocity * optimal fibre length),
tendon length / tendon slack length, tendon force / max isometric force.

State: normalised tendon force ``ft_n``; control: its time derivative ``dft_n`` (1/s)
(implicit contraction dynamics). Rigid tendon as an option.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import casadi as ca

# Active force-length: sum of three Gaussian-like terms (De Groote 2016, Table S1; OpenSim's b-constants).
B_ACTIVE = (
    (0.8150671134243542, 1.055033428970575, 0.162384573599574, 0.063303448465465),
    (0.433004984392647, 0.716775413397760, -0.029947116970696, 0.200356847296188),
    (0.1, 1.0, 0.353553390593274, 0.0),
)
# Force-velocity: fV = d1 asinh(d2 v + d3) + d4
D_FV = (-0.3211346127989808, -8.149, -0.374, 0.8825327733249912)
KPE = 4.0
MIN_NORM_FIBER_LENGTH = 0.2
# Tendon: fT = c1 exp(kT (lT_n - c2)) - c3
C1, C2, C3 = 0.2, 1.0, 0.2


def tendon_stiffness_kT(strain_at_one_norm_force: float = 0.049) -> float:
    """kT such that fT(1 + strain) = 1 (OpenSim's definition)."""
    return math.log((1.0 + C3) / C1) / (1.0 + strain_at_one_norm_force - C2)


def active_force_length(lm_n):
    """Active force-length multiplier (-)."""
    out = 0
    for b1, b2, b3, b4 in B_ACTIVE:
        out = out + b1 * ca.exp(-0.5 * (lm_n - b2) ** 2 / (b3 + b4 * lm_n) ** 2)
    return out


def passive_force_length(lm_n, e0: float = 0.6):
    """Passive fibre force multiplier (-), zero at the minimum normalised fibre length 0.2."""
    offset = math.exp(KPE * (MIN_NORM_FIBER_LENGTH - 1.0) / e0)
    denom = math.exp(KPE) - offset
    return (ca.exp(KPE * (lm_n - 1.0) / e0) - offset) / denom


def force_velocity(v_n):
    """Force-velocity multiplier (-) of the normalised fibre velocity (lengthening +)."""
    d1, d2, d3, d4 = D_FV
    return d1 * ca.asinh(d2 * v_n + d3) + d4


def force_velocity_inverse(fv):
    """Normalised fibre velocity giving multiplier ``fv`` (exact inverse of ``force_velocity``)."""
    d1, d2, d3, d4 = D_FV
    return (ca.sinh((fv - d4) / d1) - d3) / d2


def tendon_force_length(lt_n, kT: float):
    """Normalised tendon force of the normalised tendon length."""
    return C1 * ca.exp(kT * (lt_n - C2)) - C3


def tendon_length_from_force(ft_n, kT: float):
    """Normalised tendon length giving normalised force ``ft_n`` (inverse of the tendon curve)."""
    return ca.log((ft_n + C3) / C1) / kT + C2


@dataclass(frozen=True)
class MuscleConstants:
    """Per-muscle constants (SI)."""

    max_isometric_force_N: float
    optimal_fiber_length_m: float
    tendon_slack_length_m: float
    pennation_angle_rad: float
    max_contraction_velocity_lopt_per_s: float
    kT: float
    e0: float
    fiber_damping: float

    @property
    def width_m(self) -> float:
        """Constant fibre-projection height l_opt sin(alpha_opt) (m)."""
        return self.optimal_fiber_length_m * math.sin(self.pennation_angle_rad)


def fiber_geometry(c: MuscleConstants, l_mt, l_t):
    """(normalised fibre length, cos pennation) for musculotendon length and tendon length (m)."""
    w = l_mt - l_t
    l_m = ca.sqrt(w ** 2 + c.width_m ** 2)
    return l_m / c.optimal_fiber_length_m, w / l_m


def contraction_residual(c: MuscleConstants, a, ft_n, dft_n, l_mt, v_mt):
    """Implicit contraction dynamics residual (normalised force): zero when the fibre and the
    tendon are in equilibrium. Also returns the normalised fibre length and velocity."""
    lt_n = tendon_length_from_force(ft_n, c.kT)
    lm_n, cos_a = fiber_geometry(c, l_mt, lt_n * c.tendon_slack_length_m)
    # tendon velocity from the force derivative: d lT_n / d fT = 1 / (kT (fT + c3))
    v_t = c.tendon_slack_length_m * dft_n / (c.kT * (ft_n + C3))
    v_m = cos_a * (v_mt - v_t)
    v_n = v_m / (c.max_contraction_velocity_lopt_per_s * c.optimal_fiber_length_m)
    fiber = a * active_force_length(lm_n) * force_velocity(v_n) + passive_force_length(lm_n, c.e0) \
        + c.fiber_damping * v_n
    return fiber * cos_a - ft_n, lm_n, v_n


def tendon_force_derivative(c: MuscleConstants, a, ft_n, l_mt, v_mt):
    """Explicit contraction dynamics: d ft_n / dt (1/s) that satisfies the residual (no damping).

    Needs a * fL > 0 (activation bounded away from 0)."""
    lt_n = tendon_length_from_force(ft_n, c.kT)
    lm_n, cos_a = fiber_geometry(c, l_mt, lt_n * c.tendon_slack_length_m)
    fv = (ft_n / cos_a - passive_force_length(lm_n, c.e0)) / (a * active_force_length(lm_n))
    v_n = force_velocity_inverse(fv)
    v_m = v_n * c.max_contraction_velocity_lopt_per_s * c.optimal_fiber_length_m
    v_t = v_mt - v_m / cos_a
    return v_t * c.kT * (ft_n + C3) / c.tendon_slack_length_m


def rigid_tendon_force(c: MuscleConstants, a, l_mt, v_mt):
    """Normalised tendon force with an inextensible tendon."""
    lm_n, cos_a = fiber_geometry(c, l_mt, c.tendon_slack_length_m)
    v_n = cos_a * v_mt / (c.max_contraction_velocity_lopt_per_s * c.optimal_fiber_length_m)
    fiber = a * active_force_length(lm_n) * force_velocity(v_n) + passive_force_length(lm_n, c.e0) \
        + c.fiber_damping * v_n
    return fiber * cos_a
