"""A family of platform profiles solved with one shared feedback law (``perturbations:`` in a problem file).

Each profile is its own transcription (``build_ocp`` of ``Problem.profile(i)``), with its own
trajectory, and all of them share one block of gain variables. The family's NLP stacks them:

    W = [ v_1 ; ... ; v_P ; k ],   w_i = [ v_i ; k ] = S_i W,
    f(W) = sum_i f_i(S_i W),   g(W) = [ g_1(S_1 W) ; ... ; g_P(S_P W) ],

with the exact derivatives of each profile composed through the constant selections S_i
(grad f = sum S_i^T grad f_i, jac g = [J_i S_i], hess L = sum S_i^T H_i S_i, upper triangles kept
because every S_i keeps the order of the variables). The costs are summed with equal weights.
"""
from __future__ import annotations

import time

import casadi as ca
import numpy as np

from colloc_balance.problem.problem import Problem
from colloc_balance.solver.ipopt import Solution, ipopt_options, make_solution, _interruptible
from colloc_balance.transcription.ocp import OCP, build_ocp


def _selection(n_own: int, offset: int, n_total: int, n_gains: int) -> ca.DM:
    """S_i: w_i = [v_i ; k] from W (v_i at ``offset``, k the last ``n_gains``)."""
    rows = list(range(n_own + n_gains))
    cols = list(range(offset, offset + n_own)) + list(range(n_total - n_gains, n_total))
    return ca.DM(ca.Sparsity.triplet(n_own + n_gains, n_total, rows, cols), 1.0)


class FamilySolver:
    """Ipopt on the stacked NLP of several profiles' OCPs that share their gain variables."""

    def __init__(self, ocps: list[OCP], print_level: int | None = None, warm: bool = False,
                 mu_init: float | None = None):
        if any(o.layout.n_gains == 0 for o in ocps) or len({o.layout.n_gains for o in ocps}) != 1:
            raise ValueError("a family needs the same feedback law (gain variables) in every profile")
        self.ocps = ocps
        self.n_gains = ocps[0].layout.n_gains
        own = [o.layout.size - self.n_gains for o in ocps]
        self.offsets = np.cumsum([0] + own)
        n = int(self.offsets[-1] + self.n_gains)
        self.sel = [_selection(m, int(o), n, self.n_gains) for m, o in zip(own, self.offsets[:-1])]
        self.g_offsets = np.cumsum([0] + [len(o.lbg) for o in ocps])
        W, p = ca.MX.sym("W", n), ca.MX.sym("p", ocps[0].nlp["p"].numel())
        lf, lg = ca.MX.sym("lam_f"), ca.MX.sym("lam_g", int(self.g_offsets[-1]))
        fs, gs, grads, jacs, hess = [], [], [], [], []
        for i, (o, S) in enumerate(zip(ocps, self.sel)):
            w_i = ca.mtimes(S, W)
            d = o.derivatives
            if d is None:
                raise ValueError(f"{o.problem.file}: a family needs solver.derivatives: structured")
            f_i, gr = d.grad_f(w_i, p)
            g_i, J = d.jac_g(w_i, p)
            H = d.hess_lag(w_i, p, lf, lg[int(self.g_offsets[i]):int(self.g_offsets[i + 1])])
            fs.append(f_i), gs.append(g_i), grads.append(ca.mtimes(S.T, gr)), jacs.append(ca.mtimes(J, S))
            hess.append(ca.mtimes([S.T, H, S]))
        f, g = sum(fs), ca.vertcat(*gs)
        opts = ipopt_options(ocps[0], warm, print_level, mu_init)
        opts.update({"grad_f": ca.Function("fam_grad_f", [W, p], [f, ca.densify(sum(grads))], ["x", "p"],
                                           ["f", "grad_f_x"]),
                     "jac_g": ca.Function("fam_jac_g", [W, p], [ca.densify(g), ca.vertcat(*jacs)], ["x", "p"],
                                          ["g", "jac_g_x"]),
                     "hess_lag": ca.Function("fam_hess_l", [W, p, lf, lg], [ca.triu(sum(hess))],
                                             ["x", "p", "lam_f", "lam_g"], ["triu_hess_gamma_x_x"])})
        self.warm = warm
        self._solver = ca.nlpsol("family", "ipopt", {"x": W, "p": p, "f": f, "g": g}, opts)
        self.lbw = self.stack([o.lbw for o in ocps])
        self.ubw = self.stack([o.ubw for o in ocps])
        self.w0 = self.stack([o.w0 for o in ocps])

    def stack(self, vectors: list[np.ndarray]) -> np.ndarray:
        """W from per-profile vectors (the gains of the first)."""
        own = [np.asarray(v)[:len(v) - self.n_gains] for v in vectors]
        return np.concatenate(own + [np.asarray(vectors[0])[len(vectors[0]) - self.n_gains:]])

    def split(self, W: np.ndarray) -> list[np.ndarray]:
        return [np.asarray(S @ W).ravel() for S in self.sel]

    def solve(self, problems: list[Problem], guesses: list | None = None,
              starts: list[np.ndarray] | None = None) -> list[Solution]:
        """One Solution per profile (same status, iterations and time: one solve). ``guesses``: a Solution per
        profile (warm: with its multipliers); ``starts``: a start vector per profile (primal only, their
        gains equal)."""
        lbg = np.concatenate([o.lbg for o in self.ocps])
        ubg = np.concatenate([o.ubg for o in self.ocps])
        args = dict(x0=self.w0, p=self.ocps[0].parameters(problems[0]), lbx=self.lbw, ubx=self.ubw, lbg=lbg, ubg=ubg)
        if starts is not None:
            args["x0"] = self.stack(starts)
        if guesses is not None:
            args["x0"] = self.stack([g.w for g in guesses])
            if self.warm:
                args["lam_g0"] = np.concatenate([g.lam_g for g in guesses])
                args["lam_x0"] = self.stack([g.lam_x for g in guesses])
        t = time.perf_counter()
        res = _interruptible(self._solver, args)
        wall = time.perf_counter() - t
        stats = self._solver.stats()
        W, LX = np.array(res["x"]).ravel(), np.array(res["lam_x"]).ravel()
        LG = np.array(res["lam_g"]).ravel()
        out = []
        for i, (o, pr, w_i, lx_i) in enumerate(zip(self.ocps, problems, self.split(W), self.split(LX))):
            lg_i = LG[int(self.g_offsets[i]):int(self.g_offsets[i + 1])]
            f_i = float(o.derivatives.grad_f(w_i, o.parameters(pr))[0])
            out.append(make_solution(o, pr, {"x": w_i, "lam_g": lg_i, "lam_x": lx_i, "f": f_i}, stats, wall))
        return out


