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
import math
from dataclasses import replace
from pathlib import Path


from colloc_balance.model.overrides import apply_overrides
from colloc_balance.problem import identity
from colloc_balance.problem.control import parse_control
from colloc_balance.problem.dotted import merge_documents, set_dotted
from colloc_balance.problem.platform_keys import direction_deg_of, family_of, platform_motion, start_offset_of
from colloc_balance.problem.problem import Problem
from colloc_balance.problem.sections import (CALIBRATED_EFFORT_SCALE, CONVERGENCE_KEYS, DEFAULT_ACCEPTANCE,
                                             DEFAULT_TERMINAL, DELAY_MODES, DERIVATIVES, EFFORT_MEASURES,
                                             FAMILY_STARTS, FORMAT_ID, HESSIANS, LEGS, LINEAR_SOLVERS,
                                             PARAMETERISATIONS, REFINE_RULES, REFINED_STARTS, SCHEMES, SYMMETRIES,
                                             TENDONS, TERMINAL_KEYS, WEIGHT_KEYS, Bounds, Convergence, Delay,
                                             Excitation, Mesh, ProblemFileError, SolverOptions, Support,
                                             problem_reader)
from colloc_balance.reader import Reader, read_yaml_mapping

#: Problem keys that name files: inside a problem file they are taken relative to that file, on the command line
#: (``--set``, ``robustness --profile``) relative to the current directory, so that sweep workers elsewhere read the same file
PATH_KEYS = ("model", "control.standing_law", "perturbation.file")


def read_raw(path: Path, _seen=None) -> dict:
    """The problem document with ``extends`` resolved; relative paths made absolute."""
    seen = _seen or []
    if path.resolve() in seen:
        raise ProblemFileError(path, "extends", str(path), "no cycle of extends")
    if not path.is_file():
        raise ProblemFileError(seen[-1] if seen else path, "extends" if seen else "<file>", str(path),
                               "an existing problem YAML file")
    doc = read_yaml_mapping(path, "problem YAML file", ProblemFileError, empty_ok=True)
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
            base = merge_documents(base, read_raw(path.parent / e, seen + [path.resolve()]))
        doc = merge_documents(base, doc)
    return doc


def _mesh_refine(r: Reader, raw, win) -> tuple:
    """``mesh.refine``: a list of {from_s, to_s, factor} (denser mesh where the excitations change fast)."""
    if not isinstance(raw, list):
        raise r.err("mesh.refine", raw, "a list of {from_s: S, to_s: S, factor: F}")
    out = []
    for i, d in enumerate(raw):
        key = f"mesh.refine[{i}]"
        if not isinstance(d, dict):
            raise r.err(key, d, "{from_s: S, to_s: S, factor: F}")
        r.unknown(d, key, {"from_s", "to_s", "factor"})
        a = r.number(d, "from_s", key, lo=win[0], hi=win[1])
        b = r.number(d, "to_s", key, lo=win[0], hi=win[1])
        if b <= a:
            raise r.err(f"{key}.to_s", b, f"a time after from_s ({a}) inside window_s {win}")
        out.append((a, b, r.number(d, "factor", key, lo=1.0, hi=100.0)))
    return tuple(out)


def _convergence(r: Reader, raw) -> Convergence:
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
    return Convergence(
        retry_on_rise=r.flag(raw, "retry_on_rise", key, d.retry_on_rise),
        resolved_at_min_interval=r.flag(raw, "resolved_at_min_interval", key, d.resolved_at_min_interval),
        refine_by=r.choice(raw, "refine_by", key, REFINE_RULES, d.refine_by),
        refined_start=r.choice(raw, "refined_start", key, REFINED_STARTS, d.refined_start),
        enabled=en,
        objective_rel_tol=r.number(raw, "objective_rel_tol", key, default=d.objective_rel_tol, lo=0.0, hi=1.0, strict_lo=True),
        peak_deg_tol=r.number(raw, "peak_deg_tol", key, default=d.peak_deg_tol, lo=0.0, hi=90.0, strict_lo=True),
        peak_cm_tol=r.number(raw, "peak_cm_tol", key, default=d.peak_cm_tol, lo=0.0, hi=100.0, strict_lo=True),
        max_rounds=r.number(raw, "max_rounds", key, default=d.max_rounds, lo=1, hi=50, integer=True),
        max_intervals=r.number(raw, "max_intervals", key, default=d.max_intervals, lo=4, hi=20000, integer=True),
        split=r.number(raw, "split", key, default=d.split, lo=2, hi=16, integer=True),
        min_interval_s=r.number(raw, "min_interval_s", key, default=d.min_interval_s, lo=0.0, hi=1.0, strict_lo=True),
        warm_mu_init=r.number(raw, "warm_mu_init", key, default=d.warm_mu_init, lo=0.0, hi=1.0, strict_lo=True),
        state_tol_deg=r.number(raw, "state_tol_deg", key, default=d.state_tol_deg, lo=0.0, hi=90.0, strict_lo=True),
        min_refined_fraction=r.number(raw, "min_refined_fraction", key, default=d.min_refined_fraction, lo=0.0, hi=1.0))


