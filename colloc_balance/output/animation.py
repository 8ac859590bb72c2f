"""An animated stick figure of a solved case (``motion.gif``): the segments over the moving platform,
the whole-body centre of mass (with its projection on the platform) and the centre of pressure; 3D
models get a second, frontal view. Drawn with matplotlib and written with Pillow (which matplotlib depends on).

Geometry comes from the model's own forward kinematics (``dynamics.multibody``): a segment joins
each body's origin to the origins of its child bodies; a body with no child body (the trunk, the toes)
(and the HAT, which carries the trunk) is drawn from its origin through its centre of mass to twice that distance; a foot is drawn along its
sole from heel to toe. Positions in metres in the ground frame: x forward, y up, z to the right.
"""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import casadi as ca
import numpy as np

from colloc_balance.dynamics import multibody
from colloc_balance.model.model import Model

#: frames per second of the GIF; the motion plays in real time
FPS = 25
#: pixels per inch of the GIF's frames
DPI = 90


@dataclass
class StickFigure:
    """(q (rad), platform position (m)) -> 3 x n_points positions (m), and the segments between points."""

    points: ca.Function
    segments: list[tuple[int, int]]
    com_index: int  # the column of the whole-body CoM
    names: list[str]  # what each column is: a body's origin (its name), "<body>_tip", "_heel", "_toe", "com"


def _child_bodies(model: Model) -> dict[str, list[str]]:
    """Each body's child bodies, through the massless frames between them."""
    bodies = {b.name for b in model.bodies}
    parent_of = {j.child: j.parent for j in model.joints}

    def body_above(name: str) -> str | None:
        p = parent_of.get(name)
        while p is not None and p not in bodies:
            p = parent_of.get(p)
        return p
    children: dict[str, list[str]] = {b.name: [] for b in model.bodies}
    for b in model.bodies:
        above = body_above(b.name)
        if above is not None:
            children[above].append(b.name)
    return children


def _soles(model: Model) -> list[tuple[str, float, float, float]]:
    """(body, heel x, toe x, sole y) in the body frame (m) of every foot on the platform."""
    if model.feet:
        return [(f.body, f.heel_x_m, f.toe_x_m, f.sole_y_m) for f in model.feet]
    c = model.contact
    return [(c.body, c.heel_x_m, c.toe_x_m, c.sole_y_m)] if c is not None else []


def stick_figure(model: Model) -> StickFigure:
    """The points and segments of ``model``'s stick figure as a CasADi function of (q, platform x)."""
    q, qd, xp = ca.SX.sym("q", model.n_q), ca.SX.zeros(model.n_q), ca.SX.sym("xp")
    rot, org, coms, _ = multibody.forward_kinematics(model, q, qd, xp)
    cols, index, segments = [], {}, []

    def add(key, expr) -> int:
        index[key] = len(cols)
        cols.append(expr)
        return index[key]
    for b in model.bodies:
        add(b.name, org[b.name])
    for b, kids in _child_bodies(model).items():
        for k in kids:
            segments.append((index[b], index[k]))
        if not kids or b == model.hat_body:  # the trunk (HAT) is drawn even where the legs hang from it
            tip = add(f"{b}_tip", 2 * coms[b] - org[b])
            segments.append((index[b], tip))
    for body, heel, toe, sole in _soles(model):
        h = add(f"{body}_heel", org[body] + rot[body] @ ca.SX([heel, sole, 0.0]))
        t = add(f"{body}_toe", org[body] + rot[body] @ ca.SX([toe, sole, 0.0]))
        segments += [(h, t), (index[body], h), (index[body], t)]
    mass = sum(b.mass_kg for b in model.bodies)
    com = add("com", sum(b.mass_kg * coms[b.name] for b in model.bodies) / mass)
    names = sorted(index, key=index.get)
    return StickFigure(ca.Function("stick_points", [q, xp], [ca.horzcat(*cols)]), segments, com, names)


def centre_of_pressure(sol) -> np.ndarray:
    """Ground-frame centre of pressure (m), 3 x n_pts: both feet together for 3D models."""
    model, axis = sol.ocp.model, np.asarray(sol.ocp.model.platform_axis)
    xp = sol.ocp.platform[0]
    if not model.is_3d:
        x = xp * axis[0] + model.root_offset_m[0] + np.asarray(sol.extra["cop_x_m"])
        return np.vstack([x, np.zeros_like(x), np.zeros_like(x)])
    num, den = np.zeros((3, xp.size)), np.zeros(xp.size)
    for f, plane in zip(model.feet, sol.ocp.dyn.sole_planes):
        u, v, fy = (np.asarray(sol.extra[f"{f.body}_{k}"]) for k in ("cop_u_m", "cop_v_m", "fy_N"))
        point = np.asarray(plane.origin)[:, None] + np.outer(plane.u, u) + np.outer(plane.v, v)
        num, den = num + point * fy, den + fy
    return num / np.where(np.abs(den) > 1e-9, den, np.nan) + np.outer(axis, xp)


def frames(sol, fps: int = FPS) -> dict[str, np.ndarray]:
    """The figure's points (n_frames x 3 x n_points, m), CoP (n_frames x 3), platform x (m) and time (s)
    at ``fps`` frames per second, interpolated linearly between collocation points."""
    t = np.asarray(sol.times)
    tf = t[0] + np.arange(int(np.floor((t[-1] - t[0]) * fps + 1e-9)) + 1) / fps
    if t[-1] - tf[-1] > 1e-9:  # the last frame shows the end of the window
        tf = np.append(tf, t[-1])
    fig = stick_figure(sol.ocp.model)
    q = np.vstack([np.interp(tf, t, row) for row in sol.q])
    xp = np.interp(tf, t, sol.ocp.platform[0])
    pts = np.stack([np.asarray(fig.points(q[:, k], xp[k])) for k in range(tf.size)])
    cop = centre_of_pressure(sol)
    cop_f = np.stack([np.interp(tf, t, row) for row in cop], axis=1)
    return {"points": pts, "cop": cop_f, "platform_x": xp, "time": tf, "figure": fig}


