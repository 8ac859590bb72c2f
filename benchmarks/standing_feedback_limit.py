"""Can any linear delayed law of the sensed signals hold quiet standing? Per standing co-contraction level
(``delay.standing_min_activation``): the growth rate of quiet standing, how much the law's signals see of
its fastest mode, and the lowest rightmost root of the loop y' = A y + B K C y(t - tau) found over the signed
gains K (one per muscle and signal, |K| <= max_gain), by minimising the smoothed spectral abscissa
(Vanbiervliet, Vandereycken, Michiels, Vandewalle & Diehl, SIAM J Control Optim 48:2009): for a shift s above
the rightmost root, J(K; s) = trace(P) with (M - s I) P + P (M - s I)^T = -I, M the pseudo-spectral generator of
the delayed loop (formulation section 12). J is smooth where it is finite (the spectral abscissa is not), so a
quasi-Newton method can follow it; s is lowered to just above the current root after each round.

This is a search, not a proof: a root above 0 says only that none was found. The roots are re-checked on 24
Chebyshev nodes. Minutes per level (one Lyapunov pair of size 7 x 98 per evaluation on 6 nodes).

    python benchmarks/standing_feedback_limit.py [--problem problems/feedback/set1_trunk.yaml]
        [--floors 0.01,0.1,0.2] [--delay-s 0.1] [--rounds 20] [--nodes 6]
"""
from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from colloc_balance.problem.problem_file import load_problem
from colloc_balance.transcription.ocp import build_ocp
from colloc_balance.verify.policy import unstable_modes_seen
from colloc_balance.solver.standing_law import find_standing_law


JOINT_SIGNALS = ("joint_angles", "joint_velocities")


def search(problem_file: Path, floor: float, delay_s: float, rounds: int, nodes: int,
           joint_signals: bool = False, save: Path | None = None) -> dict:
    """``colloc-balance stabilise``'s search (``solver.standing_law``) at one co-contraction floor."""
    # a floor equal to the lower activation bound is the plain quiet standing
    over = {"mesh.convergence.enabled": False, "control.rectification": "none", "control.feedback_delay_s": delay_s,
            "delay.standing_min_activation": floor, "control.standing_law": None, "control.start": "open_loop_fit",
            "control.gain_signals": None}
    # the problem's signals without the joints (the shipped cases sense them for their standing law), and with
    # every joint angle and angular velocity for --joint-signals
    signals = [s for s in load_problem(problem_file, over).control.signals if s not in JOINT_SIGNALS]
    over["control.signals"] = signals + (list(JOINT_SIGNALS) if joint_signals else [])
    problem = load_problem(problem_file, over)
    modes = unstable_modes_seen(build_ocp(problem.with_intervals(4)))
    law = find_standing_law(problem, rounds=rounds, nodes=nodes, log=lambda line: print("    " + line, flush=True))
    if save is not None:
        law.save(save)
        print(f"    gains written to {save}", flush=True)
    return {"floor": floor, "growth_rate_1_s": modes[0]["growth_rate_1_s"] if modes else 0.0, "modes": modes,
            "best_root_1_s": law.rightmost_root_1_s, "largest_gain": float(np.max(np.abs(law.gains))),
            "time_s": law.time_s}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--problem", type=Path, default=Path("problems/feedback/set1_trunk.yaml"))
    ap.add_argument("--floors", default="0.01,0.1,0.2",
                    help="standing co-contraction levels (the first, 0.01, is the lower activation bound)")
    ap.add_argument("--delay-s", type=float, default=0.1, help="the law's delay (s)")
    ap.add_argument("--rounds", type=int, default=20, help="shift reductions, 20 quasi-Newton steps each")
    ap.add_argument("--nodes", type=int, default=6, help="Chebyshev nodes of the search (checked on 24)")
    ap.add_argument("--joint-signals", action="store_true",
                    help="the law also senses every joint angle and angular velocity (control.signals joint_angles, "
                         "joint_velocities; scales 5 deg, 50 deg/s)")
    ap.add_argument("--save", type=Path, default=None,
                    help="write the best gains of each floor to SAVE_<floor>.npz (n_e x signals, per signal scale)")
    args = ap.parse_args()
    rows = []
    for f in (float(x) for x in args.floors.split(",")):
        print(f"standing_min_activation {f}:", flush=True)
        save = None if args.save is None else args.save.with_name(f"{args.save.stem}_{f:g}.npz")
        rows.append(search(args.problem, f, args.delay_s, args.rounds, args.nodes, args.joint_signals, save))
    sensed = "the problem's signals without the joints" + (", with every joint angle and velocity" if args.joint_signals else "")
    print(f"\n{args.problem.name}, {sensed}, delay {1e3 * args.delay_s:.0f} ms, {args.rounds} rounds on {args.nodes} nodes\n")
    print("| standing_min_activation | growth rate 1/s | fastest mode | seen (scales per deg) | best rightmost root "
          "1/s (24 nodes) | largest gain | time s |")
    print("|---|---|---|---|---|---|---|")
    for r in rows:
        m = r["modes"][0] if r["modes"] else None
        seen = f"{max(m['sensed_scales_per_deg'].values()):.3f}" if m else "-"
        print(f"| {r['floor']} | {r['growth_rate_1_s']:.2f} | {m['largest_coordinate'] if m else '-'} | {seen} | "
              f"{r['best_root_1_s']:+.3f} | {r['largest_gain']:.3f} | {r['time_s']:.0f} |")


if __name__ == "__main__":
    main()
