"""The mirror symmetry of the 3D model: both feet held, identical legs, a platform moving along the sagittal axis.

Reflected in the sagittal (x-y) plane, z -> -z, gait2392 maps onto itself with every right body onto its left
mate at equal coordinate values (the left leg's coordinates are defined mirrored). A backward or forward platform
motion from a symmetric standing posture, with each left muscle's excitation equal to its right mate's, therefore
keeps the motion symmetric: pelvis_tz, pelvis_list and pelvis_rotation stay 0 and every left coordinate equals its
right mate. On that motion

- the inverse dynamics' rows of the three lateral pelvis coordinates vanish and each left leg row equals its
  right mate's, so the right leg's rows and the pelvis's sagittal rows are the whole set of equations;
- each left foot multiplier is its right mate's mirrored: force (x, y, -z), moment (a pseudo-vector: -x, -y, z),
  the locked joint's moment as it is; the same signs relate the two feet's constraint residuals.

``sagittal_half`` gives the maps between the full model's columns and the half's (pelvis tx, ty, tilt and the
right leg's seven coordinates; the right leg's 46 muscles; the right foot's seven multipliers) and the rows the
half keeps. The muscle paths are fitted per leg, so a left path differs from its mirrored right one (0.02 mm at
standing, up to 0.12 mm within 0.2 rad of it: a property of the shipped model file): the half model takes the
right leg's.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

#: The pelvis coordinates the symmetric motion keeps, and those it holds at 0.
PELVIS_KEPT = ("pelvis_tx", "pelvis_ty", "pelvis_tilt")
PELVIS_LATERAL = ("pelvis_tz", "pelvis_list", "pelvis_rotation")
#: Signs that turn a right foot's constraint rows (force or position x, y, z; moment or orientation x, y, z)
#: into its left mate's under the reflection z -> -z; a locked joint's row keeps its sign.
FOOT_MIRROR = (1.0, 1.0, -1.0, -1.0, -1.0, 1.0)


@dataclass(frozen=True)
class SagittalHalf:
    """The half of a 3D model that a symmetric motion needs, and its maps to the full model's columns."""

    coordinates: tuple[str, ...]  # the half's coordinates: PELVIS_KEPT, then the right leg's
    muscles: tuple[str, ...]  # the right leg's muscles
    expand_q: np.ndarray  # n_q x n_q_half: full q (rad, m) = expand_q @ half q (the same for qd, qdd)
    expand_m: np.ndarray  # n_m x n_m_half: each right muscle's value for itself and for its left mate
    expand_lam: np.ndarray  # n_c x n_c_half: the right foot's multipliers, the left foot's mirrored
    kept_q_rows: np.ndarray  # the full model's coordinate rows (equations) the half keeps
    kept_m_rows: np.ndarray  # the full model's muscle rows the half keeps (the right leg's)
    kept_c_rows: np.ndarray  # the full model's constraint rows the half keeps (the right foot's)

    @property
    def n_q(self) -> int:
        return len(self.coordinates)

    @property
    def n_m(self) -> int:
        return len(self.muscles)


def _mate(name: str) -> str | None:
    return name[:-2] + "_l" if name.endswith("_r") else None


def sagittal_half(model) -> SagittalHalf:
    """The symmetric half of a 3D model with both feet held (``SagittalHalf``); ValueError, saying what is
    missing, for a model without the mirror structure (a sagittal model, a tree rooted at a foot, a right
    coordinate, muscle or foot without its left mate)."""
    if not model.is_3d:
        raise ValueError("the symmetric half model is for 3D models (a sagittal model is one lumped leg already)")
    if model.root != "platform":
        raise ValueError("the symmetric half model needs the pelvis-rooted tree (tree_root: none)")
    coords = list(model.coordinates)
    for c in PELVIS_KEPT + PELVIS_LATERAL:
        if c not in coords:
            raise ValueError(f"the symmetric half model needs the pelvis coordinate {c}")
    right = [c for c in coords if c.endswith("_r")]
    missing = [c for c in right if _mate(c) not in coords]
    if missing or len(right) * 2 + len(PELVIS_KEPT + PELVIS_LATERAL) != len(coords):
        raise ValueError(f"every leg coordinate needs its mate on the other side (unmatched: {missing or 'left'})")
    half_coords = list(PELVIS_KEPT) + right
    expand_q = np.zeros((len(coords), len(half_coords)))
    for j, c in enumerate(half_coords):
        expand_q[coords.index(c), j] = 1.0
        if _mate(c):
            expand_q[coords.index(_mate(c)), j] = 1.0

    names = [m.name for m in model.muscles]
    right_m = [n for n in names if n.endswith("_r")]
    unmatched = [n for n in right_m if _mate(n) not in names]
    if unmatched or 2 * len(right_m) != len(names):
        raise ValueError(f"every muscle needs its mate on the other leg (unmatched: {unmatched or 'left'})")
    expand_m = np.zeros((len(names), len(right_m)))
    for j, n in enumerate(right_m):
        expand_m[names.index(n), j] = expand_m[names.index(_mate(n)), j] = 1.0

    bodies = [f.body for f in model.feet]
    if len(bodies) != 2 or not bodies[0].endswith("_r") or bodies[1] != _mate(bodies[0]):
        raise ValueError(f"the symmetric half model needs a right foot and its left mate, in that order (found {bodies})")
    r_foot, l_foot = model.feet
    n_r = 6 + len(r_foot.locked_coordinates)
    if [_mate(c) for c in r_foot.locked_coordinates] != list(l_foot.locked_coordinates):
        raise ValueError("the two feet lock different joints")
    signs = np.array(FOOT_MIRROR + (1.0,) * len(r_foot.locked_coordinates))
    expand_lam = np.vstack([np.eye(n_r), np.diag(signs)])
    return SagittalHalf(coordinates=tuple(half_coords), muscles=tuple(right_m), expand_q=expand_q,
                        expand_m=expand_m, expand_lam=expand_lam,
                        kept_q_rows=np.array([coords.index(c) for c in half_coords]),
                        kept_m_rows=np.array([names.index(n) for n in right_m]),
                        kept_c_rows=np.arange(n_r))
