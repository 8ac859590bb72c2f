"""The typed sections of a problem (SI inside) and the choices and defaults of their keys.

Each section is a frozen dataclass read from one mapping of a problem file (``problem_file``); the ``Problem``
(``problem``) holds one of each. The defaults here are the problem file's defaults.
"""
from __future__ import annotations

from dataclasses import dataclass, field

from colloc_balance.reader import FileKeyError, Reader


class ProblemFileError(FileKeyError):
    """A problem file (or a sweep or population file) is malformed: the message names file, key, found and
    expected."""


def problem_reader(file) -> Reader:
    """The reader of a problem file (its errors ``ProblemFileError``)."""
    return Reader(file, ProblemFileError)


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
    ipopt: dict = field(default_factory=dict)  # raw Ipopt options (the file's solver.ipopt)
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
