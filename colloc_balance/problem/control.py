"""``control:`` in a problem file: how the excitations after the neural delay are chosen.

``open_loop`` (default): every excitation is free at every mesh node (the study's formulation).
``delayed_feedback``: each excitation is a law of what was sensed ``feedback_delay_s`` earlier,

    e_m(t) = e_m,stand + sum_s ( k+_ms r( y_s(t - tau) / Y_s) + k-_ms r(-y_s(t - tau) / Y_s) ),

with the sensed signals y_s relative to quiet standing (``SIGNALS``: CoM displacement, velocity and
acceleration relative to the feet, trunk angle and angular velocity; and, by ``JOINT_SIGNALS``, every joint
angle and every joint angular velocity of the model), Y_s their scales
(``SIGNAL_SCALES``, SI), r a smooth ramp (0 below 0, linear above ``rectification_width``) and
non-negative gains constant in time: one per muscle, signal and direction (``gains: per_muscle``) or
``synergies: N`` non-negative muscle weights (0..1) times non-negative per-synergy gains; ``gains: none`` optimises
no gains at all (the feedback is then the fixed ``standing_law`` alone, and what the NLP chooses is the
feedforward term, if any).
``rectification: none`` drops the ramp: the law is then linear, e_m = e_m,stand + sum_s k_ms y_s / Y_s with one
signed gain per muscle and signal (in [-max_gain, max_gain]; synergies: non-negative weights times signed
per-synergy gains), it can lower an excitation below quiet standing, and the excitation bounds hold it (path
constraints at every node; the replay clips to them). The ramp law is flat at quiet standing, so there no
gain acts on a small deviation; the linear one does. The law is
the transcription's (``transcription.feedback``); the forward verdict replays the same law
(``verify.policy``). Formulation section 12.

``standing_law: FILE`` adds a fixed linear law to the optimised one, e_m += sum_s K0_ms y_s(t - tau) / Y_s, with K0
read from FILE (an .npz with ``gains``, n_e x signals per signal scale, and ``signals``, the law's signal names in
order; ``colloc-balance stabilise`` writes one). Its purpose is a law that holds quiet standing: the ramp law is
flat there, so with K0 a stabilising law the loop linearised at standing is K0's, whatever the optimised gains.

``gain_signals: [...]`` (with a standing law) lets the optimised gains read only those of ``signals`` (say the
task-level ones, on top of a standing law of the joints too): fewer gain columns, each of which reaches every node.

``feedforward: free`` adds an open-loop term to the law, e_m(t) = law_m(t) + f_m(t), one free value per
muscle and mesh node after the delay (linear between nodes, 0 at the delay's end), paid for by its own
effort term ``feedforward_weight`` x k_mu x s_mu x S[sum_m f_m^2] (the activation effort's weight and
scale), so that a response can be split into a feedback and a feedforward part. ``none`` (default): pure
feedback.

``gain_weight: W`` (>= 0, default 0) prices the optimised law: W x sum of G_ms^2 is added to the objective (its own
units), G the gains per signal scale (with synergies the muscle weights times the synergy gains). On one profile
the objective is nearly flat across many laws (a gain bound of 30 instead of 10 moves the optimum by under 0.01 %
and its largest gains to other muscles); a small price picks the smallest law that does the task, so that the
gains no longer depend on a bound that is not needed. In a family every profile's objective carries it.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

#: Sensed signals, their SI units and the scale each is divided by in the law (a gain of 1 on a
#: scaled signal adds an excitation of 1 per scale): 1 cm, 10 cm/s, 100 cm/s^2, 5 deg, 50 deg/s.
SIGNALS = ("com_displacement", "com_velocity", "com_acceleration", "trunk_angle", "trunk_velocity")
SIGNAL_UNITS = {"com_displacement": "m", "com_velocity": "m/s", "com_acceleration": "m/s^2",
                "trunk_angle": "rad", "trunk_velocity": "rad/s"}
SIGNAL_SCALES = {"com_displacement": 0.01, "com_velocity": 0.1, "com_acceleration": 1.0,
                 "trunk_angle": math.radians(5.0), "trunk_velocity": math.radians(50.0)}
#: Problem-file units of each signal (reports): cm, cm/s, cm/s^2, deg, deg/s, and SI -> those units.
EDGE_UNITS = {"com_displacement": ("cm", 100.0), "com_velocity": ("cm/s", 100.0),
              "com_acceleration": ("cm/s^2", 100.0), "trunk_angle": ("deg", math.degrees(1.0)),
              "trunk_velocity": ("deg/s", math.degrees(1.0))}
#: Joint-level signals: ``joint_angles`` senses every rotational coordinate of the model (its angle relative to
#: quiet standing, one signal ``<coordinate>_angle`` each), ``joint_velocities`` their angular velocities
#: (``<coordinate>_velocity``); scales 5 deg and 50 deg/s, as the trunk's. On the 3D model the pelvis's three
#: orientation angles relative to the floor count as rotational coordinates; its translations do not.
JOINT_SIGNALS = ("joint_angles", "joint_velocities")
JOINT_SUFFIX = {"joint_angles": "_angle", "joint_velocities": "_velocity"}
MODES = ("open_loop", "delayed_feedback")
GAIN_MODES = ("per_muscle", "synergies", "none")
KEYS = {"mode", "feedback_delay_s", "signals", "gains", "synergies", "rectification", "rectification_width",
        "max_gain", "start", "feedforward", "feedforward_weight", "standing_law", "gain_signals", "law_points",
        "gain_weight"}
#: ``ramp``: each signal direction through the smooth ramp r (the law is flat at quiet standing);
#: ``none``: no ramp, one signed gain per muscle and signal: the law is linear (it acts on the smallest deviation)
RECTIFICATIONS = ("ramp", "none")
FEEDFORWARD = ("none", "free")
#: Where the NLP imposes the law: ``points`` (the default: every collocation point, Hermite-Simpson's midpoints
#: too, so the dynamics there see the excitation the replayed law gives) or ``nodes`` (the mesh nodes after the
#: delay only; the excitations linear between them, Hermite-Simpson's midpoints their average)
LAW_POINTS = ("nodes", "points")
#: Where a feedback solve without a given guess starts (``solver.feedback_start``): the law fitted to the
#: open-loop optimum on the same mesh, quiet standing held with equal gains, or the trajectory of the
#: standing law alone (``standing_law``: the optimised gains 0; needs ``control.standing_law``).
STARTS = ("open_loop_fit", "standing", "standing_law")


def signal_scale(name: str) -> float:
    """Y_s (SI) of a sensed signal, task-level or an expanded joint signal (``<coordinate>_angle`` rad,
    ``<coordinate>_velocity`` rad/s)."""
    if name in SIGNAL_SCALES:
        return SIGNAL_SCALES[name]
    return SIGNAL_SCALES["trunk_angle"] if name.endswith("_angle") else SIGNAL_SCALES["trunk_velocity"]


def edge_unit(name: str) -> tuple[str, float]:
    """(problem-file unit, factor SI -> that unit) of a sensed signal (``signal_scale``'s names)."""
    if name in EDGE_UNITS:
        return EDGE_UNITS[name]
    return EDGE_UNITS["trunk_angle"] if name.endswith("_angle") else EDGE_UNITS["trunk_velocity"]


@dataclass(frozen=True)
class Control:
    """The ``control`` block (SI). ``feedback_delay_s`` None: the neural delay (``delay.duration_s``)."""

    mode: str = "open_loop"
    feedback_delay_s: float | None = None
    signals: tuple[str, ...] = SIGNALS
    gains: str = "per_muscle"
    synergies: int = 0
    #: width of the ramp r in units of the signal's scale: r(z) = z^2 / (2 w) on [0, w], z - w/2 above
    rectification_width: float = 0.1
    #: upper bound of every gain (excitation per signal scale); the synergy weights are bounded by 1
    max_gain: float = 10.0
    #: the start of a solve without a given guess (``STARTS``)
    start: str = "open_loop_fit"
    #: ``none`` (pure feedback) or ``free`` (an open-loop term added to the law, module docstring)
    feedforward: str = "none"
    #: price of the feedforward term relative to the activation effort (-)
    feedforward_weight: float = 1.0
    #: ``RECTIFICATIONS``: the ramp (default) or none (a linear law, held inside the excitation bounds by them)
    rectification: str = "ramp"
    #: an .npz file of a fixed linear law added to the optimised one (module docstring); None: none
    standing_law: str | None = None
    #: the signals the optimised gains read (a subset of ``signals``, joint groups by group name); None: all of them.
    #: The standing law reads every signal of ``signals``
    gain_signals: tuple[str, ...] | None = None
    #: ``LAW_POINTS``: where the NLP imposes the law
    law_points: str = "points"
    #: price of the optimised gains, W x sum G^2 added to the objective (objective units per squared gain per scale)
    gain_weight: float = 0.0

    @property
    def has_feedforward(self) -> bool:
        return self.feedback and self.feedforward == "free"

    @property
    def feedback(self) -> bool:
        return self.mode == "delayed_feedback"

    def delay_s(self, neural_delay_s: float) -> float:
        """The feedback delay tau (s)."""
        return neural_delay_s if self.feedback_delay_s is None else self.feedback_delay_s

    def signal_names(self, rotational: tuple[str, ...] = ()) -> list[str]:
        """The sensed signals one by one: the task-level names as given, each joint group expanded over the
        model's rotational coordinates ``rotational`` (``<coordinate>_angle``, ``<coordinate>_velocity``)."""
        out: list[str] = []
        for s in self.signals:
            out += [c + JOINT_SUFFIX[s] for c in rotational] if s in JOINT_SIGNALS else [s]
        return out

    def gain_signal_names(self, rotational: tuple[str, ...] = ()) -> list[str]:
        """``signal_names`` of the signals the optimised gains read (``gain_signals``; default all)."""
        if self.gain_signals is None:
            return self.signal_names(rotational)
        return Control(signals=self.gain_signals).signal_names(rotational)

    def directions(self, rotational: tuple[str, ...] = ()) -> list[str]:
        """Names of the columns of the gain matrix: the rectified signal directions, s+ then s- per signal; with
        ``rectification: none`` the signals themselves (one signed gain each). ``rotational``: as
        ``signal_names``."""
        names = self.signal_names(rotational)
        if self.rectification == "none":
            return names
        return [f"{s}{d}" for s in names for d in ("+", "-")]


def parse_control(r, raw, delay_s: float, window_s: tuple[float, float], excitation, delay_mode: str) -> Control:
    """Validate the ``control`` mapping (``r``: the problem file's reader, naming file and key)."""
    if not isinstance(raw, dict):
        raise r.err("control", raw, "a mapping (mode: open_loop | delayed_feedback, ...)")
    r.unknown(raw, "control", KEYS)
    mode = r.choice(raw, "mode", "control", MODES, "open_loop")
    if mode == "open_loop":
        extra = sorted(set(raw) - {"mode"})
        if extra:
            raise r.err(f"control.{extra[0]}", raw[extra[0]], "no feedback keys with mode: open_loop (set mode: "
                        "delayed_feedback to use them)")
        return Control()
    span = window_s[1] - window_s[0]
    tau = r.number(raw, "feedback_delay_s", "control", default=None, lo=0.0, hi=span, strict_lo=True) \
        if raw.get("feedback_delay_s") is not None else None
    signals = raw.get("signals", list(SIGNALS))
    if not (isinstance(signals, list) and signals and all(s in SIGNALS + JOINT_SIGNALS for s in signals)
            and len(set(signals)) == len(signals)):
        raise r.err("control.signals", signals,
                    f"a non-empty list of distinct names from {list(SIGNALS + JOINT_SIGNALS)}")
    gains = r.choice(raw, "gains", "control", GAIN_MODES, "per_muscle")
    syn = r.number(raw, "synergies", "control", default=0 if gains != "synergies" else ..., lo=0, hi=50, integer=True)
    if gains == "synergies" and syn < 1:
        raise r.err("control.synergies", syn, "an integer >= 1 with gains: synergies")
    if gains != "synergies" and syn:
        raise r.err("control.synergies", syn, f"no synergies with gains: {gains} (set gains: synergies)")
    if gains == "none" and raw.get("standing_law") is None:
        raise r.err("control.gains", "none", "per_muscle or synergies without control.standing_law (with gains: none "
                    "the feedback is the fixed standing law alone)")
    if excitation.parameterisation != "mesh":
        raise r.err("excitation.parameterisation", excitation.parameterisation,
                    "mesh with control.mode delayed_feedback (the law gives the excitation at every mesh node)")
    if delay_mode != "quiet_standing":
        raise r.err("delay.excitation", delay_mode, "quiet_standing with control.mode delayed_feedback (nothing "
                    "was sensed before the platform moved)")
    if "feedforward_weight" in raw and raw.get("feedforward", "none") != "free":
        raise r.err("control.feedforward_weight", raw["feedforward_weight"], "no feedforward_weight without "
                    "feedforward: free (it prices the feedforward term)")
    rectification = r.choice(raw, "rectification", "control", RECTIFICATIONS, "ramp")
    if "rectification_width" in raw and raw["rectification_width"] is None:  # null: as if not given (drops an extended one)
        raw = {k: v for k, v in raw.items() if k != "rectification_width"}
    if rectification == "none" and "rectification_width" in raw:
        raise r.err("control.rectification_width", raw["rectification_width"], "no rectification_width with "
                    "rectification: none (there is no ramp; when a file this one extends sets it, drop it with "
                    "rectification_width: null, or --set control.rectification_width=null)")
    standing_law = raw.get("standing_law")
    if raw.get("start") == "standing_law" and standing_law is None:
        raise r.err("control.start", "standing_law", "open_loop_fit or standing without control.standing_law (the "
                    "standing_law start replays that law)")
    if standing_law is not None:
        from pathlib import Path

        if not isinstance(standing_law, str) or not Path(standing_law).is_file():
            raise r.err("control.standing_law", standing_law, "an existing .npz file of a linear law (gains, signals), "
                        "e.g. written by colloc-balance stabilise")
    gain_signals = raw.get("gain_signals")
    if gain_signals is not None:
        if not (isinstance(gain_signals, list) and gain_signals and all(g in signals for g in gain_signals)
                and len(set(gain_signals)) == len(gain_signals)):
            raise r.err("control.gain_signals", gain_signals,
                        f"a non-empty list of distinct names from control.signals ({signals})")
        if standing_law is None:
            raise r.err("control.gain_signals", gain_signals, "no gain_signals without control.standing_law (the "
                        "signals no optimised gain reads are sensed for the standing law)")
        if gains == "none":
            raise r.err("control.gain_signals", gain_signals, "no gain_signals with gains: none (there are no "
                        "optimised gains)")
        gain_signals = tuple(gain_signals)
    if "gain_weight" in raw and gains == "none":
        raise r.err("control.gain_weight", raw["gain_weight"], "no gain_weight with gains: none (there are no "
                    "optimised gains to price)")
    return Control(mode, tau, tuple(signals), gains, syn,
                   r.number(raw, "rectification_width", "control", default=0.1, lo=0.0, hi=10.0, strict_lo=True),
                   r.number(raw, "max_gain", "control", default=10.0, lo=0.0, strict_lo=True),
                   r.choice(raw, "start", "control", STARTS, "open_loop_fit"),
                   r.choice(raw, "feedforward", "control", FEEDFORWARD, "none"),
                   r.number(raw, "feedforward_weight", "control", default=1.0, lo=0.0), rectification, standing_law, gain_signals,
                   r.choice(raw, "law_points", "control", LAW_POINTS, "points"),
                   r.number(raw, "gain_weight", "control", default=0.0, lo=0.0))
