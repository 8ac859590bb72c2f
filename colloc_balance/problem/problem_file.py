"""Problem files (YAML) -> a typed, validated ``Problem`` (SI inside).

A problem file may ``extends: other.yaml`` (relative path): the other file is read first
and this file's keys override it, mapping by mapping. ``extends: [a.yaml, b.yaml]`` reads
them in order (b's keys override a's), then this file's: a case's weights from one file and
a shared design (say, a feedback law) from another. Units at this edge follow the key
names (``_cm``, ``_deg``, ``_g``, ``_s``); the ``Problem`` holds SI values only.
Every error names the file, the key, what was found and what was expected.
"""
from __future__ import annotations

import functools
import hashlib
import json
import math
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import yaml

from colloc_balance.model.overrides import apply_overrides
from colloc_balance.model.schema import shown_value
from colloc_balance.problem import perturbation as pert
from colloc_balance.problem.control import Control, parse_control

FORMAT_ID = "colloc_balance.problem/1"
SCHEMES = ("hermite-simpson", "trapezoidal")
PARAMETERISATIONS = ("mesh", "spline")
LEGS = ("identical", "independent")
DELAY_MODES = ("quiet_standing", "free_constant")
TENDONS = ("elastic", "rigid")
HESSIANS = ("exact", "limited-memory")
#: How the NLP's derivatives are built: per-point derivatives and the chain rule (``derivatives``
#: module, ~1 s set-up) or CasADi's differentiation of the whole expanded graph (~20 s at 50 intervals).
DERIVATIVES = ("structured", "expanded")
#: Keys that change the speed and never the answer, left out of ``Problem.config_hash``: compiled
#: per-point functions perform the same operations in the same order (the same iterates to the last bit).
SPEED_ONLY_KEYS = frozenset({"solver.compile"})
#: Keys that say where a solve starts, not what it solves, so they stay out of the configuration hash (as
#: ``--start-from`` does): ``family_start``
START_ONLY_KEYS = frozenset({"family_start"})
#: ``family_start``: ``together`` (every profile from ``control.start`` at once, one fit of the shared gains) or
#: ``alone`` (every profile solved alone first, into OUT/<case>/alone/, then the family from those optima)
FAMILY_STARTS = ("together", "alone")
#: ``symmetry``: auto (the half model wherever the motion stays symmetric), sagittal (insist on it), none
SYMMETRIES = ("auto", "sagittal", "none")
LINEAR_SOLVERS = ("mumps", "ma27", "ma57", "ma77", "ma86", "ma97")
#: Effort measures (``effort.measure``): sum_j a_j^2, sum_j a_j^3, or sum_j w_j a_j^2 with w_j the
#: muscle volume (max isometric force x optimal fibre length) normalised to sum to the muscle count.
EFFORT_MEASURES = ("activation_squared", "activation_cubed", "volume_weighted_activation_squared")
#: Default effort scale s_mu of each measure (formulation section 6): for activation_squared the effort term
#: of set2_cond3 (k_x 20, k_theta 100, k_mu 0.005) is 0.34 x its CoM + trunk terms; the others give
#: the same effort term along that optimum (benchmarks/effort_scale.py, 50 intervals).
CALIBRATED_EFFORT_SCALE = {"activation_squared": 2700.0, "activation_cubed": 5040.0,
                           "volume_weighted_activation_squared": 1790.0}
#: formulation section 8 acceptance limits (problem-file units) and their defaults.
DEFAULT_ACCEPTANCE = {"com_cm": 0.5, "com_vel_cm_s": 1.0, "trunk_deg": 1.0, "joint_speed_deg_s": 2.0,
                      "max_joint_gap_deg": 1.0, "max_feedback_correction": 0.05}

WEIGHT_KEYS = ("k_x", "k_theta", "k_mu")
TERMINAL_KEYS = ("k_xf", "k_vf", "k_af", "k_thetaf", "k_omegaf")
#: formulation section 6: terminal weights for every case.
DEFAULT_TERMINAL = {"k_xf": 1e4, "k_vf": 1e5, "k_af": 1.0, "k_thetaf": 2e4, "k_omegaf": 1e8}


class ProblemFileError(ValueError):
    def __init__(self, file, key: str, found: Any, expected: str):
        self.file, self.key = str(file), key
        super().__init__(f"{file}: key '{key}': found {shown_value(found)}; expected {expected}")


@dataclass(frozen=True)
class Convergence:
    """``mesh.convergence``: refine until two successive meshes agree (see the ``refinement`` module)."""

    enabled: bool = False
    objective_rel_tol: float = 0.005   # relative change of the objective between two meshes
    peak_deg_tol: float = 0.1          # change of every angle peak (deg)
    peak_cm_tol: float = 0.02          # change of the CoM peak (cm)
    max_rounds: int = 6                # refinements after the first mesh
    max_intervals: int = 600
    split: int = 4                     # the worst intervals are split into this many parts a round
    min_interval_s: float = 1e-4       # no interval shorter than this
    state_tol_deg: float = 0.01        # per-interval integration error (deg) above which an interval is split
    min_refined_fraction: float = 0.25  # each round splits at least this share of the intervals
    warm_mu_init: float = 1e-8         # Ipopt's initial barrier parameter on a refined mesh
    retry_on_rise: bool = True         # a refined mesh whose objective rose beyond the tolerance: also cold
    #: an interval the indicator points at that is already min_interval_s long counts as resolved (an excitation
    #: switch placed to within min_interval_s); false: such an interval ends the loop not converged
    resolved_at_min_interval: bool = True
    #: where a round adds intervals: auto (excitations with free excitations, uniform with the spline),
    #: excitations, states (the per-interval integration error) or uniform (every interval halved)
    refine_by: str = "auto"
    #: where a refined mesh starts: auto (the previous mesh's optimum with free excitations, the default guess with
    #: the spline), previous, primal (the previous optimum's primal point, Ipopt's cold barrier) or default
    refined_start: str = "auto"