TOP_KEYS = {"format", "case", "model", "perturbation", "window_s", "mesh", "excitation", "delay", "weights",
            "terminal_weights", "terminal_window_s", "effort_scale", "muscle", "bounds", "solver", "acceptance",
            "support", "effort", "model_overrides", "description", "control", "perturbations", "start_offset_deg",
            "tree_root", "end_constraints", "family_start", "symmetry"}


def problem_from_dict(doc: dict, file: str | Path = "<memory>") -> Problem:
    """A problem document (``read_raw``'s, overrides set) validated into a ``Problem``; every error a
    ``ProblemFileError`` naming ``file`` and the key."""
    r = problem_reader(file)
    _check_format(r, doc)
    case = doc.get("case")
    if not isinstance(case, str) or not case or "/" in case:
        raise r.err("case", case, "a case name such as set1_com (no slashes)")
    model_file, model = _model_file(r, doc)
    model_overrides = _model_overrides(r, doc.get("model_overrides", {}), model)
    win = _window(r, doc)
    mesh = _mesh(r, doc, win)
    excitation = _excitation(r, doc, model)
    delay = _delay(r, doc, win)
    weights = _weights(r, doc)
    terminal, tws = _terminal(r, doc, win)
    mus_d = r.section(doc, "muscle")
    r.unknown(mus_d, "muscle", {"tendon"})
    tendon = r.choice(mus_d, "tendon", "muscle", TENDONS, "elastic")
    joints_rad, act = _bounds(r, doc, list(model.coordinates))
    delay = _standing_floor(r, doc, delay, act)
    solver = _solver_options(r, doc)
    acceptance = _acceptance(r, doc)
    support = _support(r, doc)
    effort_measure, excitation_weight, effort_scale = _effort(r, doc)
    p_d = r.section(doc, "perturbation")
    direction_deg = direction_deg_of(r, p_d, model)
    perturbation = platform_motion(r, p_d, direction_deg)
    t0, t1 = float(win[0]), float(win[1])
    if not t0 <= delay.duration_s + t0 < tws[0]:
        raise r.err("delay.duration_s", delay.duration_s, f"a delay ending before the terminal window {tws}")
    control = parse_control(r, doc.get("control", {}), delay.duration_s, (t0, t1), excitation, delay.excitation)
    family = family_of(r, doc.get("perturbations"), p_d, direction_deg, control, model)
    if "family_start" in doc and not family:
        raise r.err("family_start", doc["family_start"], "no family_start without perturbations: (it says where a "
                    "family of profiles starts; a single case starts from control.start or --start-from)")
    family_start = r.choice(doc, "family_start", "", FAMILY_STARTS, "together")
    start_offset = start_offset_of(r, doc.get("start_offset_deg"), "start_offset_deg", model)
    tree_root = _tree_root(r, doc.get("tree_root"), model, control, start_offset, joints_rad)
    end_fraction = None if doc.get("end_constraints") is None else \
        r.number(doc, "end_constraints", "", lo=0.0, hi=1.0, strict_lo=True)
    symmetry = _symmetry(r, doc.get("symmetry", "auto"), apply_overrides(model, model_overrides), direction_deg,
                         excitation.legs, control.feedback, start_offset, joints_rad,
                         support.vertical_force_band_N is not None, tree_root)
    problem = Problem(
        case=case, file=str(file), model_file=model_file, perturbation=perturbation, perturbation_spec=dict(p_d),
        t_start_s=t0, t_end_s=t1, mesh=mesh, excitation=excitation, delay=delay, weights=weights,
        terminal_weights=terminal, terminal_window_s=tws, effort_scale=effort_scale, tendon=tendon,
        bounds=Bounds(joints_rad, (float(act[0]), float(act[1]))), solver=solver, acceptance=acceptance, support=support,
        effort_measure=effort_measure, model_overrides=model_overrides, direction_deg=direction_deg,
        control=control, family=family, family_start=family_start,
        start_offset_rad=start_offset, excitation_effort_weight=excitation_weight, tree_root=tree_root,
        end_constraint_fraction=end_fraction, symmetry=symmetry)
    legacy = identity.legacy_document(doc, model_file, p_d, weights, effort_measure, excitation_weight, effort_scale,
                                      model_overrides, symmetry)
    return replace(problem, legacy=(legacy, problem.config_hash()))