def member_starts(ocps: list[OCP], problems: list[Problem], members: list[dict], log=print
                  ) -> tuple[list[np.ndarray], list[dict]]:
    """A start vector per profile from that profile's own optimum, solved alone (``members``: per profile, in
    order, {"folder", "summary" (its summary.json), "w", "lam_g", "lam_x", "nodes_s"}): its trajectory as it is,
    and one set of gains for all, fitted to every member's optimum at once by non-negative least squares (as
    ``open_loop_fit`` fits them to open-loop optima). ``studies.family.member_folders`` checks that each is its
    profile's problem; raises ValueError naming a folder solved on another mesh."""
    from colloc_balance.solver.feedback_start import open_loop_fit_data, shared_fitted_gains
    from colloc_balance.solver.ipopt import solution_from_vectors

    if len(members) != len(problems):
        raise ValueError(f"{problems[0].file}: {len(members)} case folders for a family of {len(problems)} profiles: "
                         "give one folder (its law starts every profile) or one per profile, in the file's order")
    sols = []
    for o, p, m in zip(ocps, problems, members):
        nodes = m.get("nodes_s")
        if (nodes is not None and not np.array_equal(np.asarray(nodes), o.nodes)) or len(m["w"]) != o.layout.size:
            raise ValueError(f"{m['folder']}: solved on another mesh than the family's ({len(o.nodes) - 1} intervals): "
                             "give a case of the profile solved with the mesh loop off")
        sols.append(solution_from_vectors(o, p, m["w"], m["lam_g"], m["lam_x"]))
    law, lay = ocps[0].feedback, ocps[0].layout
    data = [open_loop_fit_data(s) for s in sols]
    gains = shared_fitted_gains(law, data)
    vectors, records = [], []
    for o, p, m, s, (sig, e_nodes) in zip(ocps, problems, members, sols, data):
        w = np.array(s.w, float)
        w[lay.size - lay.n_gains:] = gains
        off = float(np.max(np.abs(law.excitation(gains, sig) - e_nodes)))
        log(f"family start: {p.case} from its own optimum in {m['folder']} (objective alone {s.objective:.6g}); "
            f"the shared law misses its excitations by up to {off:.3f}")
        vectors.append(np.clip(w, o.lbw, o.ubw))
        records.append({"from": f"this profile's own optimum solved alone ({m['folder']}), one set of gains fitted to "
                                "every profile's optimum by non-negative least squares", "folder": str(m["folder"]),
                        "objective_alone": s.objective, "shared_law_max_excitation_miss": off})
    return vectors, records