REFINE_RULES = ("auto", "excitations", "states", "uniform")
REFINED_STARTS = ("auto", "previous", "primal", "default")
CONVERGENCE_KEYS = {"enabled", "objective_rel_tol", "peak_deg_tol", "peak_cm_tol", "max_rounds", "max_intervals",
                    "split", "min_interval_s", "warm_mu_init", "state_tol_deg",
                    "min_refined_fraction", "retry_on_rise", "resolved_at_min_interval", "refine_by",
                    "refined_start"}


@dataclass(frozen=True)
class Mesh:
    intervals: int
    scheme: str
    #: denser regions: ((from_s, to_s, factor), ...); a region's intervals are ``factor`` times shorter
    refine: tuple = ()
    #: explicit node times (s), set by mesh refinement (``refinement``); None = from intervals and refine
    nodes_s: tuple | None = None
    convergence: Convergence = field(default_factory=Convergence)


@dataclass(frozen=True)
class Excitation:
    parameterisation: str  # "mesh" (one value per mesh point) or "spline" (cubic through knots)
    knots: int
    #: 3D models: "identical" (each left muscle's excitation equals its right mate's, as the study) or
    #: "independent"; None for a sagittal model (one lumped leg)
    legs: str | None = None


@dataclass(frozen=True)
class Delay:
    duration_s: float
    excitation: str  # quiet_standing | free_constant
    #: the smallest activation of the quiet standing the body starts from (None: the lower activation bound).
    #: Above that bound every muscle co-contracts at least this much, which stiffens the standing posture
    #: (formulation section 12).
    standing_min_activation: float | None = None


@dataclass(frozen=True)
class SolverOptions:
    max_iterations: int
    tolerance: float
    constraint_tolerance: float
    linear_solver: str
    hessian: str
    print_level: int
    extra: dict = field(default_factory=dict)
    derivatives: str = "structured"  # see DERIVATIVES
    compile: bool = False  # per-point derivatives as compiled code (transcription/compiled.py)


@dataclass(frozen=True)
class Bounds:
    """Joint-angle bounds (rad) by coordinate, and activation bounds (-)."""

    joints_rad: dict
    activation: tuple[float, float]


@dataclass(frozen=True)
class Support:
    """Optional feet-in-place path constraints (None = off): |Fy - body weight| <= band (N) and
    |Fx| <= friction_coefficient * Fy."""

    vertical_force_band_N: float | None = None
    friction_coefficient: float | None = None


