"""The ``Problem``: one balance problem, typed and validated, as ``problem_file.load_problem`` reads it."""
from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

from colloc_balance.problem import identity
from colloc_balance.problem.control import Control
from colloc_balance.problem.sections import (WEIGHT_KEYS, Bounds, Convergence, Delay, Excitation, Mesh,
                                             SolverOptions, Support)


@dataclass(frozen=True, kw_only=True)
class Problem:
    """A balance problem, typed and validated (SI inside): what ``load_problem`` reads from a problem file. Its
    canonical dictionary and configuration hash are derived from these fields (``identity``)."""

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
    #: (version-1 document, the hash the problem had when it was read from it): ``identity.legacy_hashes``'s input,
    #: offered by ``known_hashes`` only while the problem keeps that hash
    legacy: tuple | None = field(default=None, compare=False, repr=False)

    def end_constraint_limits(self) -> dict | None:
        """The bounds ``end_constraints`` puts on the last point: that fraction of the ``acceptance`` limits of the
        CoM displacement (cm), CoM velocity (cm/s) and trunk angle (deg); None without them."""
        f = self.end_constraint_fraction
        return None if f is None else {k: f * self.acceptance[k] for k in ("com_cm", "com_vel_cm_s", "trunk_deg")}

    @property
    def n_points(self) -> int:
        """Collocation points of the mesh (Hermite-Simpson: nodes and midpoints)."""
        n = self.mesh.intervals
        return 2 * n + 1 if self.mesh.scheme == "hermite-simpson" else n + 1

    # --- the same problem, changed ----------------------------------------------------------------------------

    def profile(self, index: int) -> "Problem":
        """The problem of one profile of a family: its own perturbation, case ``<case>_<name>``, no family."""
        name, motion, spec, offset = self.family[index]
        case = f"{self.case}_{name}"

        def legacy(doc: dict) -> dict:
            doc = {k: v for k, v in doc.items() if k not in ("perturbations", "start_offset_deg", "family_start")}
            doc.update(case=case, perturbation=dict(spec))
            if offset:
                doc["start_offset_deg"] = {c: math.degrees(v) for c, v in offset.items()}
            return doc

        return self._changed(legacy, case=case, perturbation=motion, perturbation_spec=dict(spec), family=(),
                             family_start="together", start_offset_rad=dict(offset))

    def with_weights(self, **weights: float) -> "Problem":
        """Same problem, other cost weights (k_x, k_theta, k_mu)."""
        w = dict(self.weights)
        for k, v in weights.items():
            if k not in WEIGHT_KEYS:
                raise KeyError(f"unknown weight {k!r}; expected one of {WEIGHT_KEYS}")
            w[k] = float(v)
        return self._changed(lambda doc: {**doc, "weights": w}, weights=w)

    def with_intervals(self, intervals: int) -> "Problem":
        """Same problem on another mesh size (the configuration hash follows)."""
        if intervals < 3:
            raise ValueError(f"mesh intervals {intervals}: expected >= 3")
        n = int(intervals)
        return self._changed(lambda doc: {**doc, "mesh": dict(doc.get("mesh", {}), intervals=n)},
                             mesh=replace(self.mesh, intervals=n))

    def with_nodes(self, nodes_s) -> "Problem":
        """Same problem on explicit mesh nodes (s, increasing, from the window start to its end; must
        hold the delay end and the terminal window start). The configuration hash follows."""
        nodes = tuple(float(t) for t in nodes_s)
        n = len(nodes) - 1
        return self._changed(lambda doc: {**doc, "mesh": dict(doc.get("mesh", {}), intervals=n, nodes_s=list(nodes))},
                             mesh=replace(self.mesh, intervals=n, nodes_s=nodes))

    def on_fixed_mesh(self, nodes_s) -> "Problem":
        """Same problem on explicit mesh nodes (s) with mesh convergence off (e.g. every point of a walk on
        the converged mesh of its first point)."""
        p = self.with_nodes(nodes_s)
        return p._changed(lambda doc: {**doc, "mesh": dict(doc["mesh"], convergence={"enabled": False})},
                          mesh=replace(p.mesh, convergence=Convergence(enabled=False)))

    def _changed(self, legacy_change, **changes) -> "Problem":
        """``dataclasses.replace`` with ``changes``, the version-1 document changed alike by ``legacy_change`` (a
        function of the document) while it still describes this problem."""
        new = replace(self, legacy=None, **changes)
        if self.legacy is None:
            return new
        text = Path(self.model_file).read_text()  # the model is the same for both: read and hashed once
        if self._legacy_document(self.config_hash(text)) is None:
            return new
        return replace(new, legacy=(legacy_change(self.legacy[0]), identity.config_hash(new, text)))

    # --- identity ---------------------------------------------------------------------------------------------

    def canonical(self) -> dict:
        """Everything that makes this problem what it is (``identity.canonical``)."""
        return identity.canonical(self)

    def same_nlp_as(self, other: "Problem") -> bool:
        """True when both problems transcribe to the same NLP apart from the cost weights (one NLP serves both)."""
        mine, theirs = self.canonical(), other.canonical()
        return all(mine[k] == theirs[k] for k in set(mine) | set(theirs) if k not in ("weights", "case"))

    def config_hash(self, model_text: str | None = None) -> str:
        """Hash of the canonical dictionary (``identity.config_hash``): the model's content included, the keys that
        change how fast the answer comes and never the answer left out, so a finished case stays finished when a
        sweep is resumed with them changed. Referenced files enter by their content."""
        return identity.config_hash(self, model_text)

    def known_hashes(self) -> list[str]:
        """The configuration hashes a finished folder of this problem may carry: ``config_hash`` first, then the
        earlier versions' (``identity.known_hashes``); version 1 only while the problem is the one its file
        describes."""
        mine = identity.canonical(self)
        return identity.known_hashes(mine, self._legacy_document(identity.digest(mine)))

    def _legacy_document(self, now: str | None = None) -> dict | None:
        """The version-1 document, if this problem still has the hash it had when read from it."""
        if self.legacy is None:
            return None
        doc, then = self.legacy
        return doc if then == (now if now is not None else self.config_hash()) else None
