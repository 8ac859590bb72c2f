"""The model, typed (SI): its bodies, joints, muscles, passive moments and feet, as a model file describes them
(``schema`` reads and validates one)."""
from __future__ import annotations

from dataclasses import dataclass, field


JOINT_TYPES = ("revolute", "slider")


@dataclass(frozen=True)
class Body:
    """Rigid body. ``com_m`` in the body frame (m); inertia about the CoM, body axes (kg m^2)."""

    name: str
    mass_kg: float
    com_m: tuple[float, float, float]
    inertia_kg_m2: tuple[float, float, float, float, float, float]  # Ixx Iyy Izz Ixy Ixz Iyz
    lumped_from: tuple[str, ...] = ()


@dataclass(frozen=True)
class Polynomial1D:
    """Coefficients c0..cn (SI units of the output) of a polynomial in one coordinate (rad)."""

    coefficients: tuple[float, ...]

    def __call__(self, q):
        out = 0.0
        for c in reversed(self.coefficients):
            out = out * q + c
        return out


@dataclass(frozen=True)
class Joint:
    """One-coordinate joint. ``revolute``: the child rotates by ``q`` (rad) about ``axis`` (parent
    frame); ``slider``: the child translates by ``q`` (m) along ``axis``, without rotating.

    Child origin in parent = parent_offset_m + translation(q) - R(q) @ child_offset_m,
    where translation(q) (m) is the optional coupled translation of a revolute joint (one
    polynomial per axis), or q * axis for a slider.
    """

    name: str
    type: str
    parent: str
    child: str
    coordinate: str
    axis: tuple[float, float, float]
    parent_offset_m: tuple[float, float, float]
    child_offset_m: tuple[float, float, float]
    range_rad: tuple[float, float]
    default_rad: float
    translation_m: tuple[Polynomial1D, Polynomial1D, Polynomial1D] | None = None
    translation_fit_max_error_mm: float | None = None
    opensim_coordinate: str | None = None
    opensim_sign: float = 1.0
    #: traversed from the child to the parent (a tree rooted below the joint, e.g. at a foot): the child is placed
    #: first and the parent follows from the inverse of the joint's transform
    reversed: bool = False


@dataclass(frozen=True)
class PassiveMoment:
    """Coordinate-limit passive moment (N m), per coordinate:

    M(q, qdot) = k1 exp(k2 (q - theta2)) + k3 exp(k4 (q - theta1)) - damping * qdot
    """

    coordinate: str
    k1_N_m: float
    k2_per_rad: float
    k3_N_m: float
    k4_per_rad: float
    theta1_rad: float
    theta2_rad: float
    damping_N_m_s_per_rad: float


@dataclass(frozen=True)
class PathPolynomial:
    """Musculotendon length l(q) = sum_k c_k prod_j q_j^e_kj (m, q in rad)."""

    exponents: tuple[tuple[int, ...], ...]
    coefficients_m: tuple[float, ...]
    rms_length_error_mm: float
    max_length_error_mm: float
    rms_moment_arm_error_mm: float
    max_moment_arm_error_mm: float


@dataclass(frozen=True)
class Muscle:
    """Hill-type musculotendon unit (De Groote 2016 curves)."""

    name: str
    max_isometric_force_N: float
    optimal_fiber_length_m: float
    tendon_slack_length_m: float
    pennation_angle_rad: float
    max_contraction_velocity_lopt_per_s: float
    coordinates: tuple[str, ...]
    path: PathPolynomial
    lumped_from: tuple[str, ...] = ()


@dataclass(frozen=True)
class Contact:
    """Foot support geometry in the root body's frame (m); the sole is the line y = sole_y_m."""

    body: str
    heel_x_m: float
    toe_x_m: float
    sole_y_m: float


@dataclass(frozen=True)
class Foot:
    """A foot held on the platform (3D models): ``body`` is welded to the platform at its pose in the
    default posture, and ``locked_coordinates`` (the toes' mtp) keep their default values. The sole
    rectangle in the body frame (m): ``heel_x_m`` .. ``toe_x_m`` along x, ``medial_z_m`` ..
    ``lateral_z_m`` along z (lateral = away from the body's midplane), on the plane y = ``sole_y_m``."""

    body: str
    heel_x_m: float
    toe_x_m: float
    medial_z_m: float
    lateral_z_m: float
    sole_y_m: float
    locked_coordinates: tuple[str, ...] = ()


@dataclass(frozen=True)
class MuscleModelParameters:
    """Constants of the De Groote-Fregly 2016 curves (defaults equal OpenSim's)."""

    tendon_strain_at_one_norm_force: float = 0.049
    passive_fiber_strain_at_one_norm_force: float = 0.6
    activation_time_constant_s: float = 0.015
    deactivation_time_constant_s: float = 0.060
    activation_smoothing: float = 10.0
    fiber_damping: float = 0.0


@dataclass(frozen=True)
class Model:
    """A validated model; see ``models/FORMAT.md``."""

    name: str
    gravity_m_s2: tuple[float, float, float]
    root: str
    platform_axis: tuple[float, float, float]
    root_offset_m: tuple[float, float, float]
    bodies: tuple[Body, ...]
    joints: tuple[Joint, ...]
    hat_body: str
    hat_forward_sign: float
    passive_moments: tuple[PassiveMoment, ...]
    passive_moments_source: str
    muscles: tuple[Muscle, ...]
    contact: Contact | None
    muscle_model: MuscleModelParameters = field(default_factory=MuscleModelParameters)
    source: dict = field(default_factory=dict)
    notes: tuple[str, ...] = ()
    file: str = "<memory>"
    content_sha256: str = ""
    #: massless reference frames (intermediate frames of multi-coordinate joints)
    frames: tuple[str, ...] = ()
    #: feet held on the platform by kinematic constraints (3D models; sagittal models use ``contact``)
    feet: tuple[Foot, ...] = ()
    #: orientation of the root in the platform frame (row-major 3x3; None: the platform's axes)
    root_rotation: tuple[float, ...] | None = None
    #: joints welded at their default values (``dynamics.reroot.welded``); kept to write every coordinate out
    welded_joints: tuple[Joint, ...] = ()
    #: a floating base that re-rooting removed (``dynamics.reroot.rooted_at``): its joints from the old root, at
    #: ``base_offset_m`` in the platform frame, to ``base_body`` (whose pose gives their coordinates)
    base_joints: tuple[Joint, ...] = ()
    base_offset_m: tuple[float, float, float] = (0.0, 0.0, 0.0)
    base_body: str | None = None

    @property
    def is_3d(self) -> bool:
        """True for a model whose feet are held by constraints (no single support body)."""
        return bool(self.feet)

    @property
    def coordinates(self) -> tuple[str, ...]:
        return tuple(j.coordinate for j in self.joints)

    @property
    def n_q(self) -> int:
        return len(self.joints)

    @property
    def n_muscles(self) -> int:
        return len(self.muscles)

    def body(self, name: str) -> Body:
        return next(b for b in self.bodies if b.name == name)

    def default_posture_rad(self) -> list[float]:
        return [j.default_rad for j in self.joints]

    @property
    def total_mass_kg(self) -> float:
        return sum(b.mass_kg for b in self.bodies)

    @property
    def body_weight_N(self) -> float:
        """Total mass x |vertical gravity| (N)."""
        return self.total_mass_kg * abs(self.gravity_m_s2[1])