@dataclass(frozen=True)
class Problem:
    case: str
    file: str
    model_file: str
    perturbation: Any  # perturbation.RampHold | perturbation.Trace
    perturbation_spec: dict
    t_start_s: float
    t_end_s: float
    mesh: Mesh
    excitation: Excitation
    delay: Delay
    weights: dict
    terminal_weights: dict
    terminal_window_s: tuple[float, float]
    effort_scale: float
    tendon: str
    bounds: Bounds
    solver: SolverOptions
    acceptance: dict
    resolved: dict = field(default_factory=dict)
    support: Support = field(default_factory=Support)
    effort_measure: str = "activation_squared"  # see EFFORT_MEASURES
    #: model constants this problem changes (see the ``model.overrides`` module), validated against the model
    model_overrides: dict = field(default_factory=dict)
    #: dotted keys set on top of the file when it was loaded (``--set``, sensitivity points, subjects)
    overrides: dict = field(default_factory=dict)
    #: direction of the floor's motion (deg): 0 backward, 90 toward the right, 180 forward, 270 left
    direction_deg: float = 0.0
    #: how the excitations after the delay are chosen (``control`` module): open loop or a delayed feedback law
    control: Control = field(default_factory=Control)
    #: a family of platform profiles solved with one shared feedback law (``perturbations:``): ((name,
    #: perturbation, spec, start offset), ...); empty for a single profile (``perturbation``)
    family: tuple = ()
    #: where a family starts (``family_start``, ``FAMILY_STARTS``); a single case has no use for it
    family_start: str = "together"
    #: the start off balance (``start_offset_deg``): {coordinate: rad} added to the quiet-standing posture
    start_offset_rad: dict = field(default_factory=dict)
    #: r of the optional excitation regularisation (``effort.excitation_weight``, -): adds
    #: r x k_mu x s_mu x S[sum_m e_m^2] to the cost; 0 (the default) is the study's cost
    excitation_effort_weight: float = 0.0
    #: 3D models: the foot body the kinematic tree is rooted at (``tree_root``; welded to the platform, the feet's
    #: locked coordinates welded, the floating base gone; ``dynamics.reroot``); None: the model's own floating base
    tree_root: str | None = None
    #: the end criteria as constraints of the NLP (``end_constraints``, -): at the last point |CoM displacement|,
    #: |CoM velocity| and |trunk angle| within this fraction of their ``acceptance`` limits; None (the default):
    #: only the terminal cost terms pull the end toward standing
    end_constraint_fraction: float | None = None
    #: ``sagittal``: solved on the model's symmetric half (``dynamics.symmetry``), reported on the whole model;
    #: ``none``: the whole model
    symmetry: str = "none"

    def end_constraint_limits(self) -> dict | None:
        """The bounds ``end_constraints`` puts on the last point: that fraction of the ``acceptance`` limits of the
        CoM displacement (cm), CoM velocity (cm/s) and trunk angle (deg); None without them."""
        f = self.end_constraint_fraction
        return None if f is None else {k: f * self.acceptance[k] for k in ("com_cm", "com_vel_cm_s", "trunk_deg")}

    def profile(self, index: int) -> "Problem":
        """The problem of one profile of a family: its own perturbation, case ``<case>_<name>``, no family."""
        from dataclasses import replace

        name, pert_obj, spec, offset = self.family[index]
        case = f"{self.case}_{name}"
        resolved = {k: v for k, v in self.resolved.items()
                    if k not in ("perturbations", "start_offset_deg", "family_start")}
        resolved.update(case=case, perturbation=dict(spec))
        if offset:
            resolved["start_offset_deg"] = {c: math.degrees(v) for c, v in offset.items()}
        return replace(self, case=case, perturbation=pert_obj, perturbation_spec=dict(spec), family=(),
                       family_start="together",
                       resolved=resolved, start_offset_rad=dict(offset))

    def with_weights(self, **weights: float) -> "Problem":
        """Same problem, other cost weights (k_x, k_theta, k_mu)."""
        from dataclasses import replace

        w = dict(self.weights)
        for k, v in weights.items():
            if k not in WEIGHT_KEYS:
                raise KeyError(f"unknown weight {k!r}; expected one of {WEIGHT_KEYS}")
            w[k] = float(v)
        return replace(self, weights=w, resolved={**self.resolved, "weights": w})

    def with_intervals(self, intervals: int) -> "Problem":
        """Same problem on another mesh size (the configuration hash follows)."""
        from dataclasses import replace

        if intervals < 3:
            raise ValueError(f"mesh intervals {intervals}: expected >= 3")
        mesh = dict(self.resolved.get("mesh", {}), intervals=int(intervals))
        return replace(self, mesh=replace(self.mesh, intervals=int(intervals)), resolved={**self.resolved, "mesh": mesh})

    def with_nodes(self, nodes_s) -> "Problem":
        """Same problem on explicit mesh nodes (s, increasing, from the window start to its end; must
        hold the delay end and the terminal window start). The configuration hash follows."""
        from dataclasses import replace

        nodes = tuple(float(t) for t in nodes_s)
        mesh = dict(self.resolved.get("mesh", {}), intervals=len(nodes) - 1, nodes_s=list(nodes))
        return replace(self, mesh=replace(self.mesh, intervals=len(nodes) - 1, nodes_s=nodes),
                       resolved={**self.resolved, "mesh": mesh})

    def on_fixed_mesh(self, nodes_s) -> "Problem":
        """Same problem on explicit mesh nodes (s) with mesh convergence off (e.g. every point of a walk on
        the converged mesh of its first point)."""
        from dataclasses import replace

        p = self.with_nodes(nodes_s)
        mesh = dict(p.resolved["mesh"], convergence={"enabled": False})
        return replace(p, mesh=replace(p.mesh, convergence=Convergence(enabled=False)),
                       resolved={**p.resolved, "mesh": mesh})

    @property
    def n_points(self) -> int:
        """Collocation points of the mesh (Hermite-Simpson: nodes and midpoints)."""
        n = self.mesh.intervals
        return 2 * n + 1 if self.mesh.scheme == "hermite-simpson" else n + 1

    def resolved_without_weights(self) -> str:
        """Canonical text of everything but the weights: equal means one NLP serves both."""
        return json.dumps({k: v for k, v in self.resolved.items() if k not in ("weights", "case")},
                          sort_keys=True, default=str)

    def config_hash(self, model_text: str | None = None) -> str:
        """Hash of the fully resolved configuration, model content included, apart from the keys that change
        how fast the answer comes and never the answer (``SPEED_ONLY_KEYS``): a finished case stays finished
        when a sweep is resumed with them changed. Referenced files enter by their content (``FILE_KEYS``)."""
        return self._hash(model_text, _content_of)

    def known_hashes(self) -> list[str]:
        """The configuration hashes a finished folder of this problem may carry: ``config_hash`` and the one it had
        before referenced files entered by their content (by their absolute path then), so that folders written
        before are still this problem's."""
        text = Path(self.model_file).read_text()
        return list(dict.fromkeys([self.config_hash(text), self._hash(text, lambda key, value: value)]))

    def _hash(self, model_text: str | None, file_value) -> str:
        text = model_text if model_text is not None else Path(self.model_file).read_text()
        resolved = {k: ({kk: file_value(f"{k}.{kk}", vv) for kk, vv in v.items() if f"{k}.{kk}" not in SPEED_ONLY_KEYS}
                        if isinstance(v, dict) else v) for k, v in self.resolved.items() if k not in START_ONLY_KEYS}
        payload = json.dumps({"problem": resolved, "model_sha256": hashlib.sha256(text.encode()).hexdigest()},
                             sort_keys=True, default=str)
        return hashlib.sha256(payload.encode()).hexdigest()[:16]


#: Problem keys that name files: inside a problem file they are taken relative to that file, on the command line
#: (``--set``, ``robustness --profile``) relative to the current directory, so that sweep workers elsewhere read the same file
PATH_KEYS = ("model", "control.standing_law", "perturbation.file")
#: The files that enter the configuration hash by their content here (the model enters it as ``model_sha256``)
FILE_KEYS = frozenset(PATH_KEYS) - {"model"}


def _content_of(key: str, value):
    """A referenced file (``FILE_KEYS``) by the SHA-256 of its bytes, so that the same files at another path (a moved
    clone or results folder) give the same configuration hash; any other value as it is."""
    if key in FILE_KEYS and isinstance(value, str) and Path(value).is_file():
        return "sha256:" + hashlib.sha256(Path(value).read_bytes()).hexdigest()
    return value


def _merge(base: dict, over: dict) -> dict:
    out = dict(base)
    for k, v in over.items():
        if isinstance(v, dict) and isinstance(out.get(k), dict) and v.get("type", out[k].get("type")) == \
                out[k].get("type"):  # a mapping of another type (e.g. a trace perturbation) replaces the base
            out[k] = _merge(out[k], v)
        else:
            out[k] = v
    return out