def _limits(values: np.ndarray, margin: float) -> tuple[float, float]:
    finite = values[np.isfinite(values)]
    return float(finite.min() - margin), float(finite.max() + margin)


def write_animation(sol, path: str | Path, fps: int = FPS) -> Path:
    """Write the case's motion as an animated GIF at ``path``; returns the path."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.patches import Rectangle

    f = frames(sol, fps)
    pts, cop, xp, tf, fig_geo = f["points"], f["cop"], f["platform_x"], f["time"], f["figure"]
    views = [("sagittal view", 0, 1.0)] + ([("frontal view (from the front)", 2, -1.0)] if sol.ocp.model.is_3d else [])
    fig, axes = plt.subplots(1, len(views), figsize=(4.2 * len(views), 4.6), squeeze=False, dpi=DPI)
    artists = []
    y_lo, y_hi = -0.08, float(np.nanmax(pts[:, 1])) + 0.1
    for ax, (title, h, sign) in zip(axes[0], views):
        horiz = sign * pts[:, h]
        lo, hi = _limits(np.concatenate([horiz.ravel(), sign * cop[:, h]]), 0.25)
        ax.set_xlim(lo, hi)
        ax.set_ylim(y_lo, y_hi)
        ax.set_aspect("equal")
        ax.set_title(title, fontsize=9)
        ax.set_xlabel("forward (m)" if h == 0 else "<- subject's right (m) subject's left ->", fontsize=8)
        ax.set_ylabel("up (m)", fontsize=8)
        ax.axhline(-0.04, color="0.3", lw=0.8)  # the laboratory floor under the platform
        ax.plot([0.0], [-0.04], marker="^", color="0.3", ms=6)  # where the platform started
        platform = ax.add_patch(Rectangle((0.0, -0.04), 0.8 if h == 0 else 0.7, 0.04, color="0.55"))
        segs = [ax.plot([], [], color="tab:blue", lw=2.5, solid_capstyle="round")[0] for _ in fig_geo.segments]
        com_drop, = ax.plot([], [], color="tab:red", lw=0.8, ls="--")
        com, = ax.plot([], [], "o", color="tab:red", ms=7, label="centre of mass")
        cop_mark, = ax.plot([], [], "^", color="tab:green", ms=8, label="centre of pressure")
        clock = ax.text(0.02, 0.96, "", transform=ax.transAxes, fontsize=8, va="top")
        artists.append((h, sign, platform, segs, com_drop, com, cop_mark, clock))
    handles, labels = axes[0][0].get_legend_handles_labels()
    fig.legend(handles, labels, loc="lower center", ncol=2, fontsize=7, frameon=False)
    axis = np.asarray(sol.ocp.model.platform_axis, dtype=float)
    moved = 100 * (xp[-1] - xp[0]) * axis + 0.0  # + 0.0: no "-0.0" for an axis it does not move along
    fig.suptitle(f"{sol.problem.case}: the platform moves {moved[0]:+.1f} cm forward"
                 + (f", {moved[2]:+.1f} cm to the right" if sol.ocp.model.is_3d else ""), fontsize=10)
    fig.tight_layout(rect=(0, 0.05, 1, 1))

    def draw(k: int):
        out = []
        for h, sign, platform, segs, com_drop, com, cop_mark, clock in artists:
            p = pts[k]
            centre = sign * axis[h] * xp[k]  # the platform's displacement seen in this view
            platform.set_x(centre - (0.3 if h == 0 else 0.35))
            for line, (a, b) in zip(segs, fig_geo.segments):
                line.set_data([sign * p[h, a], sign * p[h, b]], [p[1, a], p[1, b]])
            c = p[:, fig_geo.com_index]
            com.set_data([sign * c[h]], [c[1]])
            com_drop.set_data([sign * c[h]] * 2, [c[1], 0.0])
            cop_mark.set_data([sign * cop[k, h]], [0.0])
            clock.set_text(f"t = {tf[k]:.2f} s")
            out += [platform, *segs, com_drop, com, cop_mark, clock]
        return out
    path = Path(path)
    _save_gif(fig, draw, len(tf), path, fps)
    plt.close(fig)
    return path


def _save_gif(fig, draw, n_frames: int, path: Path, fps: int) -> None:
    """Render the moving artists over a background drawn once (blitting) and write the frames as a
    looping GIF with Pillow. One adaptive palette, the first frame's, serves every frame: each frame
    draws the same artists in the same colours, and mapping onto a given palette is ~15x cheaper than
    choosing one per frame (which was half the time of writing a case's files)."""
    from PIL import Image

    moving = draw(0)
    for a in moving:
        a.set_animated(True)
    canvas = fig.canvas
    canvas.draw()
    background = canvas.copy_from_bbox(fig.bbox)
    images = []
    for k in range(n_frames):
        canvas.restore_region(background)
        for a in draw(k):
            a.axes.draw_artist(a)
        frame = Image.fromarray(np.asarray(canvas.buffer_rgba())[..., :3].copy())
        if not images:
            palette = frame.convert("P", palette=Image.Palette.ADAPTIVE, colors=64)
        images.append(frame.quantize(palette=palette, dither=Image.Dither.NONE))
    images[0].save(path, save_all=True, append_images=images[1:], duration=round(1000 / fps), loop=0,
                   optimize=False)
