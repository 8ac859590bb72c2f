"""Fingerprint of the transcribed NLPs: bounds, initial guess and every NLP function evaluated at
fixed points, hashed, for several problem variants. Two runs print the same hashes when the code
builds bit-identical NLPs (the check that a reorganisation of the code changed no behaviour).

    python benchmarks/nlp_fingerprint.py [--json out.json]
"""
from __future__ import annotations

import argparse
import hashlib
import json
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]

#: (problem file, overrides): the schemes, parameterisations, tendon models, a refined mesh, 3D (its symmetric
#: half), the free-constant delay and a delayed feedback law.
VARIANTS = [
    ("problems/set2_cond4.yaml", {"mesh.intervals": 20, "mesh.convergence.enabled": False}),
    ("problems/set1_trunk.yaml", {"mesh.intervals": 16, "mesh.convergence.enabled": False, "mesh.scheme": "trapezoidal"}),
    ("problems/set3_high_cond7.yaml", {"mesh.intervals": 12, "mesh.convergence.enabled": False, "muscle.tendon": "rigid"}),
    ("problems/set1_com.yaml", {"mesh.intervals": 12, "mesh.convergence.enabled": False,
                                "excitation.parameterisation": "spline"}),
    ("problems/3d/set1_trunk.yaml", {"mesh.intervals": 8}),
    ("problems/set2_cond4.yaml", {"mesh.intervals": 12, "mesh.convergence.enabled": False,
                                  "delay.excitation": "free_constant", "excitation.parameterisation": "mesh"}),
    ("problems/feedback/set3_high_cond7.yaml", {"mesh.intervals": 10, "mesh.convergence.enabled": False}),
]


def _imports():
    from colloc_balance.problem.problem_file import load_problem
    from colloc_balance.transcription.ocp import build_ocp

    return load_problem, build_ocp


def _digest(*arrays) -> str:
    h = hashlib.sha256()
    for a in arrays:
        a = np.asarray(a, dtype=float)
        h.update(str(a.shape).encode())
        h.update(np.ascontiguousarray(a).tobytes())
    return h.hexdigest()[:16]


def fingerprint(path: str, overrides: dict) -> dict:
    """Hashes of one variant's NLP: bounds, guess, f, g, grad f, jac g and the Lagrangian's Hessian."""
    import casadi as ca

    load_problem, build_ocp = _imports()
    try:
        problem = load_problem(ROOT / path, overrides)
    except Exception as exc:  # a key this version does not know: report, do not fail the others
        return {"error": str(exc)}
    ocp = build_ocp(problem)
    out = {"n_w": int(ocp.lbw.size), "n_g": int(ocp.lbg.size),
           "bounds": _digest(ocp.lbw, ocp.ubw, ocp.lbg, ocp.ubg), "w0": _digest(ocp.w0)}
    rng = np.random.default_rng(0)
    f = ca.Function("f", [ocp.nlp["x"], ocp.nlp["p"]], [ocp.nlp["f"], ocp.nlp["g"]])
    d = ocp.derivatives
    for k in range(2):
        x = ocp.w0 * (1 + 0.01 * k * rng.standard_normal(ocp.w0.size))
        pv = np.asarray(ocp.parameters(problem), dtype=float)
        fv, gv = f(x, pv)
        out[f"f_g_{k}"] = _digest(fv, gv)
        if d is not None:
            lam = rng.standard_normal(ocp.lbg.size)
            out[f"grad_{k}"] = _digest(*[v.full() for v in d.grad_f(x, pv)])
            jac = d.jac_g(x, pv)
            out[f"jac_{k}"] = _digest(jac[0].full(), ca.DM(jac[1]).nonzeros())
            out[f"hess_{k}"] = _digest(ca.DM(d.hess_lag(x, pv, 1.0, lam)).nonzeros())
    outs = ocp.outputs(ocp.w0, ocp.parameters(problem))
    out["outputs"] = _digest(*[np.asarray(ca.DM(o).full()).ravel() for o in outs])
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--json", help="write the fingerprints to this JSON file")
    args = ap.parse_args()
    result = {f"{path} {json.dumps(ov, sort_keys=True)}": fingerprint(path, ov) for path, ov in VARIANTS}
    for name, fp in result.items():
        print(name)
        for k, v in fp.items():
            print(f"    {k:10s} {v}")
    if args.json:
        Path(args.json).write_text(json.dumps(result, indent=1))


if __name__ == "__main__":
    main()