def read_raw(path: Path, _seen=None) -> dict:
    """The problem document with ``extends`` resolved; relative paths made absolute."""
    seen = _seen or []
    if path.resolve() in seen:
        raise ProblemFileError(path, "extends", str(path), "no cycle of extends")
    if not path.is_file():
        raise ProblemFileError(seen[-1] if seen else path, "extends" if seen else "<file>", str(path),
                               "an existing problem YAML file")
    try:
        doc = yaml.safe_load(path.read_text()) or {}
    except UnicodeDecodeError as exc:
        raise ProblemFileError(path, "<file>", "binary data", "a problem YAML text file (UTF-8)") from exc
    except yaml.YAMLError as exc:
        raise ProblemFileError(path, "<yaml>", str(exc).splitlines()[0], "valid YAML") from exc
    if not isinstance(doc, dict):
        raise ProblemFileError(path, "<top level>", doc, "a mapping")
    for key in PATH_KEYS:
        section, _, name = key.rpartition(".")
        holder = doc.get(section) if section else doc
        if isinstance(holder, dict) and isinstance(holder.get(name), str):
            holder[name] = str((path.parent / holder[name]).resolve())
    if "extends" in doc:
        ext = doc.pop("extends")
        bases = ext if isinstance(ext, list) and ext else [ext]
        if not all(isinstance(e, str) and e for e in bases):
            raise ProblemFileError(path, "extends", ext, "a relative path to another problem file, or a list of "
                                   "them (read in order, later ones overriding earlier ones)")
        base: dict = {}
        for e in bases:
            base = _merge(base, read_raw(path.parent / e, seen + [path.resolve()]))
        doc = _merge(base, doc)
    return doc


class _R:
    def __init__(self, file):
        self.file = file

    def err(self, key, found, expected):
        return ProblemFileError(self.file, key, found, expected)

    def section(self, d, key) -> dict:
        v = d.get(key, {})
        if not isinstance(v, dict):
            raise self.err(key, v, "a mapping")
        return v

    def num(self, d, key, path, default=..., lo=-math.inf, hi=math.inf, integer=False, strict_lo=False):
        full = f"{path}.{key}" if path else key
        if key not in d:
            if default is ...:
                raise self.err(full, "<missing>", "this key to be present")
            return default
        v = d[key]
        if isinstance(v, str):  # YAML 1.1 reads 1.0e4 (no exponent sign) as a string: accept it
            try:
                v = float(v)
            except ValueError:
                pass
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
            raise self.err(full, v, "an integer" if integer else "a finite number")
        if integer and int(v) != v:
            raise self.err(full, v, "an integer")
        if v < lo or v > hi or (strict_lo and v <= lo):
            raise self.err(full, v, f"a value {'>' if strict_lo else '>='} {lo}" + (f" and <= {hi}" if hi < math.inf
                                                                                      else ""))
        return int(v) if integer else float(v)

    def choice(self, d, key, path, options, default=...):
        full = f"{path}.{key}" if path else key
        v = d.get(key, default)
        if v is ...:
            raise self.err(full, "<missing>", f"one of {list(options)}")
        if v not in options:
            raise self.err(full, v, f"one of {list(options)}")
        return v

    def unknown(self, d, path, allowed):
        for k in d:
            if k not in allowed:
                raise self.err(f"{path}.{k}" if path else k, d[k], f"only the keys {sorted(allowed)} here")


def _mesh_refine(r: _R, raw, win) -> tuple:
    """``mesh.refine``: a list of {from_s, to_s, factor} (denser mesh where the excitations change fast)."""
    if not isinstance(raw, list):
        raise r.err("mesh.refine", raw, "a list of {from_s: S, to_s: S, factor: F}")
    out = []
    for i, d in enumerate(raw):
        key = f"mesh.refine[{i}]"
        if not isinstance(d, dict):
            raise r.err(key, d, "{from_s: S, to_s: S, factor: F}")
        r.unknown(d, key, {"from_s", "to_s", "factor"})
        a = r.num(d, "from_s", key, lo=win[0], hi=win[1])
        b = r.num(d, "to_s", key, lo=win[0], hi=win[1])
        if b <= a:
            raise r.err(f"{key}.to_s", b, f"a time after from_s ({a}) inside window_s {win}")
        out.append((a, b, r.num(d, "factor", key, lo=1.0, hi=100.0)))
    return tuple(out)


def _convergence(r: _R, raw) -> Convergence:
    """``mesh.convergence``: a mapping of the keys of ``Convergence``."""
    if isinstance(raw, bool):  # one spelling of the switch
        raise r.err("mesh.convergence", raw, f"a mapping; did you mean mesh.convergence.enabled: {str(raw).lower()} "
                    f"(on the command line --set mesh.convergence.enabled={str(raw).lower()})?")
    if raw is None:
        return Convergence()
    if not isinstance(raw, dict):
        raise r.err("mesh.convergence", raw, "a mapping such as {enabled: true, objective_rel_tol: 0.005}")
    r.unknown(raw, "mesh.convergence", CONVERGENCE_KEYS)
    en = raw.get("enabled", True)
    if not isinstance(en, bool):
        raise r.err("mesh.convergence.enabled", en, "true or false")
    d = Convergence()
    key = "mesh.convergence"
    retry = raw.get("retry_on_rise", d.retry_on_rise)
    if not isinstance(retry, bool):
        raise r.err("mesh.convergence.retry_on_rise", retry, "true or false")
    resolved = raw.get("resolved_at_min_interval", d.resolved_at_min_interval)
    if not isinstance(resolved, bool):
        raise r.err("mesh.convergence.resolved_at_min_interval", resolved, "true or false")
    return Convergence(
        retry_on_rise=retry, resolved_at_min_interval=resolved,
        refine_by=r.choice(raw, "refine_by", key, REFINE_RULES, d.refine_by),
        refined_start=r.choice(raw, "refined_start", key, REFINED_STARTS, d.refined_start),
        enabled=en,
        objective_rel_tol=r.num(raw, "objective_rel_tol", key, d.objective_rel_tol, 0.0, 1.0, strict_lo=True),
        peak_deg_tol=r.num(raw, "peak_deg_tol", key, d.peak_deg_tol, 0.0, 90.0, strict_lo=True),
        peak_cm_tol=r.num(raw, "peak_cm_tol", key, d.peak_cm_tol, 0.0, 100.0, strict_lo=True),
        max_rounds=r.num(raw, "max_rounds", key, d.max_rounds, 1, 50, integer=True),
        max_intervals=r.num(raw, "max_intervals", key, d.max_intervals, 4, 20000, integer=True),
        split=r.num(raw, "split", key, d.split, 2, 16, integer=True),
        min_interval_s=r.num(raw, "min_interval_s", key, d.min_interval_s, 0.0, 1.0, strict_lo=True),
        warm_mu_init=r.num(raw, "warm_mu_init", key, d.warm_mu_init, 0.0, 1.0, strict_lo=True),
        state_tol_deg=r.num(raw, "state_tol_deg", key, d.state_tol_deg, 0.0, 90.0, strict_lo=True),
        min_refined_fraction=r.num(raw, "min_refined_fraction", key, d.min_refined_fraction, 0.0, 1.0))