def family_starts(ocps: list[OCP], problems: list[Problem], log=print,
                  law_gains: np.ndarray | None = None, members: list[dict] | None = None
                  ) -> tuple[list[np.ndarray], list[dict], float]:
    """A start vector per profile as ``control.start`` asks (``ipopt.feedback_start``), with one set of gains
    for all: ``open_loop_fit`` fits them to every profile's open-loop optimum at once; ``standing_law`` starts
    every profile on its own replay of the standing law (optimised gains 0); ``standing`` is the default guess.
    Given ``law_gains`` (a finished case's law), every profile starts on its own replay of that law instead;
    given ``members`` (every profile's own optimum, ``member_starts``), on those.
    Returns (vectors, records, the wall time of making them all, s)."""
    from colloc_balance.solver.ipopt import feedback_start, open_loop_optimum, open_loop_start_record

    control = problems[0].control
    if members is not None:
        t = time.perf_counter()
        vectors, records = member_starts(ocps, problems, members, log)
        return vectors, records, time.perf_counter() - t
    if law_gains is not None:
        from colloc_balance.solver.feedback_start import start_from_law

        t = time.perf_counter()
        pairs = [start_from_law(o, law_gains) for o in ocps]
        for p, (_, r) in zip(problems, pairs):
            log(f"family start: {p.case} on its replay of the given law (largest joint excursion "
                f"{r['largest_joint_excursion_deg']:.2f} deg)")
        return [v for v, _ in pairs], [r for _, r in pairs], time.perf_counter() - t
    if control.start != "open_loop_fit":
        pairs = [feedback_start(o, p) for o, p in zip(ocps, problems)]
        return [v for v, _ in pairs], [r for _, r in pairs], sum(r.get("wall_time_s", 0.0) for _, r in pairs)
    from colloc_balance.solver.feedback_start import open_loop_fit_data, shared_fitted_gains, start_from_open_loop

    t = time.perf_counter()
    opens = []
    for p in problems:
        opens.append(open_loop_optimum(p))
        log(f"family start: {p.case} open loop {opens[-1].status}, objective {opens[-1].objective:.6g}")
    gains = shared_fitted_gains(ocps[0].feedback, [open_loop_fit_data(ol) for ol in opens])
    wall = time.perf_counter() - t
    vectors = [start_from_open_loop(o, ol, gains) for o, ol in zip(ocps, opens)]
    how = "open-loop optimum of every profile on the same mesh, one set of gains fitted to all of them by non-negative " \
          "least squares"
    records = [{**open_loop_start_record(ol, how), "wall_time_s": wall} for ol in opens]
    return vectors, records, wall


def solve_family(problem: Problem, print_level: int | None = None, log=print,
                 law_gains: np.ndarray | None = None, members: list[dict] | None = None) -> list[Solution]:
    """Every profile of ``problem``'s family on the problem's mesh, one shared law (see the module docstring),
    started as ``control.start`` asks, on the replays of ``law_gains`` or on every profile's own optimum
    (``members``; ``family_starts``)."""
    problems = [problem.profile(i) for i in range(len(problem.family))]
    t = time.perf_counter()
    ocps = [build_ocp(p) for p in problems]
    log(f"family {problem.case}: {len(ocps)} profiles, {sum(o.layout.size for o in ocps)} variables "
        f"({ocps[0].layout.n_gains} shared gains), built in {time.perf_counter() - t:.1f} s")
    starts, records, start_s = family_starts(ocps, problems, log, law_gains, members)
    sols = FamilySolver(ocps, print_level=print_level).solve(problems, starts=starts)
    for s, r in zip(sols, records):
        s.start = r
        s.wall_time_s += start_s
    log(f"family {problem.case}: {sols[0].status}, {sols[0].iterations} iterations, {sols[0].wall_time_s:.1f} s, "
        f"objective {sum(s.objective for s in sols):.6g} (" + ", ".join(f"{p.case} {s.objective:.6g}"
                                                                     for p, s in zip(problems, sols)) + ")")
    return sols