def _check_format(r: Reader, doc: dict) -> None:
    if doc.get("format") != FORMAT_ID:
        hint = ("; a file without one is not a problem on its own: if other problem files extend it (`extends:`), "
                "solve one of those" if doc.get("format") is None else "")
        raise r.err("format", doc.get("format"), f"'{FORMAT_ID}'{hint}")
    r.unknown(doc, "", TOP_KEYS)


def _model_file(r: Reader, doc: dict) -> tuple:
    """(path, validated model) of ``model``."""
    model_file = doc.get("model")
    if not isinstance(model_file, str) or not Path(model_file).is_file():
        raise r.err("model", model_file, "the path of an existing model YAML file, relative to the problem file")
    return model_file, _validated_model(r, model_file)


def _window(r: Reader, doc: dict) -> list:
    """``window_s``: [start, end] (s)."""
    win = doc.get("window_s", [0.0, 1.5])
    if not (isinstance(win, list) and len(win) == 2
            and all(isinstance(x, (int, float)) and not isinstance(x, bool) and math.isfinite(x) for x in win)
            and win[0] < win[1]):
        raise r.err("window_s", win, "[start, end] in s, finite numbers with start < end")
    return win


def _mesh(r: Reader, doc: dict, win) -> Mesh:
    mesh_d = r.section(doc, "mesh")
    r.unknown(mesh_d, "mesh", {"intervals", "scheme", "refine", "convergence"})
    return Mesh(r.number(mesh_d, "intervals", "mesh", default=50, lo=3, hi=5000, integer=True),
                r.choice(mesh_d, "scheme", "mesh", SCHEMES, "hermite-simpson"),
                _mesh_refine(r, mesh_d.get("refine", []), win),
                convergence=_convergence(r, mesh_d.get("convergence", {})))


def _excitation(r: Reader, doc: dict, model) -> Excitation:
    ex_d = r.section(doc, "excitation")
    r.unknown(ex_d, "excitation", {"parameterisation", "knots", "legs"})
    if "legs" in ex_d and not model.is_3d:
        raise r.err("excitation.legs", ex_d["legs"], "no 'legs' for a sagittal model (one lumped leg); it is a "
                    "3D-model key (identical | independent)")
    return Excitation(r.choice(ex_d, "parameterisation", "excitation", PARAMETERISATIONS, "spline"),
                      r.number(ex_d, "knots", "excitation", default=15, lo=4, hi=200, integer=True),
                      r.choice(ex_d, "legs", "excitation", LEGS, "identical") if model.is_3d else None)


def _delay(r: Reader, doc: dict, win) -> Delay:
    """``delay`` but its ``standing_min_activation`` (``_standing_floor``, once the activation bounds are read)."""
    de_d = r.section(doc, "delay")
    r.unknown(de_d, "delay", {"duration_s", "excitation", "standing_min_activation"})
    return Delay(r.number(de_d, "duration_s", "delay", default=0.1, lo=0.0, hi=win[1] - win[0]),
                 r.choice(de_d, "excitation", "delay", DELAY_MODES, "quiet_standing"))


def _standing_floor(r: Reader, doc: dict, delay: Delay, act) -> Delay:
    """``delay.standing_min_activation``, checked against the activation bounds ``act``."""
    de_d = r.section(doc, "delay")
    if de_d.get("standing_min_activation") is None:
        return delay
    if delay.excitation != "quiet_standing":
        raise r.err("delay.standing_min_activation", de_d["standing_min_activation"],
                    "no standing_min_activation with delay.excitation: free_constant (it sets the floor of the "
                    "quiet-standing solution, which free_constant does not use)")
    floor = r.number(de_d, "standing_min_activation", "delay", lo=float(act[0]), hi=float(act[1]))
    if floor >= act[1]:
        raise r.err("delay.standing_min_activation", floor, f"a value below the upper activation bound {act[1]}")
    return replace(delay, standing_min_activation=floor)


def _weights(r: Reader, doc: dict) -> dict:
    w_d = r.section(doc, "weights")
    r.unknown(w_d, "weights", set(WEIGHT_KEYS))
    return {k: r.number(w_d, k, "weights", lo=0.0) for k in WEIGHT_KEYS}