def _direction_deg(r: _R, d: dict, model) -> float:
    """The floor's direction of motion (deg, 0 = backward, 90 = toward the right) from ``direction_deg``
    or else ``direction`` (backward = 0, forward = 180; ``direction_deg`` wins, so a case file can turn
    its base file's direction); a sagittal model takes 0 or 180 only."""
    if "direction" in d:
        r.choice(d, "direction", "perturbation", ("backward", "forward"), "backward")
    if "direction_deg" in d:
        deg = r.num(d, "direction_deg", "perturbation", lo=-360.0, hi=360.0) % 360.0
    else:
        deg = 0.0 if r.choice(d, "direction", "perturbation", ("backward", "forward"), "backward") == "backward" \
            else 180.0
    if not model.is_3d and deg not in (0.0, 180.0):
        raise r.err("perturbation.direction_deg", d.get("direction_deg"),
                    "0 (backward) or 180 (forward) for a sagittal model, which cannot move sideways; use a 3D "
                    "model (models/gait2392_3d.yaml) for other directions")
    return deg


def _perturbation(r: _R, d: dict, direction_deg: float = 0.0):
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
            peak_acceleration_m_s2=r.num(d, "peak_acceleration_g", "perturbation", 0.4, 0.0, strict_lo=True) * pert.G0,
            peak_velocity_m_s=r.num(d, "peak_velocity_cm_s", "perturbation", 35.0, 0.0, strict_lo=True) / 100,
            displacement_m=r.num(d, "displacement_cm", "perturbation", 10.0, 0.0, strict_lo=True) / 100,
            onset_s=r.num(d, "onset_s", "perturbation", 0.0, 0.0),
            direction=sign)
    except pert.PerturbationError as exc:
        raise r.err("perturbation", d, str(exc)) from exc


def _start_offset(r: _R, raw, key: str, model) -> dict:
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
        out[c] = math.radians(r.num(raw, c, key, lo=-20.0, hi=20.0))
    return out


def _family(r: _R, raw, base: dict, direction_deg: float, control: Control, model) -> tuple:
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
        spec = _profile_spec(base, {k: v for k, v in item.items() if k not in ("name", "start_offset_deg")})
        sub = _R(r.file)
        sub.err = lambda k, found, expected, key=key: ProblemFileError(  # name the list entry, not perturbation
            r.file, k.replace("perturbation", key, 1), found, expected)
        offset = _start_offset(r, item.get("start_offset_deg"), f"{key}.start_offset_deg", model)
        out.append((item["name"], _perturbation(sub, spec, direction_deg), spec, offset))
    return tuple(out)


TOP_KEYS = {"format", "case", "model", "perturbation", "window_s", "mesh", "excitation", "delay", "weights",
            "terminal_weights", "terminal_window_s", "effort_scale", "muscle", "bounds", "solver", "acceptance",
            "support", "effort", "model_overrides", "description", "control", "perturbations", "start_offset_deg",
            "tree_root", "end_constraints", "family_start", "symmetry"}


