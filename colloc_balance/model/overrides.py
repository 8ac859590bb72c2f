"""Model constants changed by a problem file (``model_overrides:``) without editing the model file.

A subject of a population, or one point of a sensitivity study, is the shipped model with a few
constants changed:

    model_overrides:
      strength_scale: 0.7                  # every muscle's max isometric force x 0.7
      strength_scale_of: {soleus: 0.5, "*gas": 0.8}   # named muscles or fnmatch patterns (x the above)
      activation_time_constant_s: 0.02
      deactivation_time_constant_s: 0.08
      tendon_strain_at_one_norm_force: 0.06
      cop_toe_limit_m: 0.15                # the toe end of the support (CoP limit), root-body frame
      body_mass_scale: 1.2                 # every body's mass and inertia x 1.2

Overrides are part of the resolved problem, so they enter the case's configuration hash.
"""
from __future__ import annotations

import fnmatch
import math
from dataclasses import replace

from colloc_balance.model.model import Model

#: key -> what it must be (the text of the error message when it is not).
KEYS = {
    "strength_scale": "a number > 0 (multiplies every muscle's max isometric force)",
    "strength_scale_of": "a mapping muscle name or fnmatch pattern -> number > 0",
    "activation_time_constant_s": "a time constant in s, > 0",
    "deactivation_time_constant_s": "a time constant in s, > 0",
    "tendon_strain_at_one_norm_force": "a strain > 0 (0.049 in OpenSim's default)",
    "cop_toe_limit_m": "the toe end of the support in m, ahead of the heel",
    "body_mass_scale": "a number > 0 (multiplies every body's mass and inertia)",
}


class OverrideError(ValueError):
    """A bad override: ``key`` (dotted, under model_overrides), what was found, what is expected."""

    def __init__(self, key: str, found, expected: str):
        self.key, self.found, self.expected = key, found, expected
        super().__init__(f"model_overrides.{key}: found {found!r}; expected {expected}")


def _positive(key: str, v) -> float:
    if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v) or v <= 0:
        raise OverrideError(key, v, KEYS.get(key.split(".")[0], "a number > 0"))
    return float(v)


def muscles_matching(model: Model, pattern: str) -> list[str]:
    """Names of the muscles ``pattern`` (a name or an fnmatch pattern) selects."""
    return [m.name for m in model.muscles if fnmatch.fnmatchcase(m.name, pattern)]


def validate_overrides(raw, model: Model) -> dict:
    """The ``model_overrides`` mapping checked against ``model``; values as floats."""
    if not isinstance(raw, dict):
        raise OverrideError("", raw, "a mapping of " + ", ".join(KEYS))
    out: dict = {}
    for key, v in raw.items():
        if key not in KEYS:
            raise OverrideError(key, v, "one of " + ", ".join(KEYS))
        if key == "strength_scale_of":
            if not isinstance(v, dict) or not v:
                raise OverrideError(key, v, KEYS[key])
            out[key] = {}
            for pat, s in v.items():
                if not muscles_matching(model, str(pat)):
                    raise OverrideError(f"{key}.{pat}", pat, "a muscle name or pattern of the model, e.g. "
                                        + ", ".join(m.name for m in model.muscles[:3]) + " or 'glut_*'")
                out[key][str(pat)] = _positive(f"{key}.{pat}", s)
        elif key == "cop_toe_limit_m":
            heel = max(f.heel_x_m for f in model.feet) if model.is_3d else model.contact.heel_x_m
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not v > heel:
                raise OverrideError(key, v, f"{KEYS[key]} (heel at {heel:.3f} m)")
            out[key] = float(v)
        else:
            out[key] = _positive(key, v)
    return out


def apply_overrides(model: Model, overrides: dict) -> Model:
    """``model`` with the (validated) overrides applied; the model itself is unchanged."""
    if not overrides:
        return model
    scale = {m.name: overrides.get("strength_scale", 1.0) for m in model.muscles}
    for pat, s in overrides.get("strength_scale_of", {}).items():
        for name in muscles_matching(model, pat):
            scale[name] *= s
    muscles = tuple(replace(m, max_isometric_force_N=m.max_isometric_force_N * scale[m.name]) for m in model.muscles)
    mm = model.muscle_model
    mm = replace(mm, **{k: overrides[k] for k in ("activation_time_constant_s", "deactivation_time_constant_s",
                                                 "tendon_strain_at_one_norm_force") if k in overrides})
    contact, feet = model.contact, model.feet
    if "cop_toe_limit_m" in overrides:  # 3D models: every foot's sole, in its own body frame
        if model.is_3d:
            feet = tuple(replace(f, toe_x_m=overrides["cop_toe_limit_m"]) for f in feet)
        else:
            contact = replace(contact, toe_x_m=overrides["cop_toe_limit_m"])
    bodies = model.bodies
    if "body_mass_scale" in overrides:
        k = overrides["body_mass_scale"]
        bodies = tuple(replace(b, mass_kg=b.mass_kg * k, inertia_kg_m2=tuple(i * k for i in b.inertia_kg_m2))
                       for b in bodies)
    return replace(model, muscles=muscles, muscle_model=mm, contact=contact, feet=feet, bodies=bodies)
