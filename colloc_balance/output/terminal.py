"""What a solved case prints on the terminal (``format_summary``): the solver's outcome, the peaks, the feet, the
mesh loop's verdict and each acceptance verdict with the figure that decided it, from the case's summary.json
dictionary alone (so a finished folder prints the same lines as the solve that wrote it)."""
from __future__ import annotations

import math


def _f(v, spec: str) -> str:
    """Format a number, or 'n/a' where a diverged simulation left none (null in summary.json)."""
    return "n/a" if v is None else format(v, spec)


def _gap_growth_text(g: dict | None) -> str:
    """'; past 0.1 deg at 0.61 s, 1 deg at 0.83 s (the gap grows at ~10 /s)' for a policy replay that leaves."""
    if not g or g.get("past_0.1_deg_s") is None:
        return ""
    text = f"; past 0.1 deg at {g['past_0.1_deg_s']:.3f} s"
    if g.get("past_1_deg_s") is not None:
        text += f", 1 deg at {g['past_1_deg_s']:.3f} s"
    if g.get("growth_rate_1_s") is not None:
        text += f" (the gap grows at ~{g['growth_rate_1_s']:.1f} /s)"
    return text


def _control_lines(summ: dict) -> list[str]:
    c = summ.get("control") or {}
    if c.get("mode") != "delayed_feedback":
        return []
    top = c["largest_gains"][0] if c["largest_gains"] else None
    return [f"control: delayed feedback, tau {1e3 * c['feedback_delay_s']:.0f} ms, {c['n_gain_variables']} gain "
            f"variables ({c['gains']}), {c['nonzero_gains']} gains > 1e-4"
            + (f", largest {top['muscle']} {top['direction']} {top['per_unit']:.3g} {top['unit']}" if top else "")
            + (f"; {len(c['inactive_directions'])} direction(s) never sensed on this trajectory, their gains "
               f"undetermined ({', '.join(c['inactive_directions'])})" if c.get("inactive_directions") else "")
            + "; share of the response by signal: " + ", ".join(f"{k} {100 * v:.0f} %"
                                                               for k, v in c["signal_share"].items())
            + (f"; feedforward effort term {c['feedforward_effort_term']:.4g} (weight {c['feedforward_weight']:g})"
               if c.get("feedforward") == "free" else "")
            + (f"; price of the gains {c['gain_price_term']:.4g} (weight {c['gain_weight']:g} per squared gain)"
               if c.get("gain_weight") else "")] + _standing_stability_lines(c.get("standing_stability")) \
        + _frozen_loop_lines(c.get("frozen_loop"))


def _frozen_loop_lines(fl: dict | None) -> list[str]:
    if not fl:
        return []
    return [f"    the loop frozen along the response (linearised, delayed, every {fl['every_s']:g} s): rightmost root "
            f"{fl['largest_root_1_s']:+.2f} /s at {fl['largest_root_time_s']:.2f} s, {fl['end_root_1_s']:+.2f} /s at the "
            f"end; right of 0 in {100 * fl['unstable_fraction']:.0f} % of the samples, adding up to a growth of "
            f"{fl['unstable_growth']:.2f} (x{math.exp(min(fl['unstable_growth'], 700.0)):.3g})"]


def _standing_stability_lines(st: dict | None) -> list[str]:
    if not st or st["growth_rate_1_s"] <= 0:
        return []
    tau, pd, pda = (1e3 * st[k] for k in ("feedback_delay_s", "pd_critical_delay_s", "pda_critical_delay_s"))
    verdict = ("beyond both: no law of these signals can be expected to hold quiet standing" if st["delay_beyond_pda_limit"]
               else "beyond the PD limit, within the PDA limit by {:.0f} ms, before any activation or tendon lag".format(pda - tau)
               if st["delay_beyond_pd_limit"] else "within both")
    floor = st.get("standing_min_activation")
    cocontraction = f" (co-contracting: every activation >= {floor:.2f})" if floor is not None else ""
    lines = [f"    quiet standing{cocontraction} unstable at {st['growth_rate_1_s']:.1f} /s: a delayed PD law holds such a mode only below "
             f"{pd:.0f} ms, PDA below {pda:.0f} ms (idealised); this law's delay {tau:.0f} ms is {verdict}"]
    modes = st.get("unstable_modes") or []
    if modes:
        seen = [f"{m['growth_rate_1_s']:.1f} /s ({m['largest_coordinate']}): {max(m['sensed_scales_per_deg'].values()):.3f}"
                for m in modes]
        lines.append("    how much the sensed signals see of each unstable mode (signal scales per deg, largest signal): "
                     + "; ".join(seen))
    cl = st.get("closed_loop")
    if cl:
        lines.append(f"    the optimised law at quiet standing (linearised, delayed): rightmost root {cl['abscissa_1_s']:+.2f} /s, "
                     + ("it holds standing" if cl["holds_standing"] else "it does not hold standing")
                     + ("" if cl["law_slope_at_standing"] == "signed gains" else " (the ramp law is flat there)"))
    return lines