def problem_from_dict(doc: dict, file: str | Path = "<memory>") -> Problem:
    r = _R(file)
    if doc.get("format") != FORMAT_ID:
        hint = ("; a file without one is not a problem on its own: if other problem files extend it (`extends:`), "
                "solve one of those" if doc.get("format") is None else "")
        raise r.err("format", doc.get("format"), f"'{FORMAT_ID}'{hint}")
    r.unknown(doc, "", TOP_KEYS)
    case = doc.get("case")
    if not isinstance(case, str) or not case or "/" in case:
        raise r.err("case", case, "a case name such as set1_com (no slashes)")
    model_file = doc.get("model")
    if not isinstance(model_file, str) or not Path(model_file).is_file():
        raise r.err("model", model_file, "the path of an existing model YAML file, relative to the problem file")
    model = _validated_model(r, model_file)
    coordinates = list(model.coordinates)
    model_overrides = _model_overrides(r, doc.get("model_overrides", {}), model)
    win = doc.get("window_s", [0.0, 1.5])
    if not (isinstance(win, list) and len(win) == 2
            and all(isinstance(x, (int, float)) and not isinstance(x, bool) and math.isfinite(x) for x in win)
            and win[0] < win[1]):
        raise r.err("window_s", win, "[start, end] in s, finite numbers with start < end")
    mesh_d = r.section(doc, "mesh")
    r.unknown(mesh_d, "mesh", {"intervals", "scheme", "refine", "convergence"})
    mesh = Mesh(r.num(mesh_d, "intervals", "mesh", 50, 3, 5000, integer=True),
                r.choice(mesh_d, "scheme", "mesh", SCHEMES, "hermite-simpson"),
                _mesh_refine(r, mesh_d.get("refine", []), win),
                convergence=_convergence(r, mesh_d.get("convergence", {})))
    ex_d = r.section(doc, "excitation")
    r.unknown(ex_d, "excitation", {"parameterisation", "knots", "legs"})
    if "legs" in ex_d and not model.is_3d:
        raise r.err("excitation.legs", ex_d["legs"], "no 'legs' for a sagittal model (one lumped leg); it is a "
                    "3D-model key (identical | independent)")
    excitation = Excitation(r.choice(ex_d, "parameterisation", "excitation", PARAMETERISATIONS, "spline"),
                            r.num(ex_d, "knots", "excitation", 15, 4, 200, integer=True),
                            r.choice(ex_d, "legs", "excitation", LEGS, "identical") if model.is_3d else None)
    de_d = r.section(doc, "delay")
    r.unknown(de_d, "delay", {"duration_s", "excitation", "standing_min_activation"})
    delay = Delay(r.num(de_d, "duration_s", "delay", 0.1, 0.0, win[1] - win[0]),
                  r.choice(de_d, "excitation", "delay", DELAY_MODES, "quiet_standing"))
    w_d = r.section(doc, "weights")
    r.unknown(w_d, "weights", set(WEIGHT_KEYS))
    weights = {k: r.num(w_d, k, "weights", lo=0.0) for k in WEIGHT_KEYS}
    tw_d = r.section(doc, "terminal_weights")
    r.unknown(tw_d, "terminal_weights", set(TERMINAL_KEYS))
    terminal = {k: r.num(tw_d, k, "terminal_weights", DEFAULT_TERMINAL[k], 0.0) for k in TERMINAL_KEYS}
    tws = doc.get("terminal_window_s", [1.485, 1.5])
    if not (isinstance(tws, list) and len(tws) == 2 and win[0] <= tws[0] < tws[1] <= win[1]):
        raise r.err("terminal_window_s", tws, f"[start, end] in s inside window_s {win}")
    mus_d = r.section(doc, "muscle")
    r.unknown(mus_d, "muscle", {"tendon"})
    tendon = r.choice(mus_d, "tendon", "muscle", TENDONS, "elastic")
    joints_rad, act = _bounds(r, doc, coordinates)
    if de_d.get("standing_min_activation") is not None:
        if delay.excitation != "quiet_standing":
            raise r.err("delay.standing_min_activation", de_d["standing_min_activation"],
                        "no standing_min_activation with delay.excitation: free_constant (it sets the floor of the "
                        "quiet-standing solution, which free_constant does not use)")
        floor = r.num(de_d, "standing_min_activation", "delay", lo=float(act[0]), hi=float(act[1]))
        if floor >= act[1]:
            raise r.err("delay.standing_min_activation", floor, f"a value below the upper activation bound {act[1]}")
        delay = replace(delay, standing_min_activation=floor)
    solver = _solver_options(r, doc)
    acc_d = r.section(doc, "acceptance")
    r.unknown(acc_d, "acceptance", set(DEFAULT_ACCEPTANCE))
    acceptance = {k: r.num(acc_d, k, "acceptance", v, 0.0, strict_lo=True) for k, v in DEFAULT_ACCEPTANCE.items()}
    sup_d = r.section(doc, "support")
    r.unknown(sup_d, "support", {"vertical_force_band_N", "friction_coefficient"})
    support = Support(*(None if sup_d.get(k) is None else r.num(sup_d, k, "support", lo=0.0, strict_lo=True)
                        for k in ("vertical_force_band_N", "friction_coefficient")))
    eff_d = r.section(doc, "effort")
    r.unknown(eff_d, "effort", {"measure", "excitation_weight"})
    effort_measure = r.choice(eff_d, "measure", "effort", EFFORT_MEASURES, "activation_squared")
    excitation_weight = r.num(eff_d, "excitation_weight", "effort", 0.0, lo=0.0)
    effort_scale = r.num(doc, "effort_scale", "", CALIBRATED_EFFORT_SCALE[effort_measure], lo=0.0, strict_lo=True)
    p_d = r.section(doc, "perturbation")
    direction_deg = _direction_deg(r, p_d, model)
    perturbation = _perturbation(r, p_d, direction_deg)
    t0, t1 = float(win[0]), float(win[1])
    if not t0 <= delay.duration_s + t0 < tws[0]:
        raise r.err("delay.duration_s", delay.duration_s, f"a delay ending before the terminal window {tws}")
    control = parse_control(r, doc.get("control", {}), delay.duration_s, (t0, t1), excitation, delay.excitation)
    family = _family(r, doc.get("perturbations"), p_d, direction_deg, control, model)
    if "family_start" in doc and not family:
        raise r.err("family_start", doc["family_start"], "no family_start without perturbations: (it says where a "
                    "family of profiles starts; a single case starts from control.start or --start-from)")
    family_start = r.choice(doc, "family_start", "", FAMILY_STARTS, "together")
    start_offset = _start_offset(r, doc.get("start_offset_deg"), "start_offset_deg", model)
    tree_root = _tree_root(r, doc.get("tree_root"), model, control, start_offset, joints_rad)
    end_fraction = None if doc.get("end_constraints") is None else \
        r.num(doc, "end_constraints", "", lo=0.0, hi=1.0, strict_lo=True)
    symmetry = _symmetry(r, doc.get("symmetry", "auto"), apply_overrides(model, model_overrides), direction_deg,
                         excitation.legs, control.feedback, start_offset, joints_rad,
                         support.vertical_force_band_N is not None, tree_root)
    resolved = _hashed_content(doc, model_file, p_d, weights, effort_measure, excitation_weight, effort_scale,
                               model_overrides)
    resolved.pop("symmetry", None)
    if symmetry == "sagittal":  # the half model is another NLP: its own hash (the whole model's keep theirs)
        resolved["symmetry"] = symmetry
    return Problem(case, str(file), model_file, perturbation, dict(p_d), t0, t1, mesh, excitation, delay, weights,
                   terminal, (float(tws[0]), float(tws[1])), effort_scale, tendon, Bounds(joints_rad, tuple(act)),
                   solver, acceptance, resolved, support, effort_measure, model_overrides,
                   direction_deg=direction_deg, control=control, family=family, family_start=family_start,
                   start_offset_rad=start_offset,
                   excitation_effort_weight=excitation_weight, tree_root=tree_root,
                   end_constraint_fraction=end_fraction, symmetry=symmetry)