def _terminal(r: Reader, doc: dict, win) -> tuple[dict, tuple[float, float]]:
    """(``terminal_weights``, ``terminal_window_s`` (s))."""
    tw_d = r.section(doc, "terminal_weights")
    r.unknown(tw_d, "terminal_weights", set(TERMINAL_KEYS))
    terminal = {k: r.number(tw_d, k, "terminal_weights", default=DEFAULT_TERMINAL[k], lo=0.0) for k in TERMINAL_KEYS}
    tws = doc.get("terminal_window_s", [1.485, 1.5])
    if not (isinstance(tws, list) and len(tws) == 2 and win[0] <= tws[0] < tws[1] <= win[1]):
        raise r.err("terminal_window_s", tws, f"[start, end] in s inside window_s {win}")
    return terminal, (float(tws[0]), float(tws[1]))


def _acceptance(r: Reader, doc: dict) -> dict:
    acc_d = r.section(doc, "acceptance")
    r.unknown(acc_d, "acceptance", set(DEFAULT_ACCEPTANCE))
    return {k: r.number(acc_d, k, "acceptance", default=v, lo=0.0, strict_lo=True)
            for k, v in DEFAULT_ACCEPTANCE.items()}


def _support(r: Reader, doc: dict) -> Support:
    sup_d = r.section(doc, "support")
    r.unknown(sup_d, "support", {"vertical_force_band_N", "friction_coefficient"})
    return Support(*(None if sup_d.get(k) is None else r.number(sup_d, k, "support", lo=0.0, strict_lo=True)
                     for k in ("vertical_force_band_N", "friction_coefficient")))


def _effort(r: Reader, doc: dict) -> tuple[str, float, float]:
    """(``effort.measure``, ``effort.excitation_weight``, ``effort_scale``)."""
    eff_d = r.section(doc, "effort")
    r.unknown(eff_d, "effort", {"measure", "excitation_weight"})
    measure = r.choice(eff_d, "measure", "effort", EFFORT_MEASURES, "activation_squared")
    excitation_weight = r.number(eff_d, "excitation_weight", "effort", default=0.0, lo=0.0)
    scale = r.number(doc, "effort_scale", "", default=CALIBRATED_EFFORT_SCALE[measure], lo=0.0, strict_lo=True)
    return measure, excitation_weight, scale


def _bounds(r: Reader, doc: dict, coordinates: list[str]) -> tuple[dict, list]:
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


def _solver_options(r: Reader, doc: dict) -> SolverOptions:
    """``solver``: Ipopt's options, the derivatives and whether they are compiled."""
    s_d = r.section(doc, "solver")
    r.unknown(s_d, "solver", {"max_iterations", "tolerance", "constraint_tolerance", "linear_solver", "hessian",
                              "print_level", "ipopt", "derivatives", "compile"})
    ipopt = s_d.get("ipopt", {})
    if not isinstance(ipopt, dict):
        raise r.err("solver.ipopt", ipopt, "a mapping of raw Ipopt options")
    ipopt = {k: _ipopt_value(v) for k, v in ipopt.items()}
    solver = SolverOptions(
        max_iterations=r.number(s_d, "max_iterations", "solver", default=1000, lo=0, integer=True),
        tolerance=r.number(s_d, "tolerance", "solver", default=1e-6, lo=0.0, strict_lo=True),
        constraint_tolerance=r.number(s_d, "constraint_tolerance", "solver", default=1e-6, lo=0.0, strict_lo=True),
        linear_solver=r.choice(s_d, "linear_solver", "solver", LINEAR_SOLVERS, "mumps"),
        hessian=r.choice(s_d, "hessian", "solver", HESSIANS, "exact"),
        print_level=r.number(s_d, "print_level", "solver", default=5, lo=0, hi=12, integer=True),
        ipopt=dict(ipopt),
        derivatives=r.choice(s_d, "derivatives", "solver", DERIVATIVES, "structured"),
        compile=s_d.get("compile", False))
    if not isinstance(solver.compile, bool):
        raise r.err("solver.compile", solver.compile, "true or false")
    if solver.compile and solver.derivatives != "structured":
        raise r.err("solver.compile", True, "solver.derivatives: structured (only its per-point functions are "
                                            "compiled), or solver.compile: false")
    return solver


def _symmetry(r: Reader, raw, model, direction_deg: float, legs, feedback: bool, start_offset: dict, joints_rad: dict,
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


def _tree_root(r: Reader, raw, model, control, start_offset: dict, joints_rad: dict) -> str | None:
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


def _model_overrides(r: Reader, raw, model) -> dict:
    """``model_overrides`` checked against the model (see ``model.overrides``)."""
    from colloc_balance.model.overrides import OverrideError, validate_overrides

    try:
        return validate_overrides(raw, model)
    except OverrideError as exc:
        raise r.err("model_overrides" + (f".{exc.key}" if exc.key else ""), exc.found, exc.expected) from exc


def _validated_model(r: Reader, model_file: str):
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