def _decided(d: dict) -> str:
    """'ACCEPTED'/'REJECTED' with the figure that decided it (the worst failure, or the closest call)."""
    fig = d["decided_by"]
    word = "ACCEPTED" if d["accepted"] else "REJECTED"
    rel = "<=" if d["accepted"] else ">"
    return f"{word} by {fig['figure']} {_f(fig['value'], '.4g')} {rel} {fig['limit']:.4g}"


def _cop_line(summ: dict) -> str:
    cop = summ["cop"]
    if "per_foot" not in cop:
        return (f"CoP {cop['min_m'] * 100:.1f} .. {cop['max_m'] * 100:.1f} cm (heel {cop['heel_m'] * 100:.1f}, "
                f"toe {cop['toe_m'] * 100:.1f})")
    parts = [f"{b}: CoP {d['cop_u_min_m'] * 100:.1f} .. {d['cop_u_max_m'] * 100:.1f} cm along the sole "
             f"({d['heel_m'] * 100:.0f} .. {d['toe_m'] * 100:.1f}), {d['cop_v_min_m'] * 100:+.1f} .. "
             f"{d['cop_v_max_m'] * 100:+.1f} cm across ({d['sole_v_min_m'] * 100:+.1f} .. {d['sole_v_max_m'] * 100:+.1f}),"
             f" Fy {d['fy_min_N']:.0f} .. {d['fy_max_N']:.0f} N"
             + (f" (unloaded, < 1 % of body weight, at {d['unloaded_points']} points)" if d["unloaded_points"] else "")
             for b, d in cop["per_foot"].items()]
    return "\n  ".join(parts)


def _peaks_3d_line(summ: dict) -> str:
    p = summ.get("peaks_3d")
    if not p:
        return ""
    legs = ", ".join(f"{c} {p[f'{c}_r_deg']:.1f}/{p[f'{c}_l_deg']:.1f}" for c in
                     ("hip_flexion", "hip_adduction", "hip_rotation", "knee_flexion", "ankle_dorsiflexion",
                      "subtalar_angle") if f"{c}_r_deg" in p)
    return (f"\n3D (direction {summ['direction_deg']:g} deg, legs {summ['legs']}): right/left peaks (deg) {legs}; "
            f"HAT lean {p['hat_pitch_deg']:.2f}, roll {p['hat_roll_deg']:.2f} deg; CoM lateral "
            f"{p['com_lateral_cm']:.2f} cm; feet constraint residual <= {p['constraint_residual_max']:.1e}")


def _mesh_lines(summ: dict) -> list[str]:
    """The mesh-convergence verdict and the estimated remaining error of the objective and the peaks."""
    m = summ["mesh"]
    conv = m.get("convergence")
    if conv is None:
        if m.get("given_nodes"):
            return [f"mesh: {m['intervals']} given intervals (a walk's: the converged mesh of its first point), "
                    "not re-checked for this point"]
        return [f"mesh: {m['intervals']} intervals, no convergence check (mesh.convergence off): the figures are "
                "this mesh's"]
    sizes = " -> ".join(str(r["intervals"]) for r in m["history"])
    verdict = "CONVERGED" if conv["converged"] else f"NOT CONVERGED ({conv['reason']})"
    rem = conv["remaining_error"]

    def r(k, unit, scale=1.0, fmt=".3f"):
        return "?" if rem.get(k) is None else f"{scale * rem[k]:{fmt}}{unit}"
    obj = summ["solver"]["objective"]
    resumed = "" if conv.get("resumed_after_mesh") is None else \
        f"; resumed after mesh {conv['resumed_after_mesh'] + 1}, times summed over both runs"
    return [f"mesh convergence: {verdict} over {sizes} intervals (shortest {1e3 * m['min_interval_s']:.2f} ms"
            f"{resumed})",
            f"    estimated remaining error: objective {r('objective', ' %', 100 / max(abs(obj), 1e-12), '.2f')}, "
            f"CoM {r('com_cm', ' cm')}, trunk {r('trunk_deg', ' deg')}, hip {r('hip_flexion_deg', ' deg')}, "
            f"knee {r('knee_flexion_deg', ' deg')}, ankle {r('ankle_dorsiflexion_deg', '')}/"
            f"{r('ankle_plantarflexion_deg', ' deg')}"]