def _bounds(r: _R, doc: dict, coordinates: list[str]) -> tuple[dict, list]:
    """``bounds``: (joint bounds (rad) by coordinate, [lower, upper] activation)."""
    b_d = r.section(doc, "bounds")
    r.unknown(b_d, "bounds", {"joints_deg", "activation"})
    joints_deg = b_d.get("joints_deg", {})
    if not isinstance(joints_deg, dict):
        raise r.err("bounds.joints_deg", joints_deg, "a mapping coordinate: [lower, upper] (deg)")
    joints_rad = {}
    for k, v in joints_deg.items():
        if k not in coordinates:
            raise r.err(f"bounds.joints_deg.{k}", v, f"a coordinate of the model ({', '.join(coordinates)})")
        if not (isinstance(v, list) and len(v) == 2 and all(isinstance(x, (int, float)) for x in v) and v[0] < v[1]):
            raise r.err(f"bounds.joints_deg.{k}", v, "[lower, upper] in degrees with lower < upper")
        joints_rad[k] = (math.radians(v[0]), math.radians(v[1]))
    act = b_d.get("activation", [0.01, 1.0])
    if not (isinstance(act, list) and len(act) == 2 and 0 < act[0] < act[1] <= 1):
        raise r.err("bounds.activation", act, "[lower, upper] with 0 < lower < upper <= 1")
    return joints_rad, act


def _solver_options(r: _R, doc: dict) -> SolverOptions:
    """``solver``: Ipopt's options, the derivatives and whether they are compiled."""
    s_d = r.section(doc, "solver")
    r.unknown(s_d, "solver", {"max_iterations", "tolerance", "constraint_tolerance", "linear_solver", "hessian",
                              "print_level", "ipopt", "derivatives", "compile"})
    extra = s_d.get("ipopt", {})
    if not isinstance(extra, dict):
        raise r.err("solver.ipopt", extra, "a mapping of raw Ipopt options")
    extra = {k: _ipopt_value(v) for k, v in extra.items()}
    solver = SolverOptions(
        max_iterations=r.num(s_d, "max_iterations", "solver", 1000, 0, integer=True),
        tolerance=r.num(s_d, "tolerance", "solver", 1e-6, 0.0, strict_lo=True),
        constraint_tolerance=r.num(s_d, "constraint_tolerance", "solver", 1e-6, 0.0, strict_lo=True),
        linear_solver=r.choice(s_d, "linear_solver", "solver", LINEAR_SOLVERS, "mumps"),
        hessian=r.choice(s_d, "hessian", "solver", HESSIANS, "exact"),
        print_level=r.num(s_d, "print_level", "solver", 5, 0, 12, integer=True),
        extra=dict(extra),
        derivatives=r.choice(s_d, "derivatives", "solver", DERIVATIVES, "structured"),
        compile=s_d.get("compile", False))
    if not isinstance(solver.compile, bool):
        raise r.err("solver.compile", solver.compile, "true or false")
    if solver.compile and solver.derivatives != "structured":
        raise r.err("solver.compile", True, "solver.derivatives: structured (only its per-point functions are "
                                            "compiled), or solver.compile: false")
    return solver


def _hashed_content(doc: dict, model_file: str, p_d: dict, weights: dict, effort_measure: str,
                    excitation_weight: float, effort_scale: float, model_overrides: dict) -> dict:
    """The problem's content as the configuration hash reads it: the file's keys, the model and a trace by name
    (with the trace's digest), the resolved weights and effort, keys at their defaults left out where their
    absence kept earlier hashes."""
    resolved = {k: v for k, v in doc.items() if k not in ("description",)}
    resolved["model"] = Path(model_file).name
    if isinstance(resolved.get("perturbation"), dict) and "file" in resolved["perturbation"]:
        resolved["perturbation"] = dict(resolved["perturbation"])
        resolved["perturbation"]["file_sha256"] = hashlib.sha256(Path(p_d["file"]).read_bytes()).hexdigest()
        resolved["perturbation"]["file"] = Path(p_d["file"]).name
    if resolved.get("end_constraints", 0) is None:  # null is the default: absent, so the hash does not change
        del resolved["end_constraints"]
    resolved["weights"] = weights
    resolved["effort"] = {"measure": effort_measure}
    if excitation_weight > 0:  # absent at 0, so the study's problems keep their configuration hashes
        resolved["effort"]["excitation_weight"] = excitation_weight
    resolved["effort_scale"] = effort_scale
    if model_overrides:
        resolved["model_overrides"] = model_overrides
    return resolved


def _symmetry(r: _R, raw, model, direction_deg: float, legs, feedback: bool, start_offset: dict, joints_rad: dict,
              force_band: bool, tree_root) -> str:
    """``symmetry`` resolved: ``sagittal`` (solved on the model's symmetric half) or ``none``. ``auto`` is sagittal
    wherever the motion stays symmetric (``dynamics.symmetry.symmetry_obstacle``); ``sagittal`` where it does not
    is refused, saying why."""
    if raw not in SYMMETRIES:
        raise r.err("symmetry", raw, f"one of {', '.join(SYMMETRIES)}")
    if raw == "none":
        return "none"
    from colloc_balance.dynamics.symmetry import symmetry_obstacle

    why = symmetry_obstacle(model, direction_deg, legs, feedback, start_offset, joints_rad, force_band, tree_root)
    if why and raw == "sagittal":
        raise r.err("symmetry", raw, f"auto or none: the motion need not stay symmetric, as {why}")
    return "none" if why else "sagittal"


