"""The platform's motion in a problem file: ``perturbation`` and its direction, the start off balance
(``start_offset_deg``) and a family's profiles (``perturbations``)."""
from __future__ import annotations

import math

from colloc_balance.problem import perturbation as pert
from colloc_balance.problem.control import Control
from colloc_balance.problem.problem import Problem
from colloc_balance.problem.dotted import merge_documents
from colloc_balance.problem.sections import ProblemFileError, problem_reader
from colloc_balance.reader import Reader


def direction_deg_of(r: Reader, d: dict, model) -> float:
    """The floor's direction of motion (deg, 0 = backward, 90 = toward the right) from ``direction_deg``
    or else ``direction`` (backward = 0, forward = 180; ``direction_deg`` wins, so a case file can turn
    its base file's direction); a sagittal model takes 0 or 180 only."""
    if "direction" in d:
        r.choice(d, "direction", "perturbation", ("backward", "forward"), "backward")
    if "direction_deg" in d:
        deg = r.number(d, "direction_deg", "perturbation", lo=-360.0, hi=360.0) % 360.0
    else:
        deg = 0.0 if r.choice(d, "direction", "perturbation", ("backward", "forward"), "backward") == "backward" \
            else 180.0
    if not model.is_3d and deg not in (0.0, 180.0):
        raise r.err("perturbation.direction_deg", d.get("direction_deg"),
                    "0 (backward) or 180 (forward) for a sagittal model, which cannot move sideways; use a 3D "
                    "model (models/gait2392_3d.yaml) for other directions")
    return deg


def platform_motion(r: Reader, d: dict, direction_deg: float = 0.0):
    """The platform's motion along its axis; backward (-1) except for 180 deg (forward, +1): other
    directions turn the platform axis instead (``ocp.directed_model``)."""
    kind = r.choice(d, "type", "perturbation", ("ramp_hold", "trace", "none"))
    sign = 1.0 if direction_deg == 180.0 else -1.0
    if kind == "none":
        extra = sorted(set(d) - {"type", "direction", "direction_deg"})
        if extra:
            raise r.err(f"perturbation.{extra[0]}", d[extra[0]], "no motion keys with type: none (the platform stands "
                        "still; on the command line replace the whole mapping: --set 'perturbation={type: none}')")
        return pert.Still()
    if kind == "trace":
        r.unknown(d, "perturbation", {"type", "direction", "direction_deg", "file"})
        f = d.get("file")
        if not isinstance(f, str):
            raise r.err("perturbation.file", f, "the path of a CSV trace (time_s, displacement_m|cm|mm)")
        try:
            tr = pert.load_trace(f)
        except pert.PerturbationError as exc:
            raise r.err("perturbation.file", f, str(exc)) from exc
        return pert.Trace(tr.time_s, sign * tr.displacement_m, tr.source)
    r.unknown(d, "perturbation", {"type", "direction", "direction_deg", "peak_acceleration_g", "peak_velocity_cm_s",
                                  "displacement_cm", "onset_s"})
    try:
        return pert.RampHold(
            peak_acceleration_m_s2=r.number(d, "peak_acceleration_g", "perturbation", default=0.4, lo=0.0, strict_lo=True) * pert.G0,
            peak_velocity_m_s=r.number(d, "peak_velocity_cm_s", "perturbation", default=35.0, lo=0.0, strict_lo=True) / 100,
            displacement_m=r.number(d, "displacement_cm", "perturbation", default=10.0, lo=0.0, strict_lo=True) / 100,
            onset_s=r.number(d, "onset_s", "perturbation", default=0.0, lo=0.0),
            direction=sign)
    except pert.PerturbationError as exc:
        raise r.err("perturbation", d, str(exc)) from exc


def start_offset_of(r: Reader, raw, key: str, model) -> dict:
    """``start_offset_deg``: {coordinate: deg} added to the quiet-standing posture at the window start (the
    body starts off balance, at rest; its muscles as in quiet standing) -> {coordinate: rad}."""
    if raw is None:
        return {}
    if not isinstance(raw, dict) or not raw:
        raise r.err(key, raw, "a mapping {coordinate: degrees}, e.g. {ankle_dorsiflexion: 2.0}")
    if model.is_3d:
        raise r.err(key, raw, "a sagittal model (a 3D start off balance would also have to keep the feet on the "
                    "platform)")
    out = {}
    for c, v in raw.items():
        if c not in model.coordinates:
            raise r.err(f"{key}.{c}", c, f"a coordinate of the model ({', '.join(model.coordinates)})")
        out[c] = math.radians(r.number(raw, c, key, lo=-20.0, hi=20.0))
    return out


def family_of(r: Reader, raw, base: dict, direction_deg: float, control: Control, model) -> tuple:
    """``perturbations``: a list of {name, ...keys of ``perturbation`` that differ, start_offset_deg}, each
    merged onto ``perturbation`` (an entry of another ``type`` replaces it); solved together with one
    feedback law (delayed_feedback only). Entries: (name, perturbation, spec, start offset {coordinate: rad})."""
    if raw is None:
        return ()
    if not control.feedback:
        raise r.err("perturbations", "<list>", "control.mode: delayed_feedback (a family of profiles shares one "
                    "feedback law; open-loop profiles are independent problems: give each its own file)")
    if not isinstance(raw, list) or len(raw) < 2:
        raise r.err("perturbations", raw, "a list of at least two {name: ..., <perturbation keys>} mappings")
    out, names = [], set()
    for i, item in enumerate(raw):
        key = f"perturbations[{i}]"
        if not isinstance(item, dict) or not isinstance(item.get("name"), str) or not item["name"] \
                or "/" in item["name"] or item["name"] in names:
            raise r.err(f"{key}.name", item if not isinstance(item, dict) else item.get("name"),
                        "a unique profile name (no slashes) and the perturbation keys that differ")
        names.add(item["name"])
        spec = profile_spec(base, {k: v for k, v in item.items() if k not in ("name", "start_offset_deg")})
        sub = problem_reader(r.file)
        sub.err = lambda k, found, expected, key=key: ProblemFileError(  # name the list entry, not perturbation
            r.file, k.replace("perturbation", key, 1), found, expected)
        offset = start_offset_of(r, item.get("start_offset_deg"), f"{key}.start_offset_deg", model)
        out.append((item["name"], platform_motion(sub, spec, direction_deg), spec, offset))
    return tuple(out)


def profile_of(problem: Problem, keys: dict, source: str = "--profile"):
    """Another platform profile for ``problem``: its own ``perturbation`` with ``keys`` (perturbation keys, e.g.
    {"peak_acceleration_g": 0.25}) changed, read as a problem file reads it (an entry of another ``type``
    replaces the mapping). The perturbation and its spec (the merged keys); errors name ``source``."""
    spec = profile_spec(problem.perturbation_spec, keys)
    return platform_motion(problem_reader(source), spec, problem.direction_deg), spec


def profile_spec(base: dict, keys: dict) -> dict:
    """``keys`` (perturbation keys that differ) merged onto ``base`` (a ``perturbation`` mapping); keys of another
    ``type`` replace it."""
    same_type = keys.get("type", base.get("type", "ramp_hold")) == base.get("type", "ramp_hold")
    return merge_documents(base, keys) if same_type else dict(keys)