def format_summary(summ: dict) -> str:
    """One screen for the terminal."""
    s, p, a = summ["solver"], summ["peaks"], summ["acceptance"]
    c, f, o = a["collocation"], a["forward"], a["open_loop"]
    ft = summ["feet"]

    def end_state(d):
        return (f"x {_f(d['com_cm'], '+.3f')} cm, v {_f(d['com_vel_cm_s'], '+.3f')} cm/s, "
                f"trunk {_f(d['trunk_deg'], '+.3f')} deg, joint speeds <= {_f(d['max_joint_speed_deg_s'], '.3f')} deg/s")

    leave = o["leaves_optimum_at_s"]
    lines = [
        f"case {summ['case']}  weights k_x={summ['weights']['k_x']:g} k_theta={summ['weights']['k_theta']:g} "
        f"k_mu={summ['weights']['k_mu']:g}",
        f"solver: {s['status']} ({'success' if s['success'] else 'FAILED'}), {s['iterations']} iterations, "
        f"{s['wall_time_s']:.1f} s, objective {s['objective']:.4g}",
        "  terms: " + ", ".join(f"{k} {v:.4g}" for k, v in s["terms"].items()),
        f"peaks: CoM {p['com_cm']:.2f} cm, trunk {p['trunk_deg']:.2f} deg, hip {p['hip_flexion_deg']:.2f} deg, "
        f"knee {p['knee_flexion_deg']:.2f} deg, ankle +{p['ankle_dorsiflexion_deg']:.2f}/"
        f"-{p['ankle_plantarflexion_deg']:.2f} deg" + _peaks_3d_line(summ),
        f"effort ({summ['effort']['measure']}): mean {summ['effort']['mean_effort_measure']:.4f}, mean sum a^2 "
        f"{summ['effort']['mean_sum_sq_activation']:.4f};  " + _cop_line(summ),
        f"feet: vertical reaction {ft['fy_min_N']:.0f} .. {ft['fy_max_N']:.0f} N (body weight {ft['body_weight_N']:.0f} N),"
        f" largest |Fx|/Fy {_f(ft['max_friction_ratio'], '.3f')}",
        *_mesh_lines(summ),
        f"collocation ({summ['mesh']['intervals']} intervals): {_decided(c)}",
        f"    end: {end_state(c)}",
        f"forward ({'policy replay' if f.get('replay') == 'policy' else 'stabilised replay'}): {_decided(f)}",
        f"    end: {end_state(f)}",
        (f"    largest joint gap {_f(f['max_joint_gap_deg'], '.3f')} deg (the law alone, no controller added)"
         + _gap_growth_text(f.get("gap_growth"))
         if f.get("replay") == "policy" else
         f"    largest joint gap {_f(f['max_joint_gap_deg'], '.3f')} deg; feedback correction largest "
         f"{_f(f['max_feedback_correction'], '.4f')} ({f['max_feedback_correction_muscle']} at "
         f"{f['max_feedback_correction_time_s']:.3f} s), median {_f(f['median_feedback_correction'], '.2e')}")
        + ("" if f["completed"] else f"; {f['message']}"),
        *_control_lines(summ),
        "open-loop replay (reported): " + (f"leaves the optimum by > 1 deg at {leave:.3f} s" if leave is not None
                                             else "stays within 1 deg of the optimum")
        + f"; unstable mode up to {_f(o['growth_rate_1_s'], '.1f')} /s (mean growth {_f(o['mean_growth_rate_1_s'], '.1f')} /s)",
        f"per-interval check (reported): largest joint error {_f(a['per_interval']['max_joint_error_deg'], '.2e')} deg"
        + (f" ({a['per_interval']['failed_intervals']} interval(s) could not be integrated)"
           if a["per_interval"].get("failed_intervals") else "")
        + (f"; under the law itself {_f(a['per_interval']['law_max_joint_error_deg'], '.2e')} deg (interval from "
           f"{a['per_interval']['law_max_joint_error_interval_start_s']:.3f} s; median "
           f"{_f(a['per_interval']['law_median_joint_error_deg'], '.2e')})"
           if "law_max_joint_error_deg" in a["per_interval"] else ""),
    ]
    return "\n".join(lines)