def _tree_root(r: _R, raw, model, control, start_offset: dict, joints_rad: dict) -> str | None:
    """``tree_root`` checked: null, or one of a 3D model's feet, with an open-loop control and no bound or start
    offset on a coordinate that rooting removes (the floating base, the feet's locked coordinates)."""
    if raw is None:
        return None
    feet = [f.body for f in model.feet]
    if not feet or raw not in feet:
        raise r.err("tree_root", raw, f"one of the 3D model's feet {feet} (the tree's root, welded to the platform), "
                    "or null for the model's floating base" if feet else "null: only a 3D model's tree can be re-rooted")
    if control.feedback:
        raise r.err("tree_root", raw, "null with a feedback control block (its joint signals are defined on the "
                    "floating base's coordinates)")
    from colloc_balance.dynamics.reroot import removed_coordinates

    gone = removed_coordinates(model, raw)
    for key, used in (("start_offset_deg", start_offset), ("bounds.joints_deg", joints_rad)):
        bad = sorted(set(used) & set(gone))
        if bad:
            raise r.err(key, bad, f"no coordinate that tree_root {raw} removes ({', '.join(gone)})")
    return raw


def _model_overrides(r: _R, raw, model) -> dict:
    """``model_overrides`` checked against the model (see ``model.overrides``)."""
    from colloc_balance.model.overrides import OverrideError, validate_overrides

    try:
        return validate_overrides(raw, model)
    except OverrideError as exc:
        raise r.err("model_overrides" + (f".{exc.key}" if exc.key else ""), exc.found, exc.expected) from exc


def _validated_model(r: _R, model_file: str):
    """Validate the model file now (a bad model must not reach the solver)."""
    from colloc_balance.model.schema import ModelFileError

    st = Path(model_file).stat()
    try:
        return _model_of(str(Path(model_file).resolve()), st.st_mtime_ns, st.st_size)
    except ModelFileError as exc:
        raise r.err("model", Path(model_file).name, f"a valid model file; {exc}") from exc


@functools.lru_cache(maxsize=8)
def _model_of(model_file: str, mtime_ns: int, size: int):
    """The validated model of a file; cached while the file is unchanged (a sweep's 23 problem
    files name the same model)."""
    from colloc_balance.model.schema import load_model

    return load_model(model_file)


def _ipopt_value(v):
    """A raw Ipopt option's value as Ipopt takes it: YAML 1.1 reads ``yes``/``no`` as booleans (Ipopt wants the
    strings) and keeps ``1e-4`` as a string (Ipopt wants the number)."""
    if isinstance(v, bool):
        return "yes" if v else "no"
    return _number_if_numeric(v)


def _number_if_numeric(v):
    """A string that reads as a number (YAML 1.1 keeps 1e-4 and 1.0e4 as strings) as that number, int when whole
    and written without a point or exponent; anything else unchanged."""
    if not isinstance(v, str):
        return v
    try:
        return int(v) if v.strip().lstrip("+-").isdigit() else float(v)
    except ValueError:
        return v


def profile_of(problem: Problem, keys: dict, source: str = "--profile"):
    """Another platform profile for ``problem``: its own ``perturbation`` with ``keys`` (perturbation keys, e.g.
    {"peak_acceleration_g": 0.25}) changed, read as a problem file reads it (an entry of another ``type``
    replaces the mapping). The perturbation and its spec (the merged keys); errors name ``source``."""
    spec = _profile_spec(problem.perturbation_spec, keys)
    return _perturbation(_R(source), spec, problem.direction_deg), spec


def _profile_spec(base: dict, keys: dict) -> dict:
    """``keys`` (perturbation keys that differ) merged onto ``base`` (a ``perturbation`` mapping); keys of another
    ``type`` replace it."""
    same_type = keys.get("type", base.get("type", "ramp_hold")) == base.get("type", "ramp_hold")
    return _merge(base, keys) if same_type else dict(keys)


def parse_assignment(text: str) -> tuple[str, Any]:
    """``"weights.k_theta=10"`` -> ("weights.k_theta", 10): a dotted key and a YAML value."""
    key, sep, value = text.partition("=")
    if not sep or not key.strip():
        raise ValueError(f"{text!r}: expected KEY=VALUE with a dotted key, e.g. effort_scale=81000 or "
                         "model_overrides.strength_scale=0.7")
    try:
        return key.strip(), yaml.safe_load(value)
    except yaml.YAMLError as exc:
        raise ValueError(f"{text!r}: the value is not valid YAML ({str(exc).splitlines()[0]})") from exc


def get_dotted(doc: dict, key: str) -> Any:
    """The value at ``key`` (dotted, a number indexes a list) in ``doc``, or None when absent."""
    node: Any = doc
    for part in key.split("."):
        if isinstance(node, list) and part.isdigit() and int(part) < len(node):
            node = node[int(part)]
        elif isinstance(node, dict) and part in node:
            node = node[part]
        else:
            return None
    return node


def set_dotted(doc: dict, key: str, value: Any) -> dict:
    """A copy of ``doc`` with ``key`` (dotted; a number indexes a list, e.g. ``bounds.activation.1``)
    set to ``value``; missing mappings are created (the validation then names unknown keys)."""
    import copy

    out = copy.deepcopy(doc)
    parts = key.split(".")
    node: Any = out
    for i, part in enumerate(parts):
        last = i == len(parts) - 1
        where = ".".join(parts[:i]) or "<top level>"
        if isinstance(node, list):
            if not part.isdigit() or int(part) >= len(node):
                raise ValueError(f"key '{key}': '{where}' is a list of {len(node)}; index it with 0..{len(node) - 1}")
            if last:
                node[int(part)] = value
            else:
                node = node[int(part)]
        elif isinstance(node, dict):
            if last:
                node[part] = value
            else:
                node = node.setdefault(part, {})
        else:
            raise ValueError(f"key '{key}': '{where}' holds {node!r}, not a mapping or a list")
    return out


def load_problem(path: str | Path, overrides: dict | None = None) -> Problem:
    """Read and validate a problem file (with its ``extends`` chain); ``overrides`` maps dotted keys
    to values set on top of the file (``--set``), validated like the file's own keys."""
    path = Path(path)
    doc = read_raw(path)
    for key, value in (overrides or {}).items():
        doc = set_dotted(doc, key, value)
    problem = problem_from_dict(doc, path)
    if overrides:
        from dataclasses import replace

        problem = replace(problem, overrides={k: v for k, v in overrides.items() if k != "case"})
    return problem
