"""Web pages to look at results, offline (no script, no external file: open ``index.html`` in any
browser). A case folder's page: the verdicts in words, the animation, the figures, the peak table,
the mesh convergence, the starts and a link to every file. A study folder's page (sweep, sensitivity,
population, report): every case with its verdicts and peaks, linked to its page, the study's figures
and files."""
from __future__ import annotations

import html
import json
import os
from pathlib import Path
from colloc_balance.transcription.outcomes import PEAK_KEYS

PAGE = "index.html"

_STYLE = """body{font-family:system-ui,sans-serif;max-width:70em;margin:1.5em auto;padding:0 1em;color:#222}
h1{font-size:1.5em}h2{font-size:1.15em;margin-top:1.6em;border-bottom:1px solid #ccc}
table{border-collapse:collapse;font-size:0.9em}td,th{border:1px solid #bbb;padding:0.25em 0.6em;text-align:right}
th{background:#f0f0f0}td.l,th.l{text-align:left}.ok{color:#176b2c;font-weight:bold}.bad{color:#a31515;font-weight:bold}
img{max-width:100%;border:1px solid #ddd;margin:0.4em 0}.small{color:#666;font-size:0.85em}"""

#: (summary key, column title) of the peaks every case reports
PEAKS = list(zip(PEAK_KEYS, ("CoM (cm)", "trunk (deg)", "hip (deg)", "knee (deg)", "ankle dorsi (deg)",
                            "ankle plantar (deg)")))

#: what each acceptance figure means, for the verdicts in words
_FIGURES = {"com_cm": ("the CoM's end position relative to the feet", "cm"),
            "com_vel_cm_s": ("the CoM's end velocity", "cm/s"),
            "trunk_deg": ("the trunk's end angle from upright standing", "deg"),
            "max_joint_speed_deg_s": ("the largest joint speed at the end", "deg/s"),
            "max_joint_gap_deg": ("the largest gap between the replay and the optimum", "deg"),
            "max_feedback_correction": ("the largest feedback correction of an excitation", "")}


def _e(text) -> str:
    return html.escape(str(text), quote=True)


def _num(v, fmt: str = ".2f") -> str:
    return "–" if v is None else f"{v:{fmt}}"


def _page(title: str, body: list[str]) -> str:
    return ("<!DOCTYPE html>\n<html lang=\"en\"><head><meta charset=\"utf-8\">"
            f"<title>{_e(title)}</title><style>{_STYLE}</style></head><body>\n" + "\n".join(body)
            + "\n</body></html>\n")


def accepted_by_both(summ: dict) -> bool:
    """A case both verdicts accept (collocation and the forward re-check)."""
    a = summ["acceptance"]
    return bool(a["collocation"]["accepted"] and a["forward"]["accepted"])


def _mark(accepted: bool) -> str:
    return '<span class="ok">accepted</span>' if accepted else '<span class="bad">REJECTED</span>'


def verdict_words(name: str, d: dict) -> str:
    """One verdict (collocation or forward) in a sentence: which figure decided it, against what limit."""
    fig = d.get("decided_by") or {}
    what, unit = _FIGURES.get(fig.get("figure"), (fig.get("figure", "?"), ""))
    value, limit = fig.get("value"), fig.get("limit")
    if d["accepted"]:
        why = f"every criterion holds; the closest call is {what}, {_num(value, '.4g')} {unit} within its limit {_num(limit, '.4g')} {unit}"
    else:
        failed = ", ".join(_FIGURES.get(f, (f, ""))[0] for f in d.get("failed", []))
        why = (f"{what} is {_num(value, '.4g')} {unit}, beyond its limit {_num(limit, '.4g')} {unit}"
               + (f" (failed: {failed})" if failed else ""))
    return f"<p><b>{_e(name)}</b>: {_mark(d['accepted'])}: {_e(why)}.</p>"


def _peaks_table(p: dict) -> str:
    head = "".join(f"<th>{_e(t)}</th>" for _, t in PEAKS)
    row = "".join(f"<td>{_num(p.get(k))}</td>" for k, _ in PEAKS)
    return f"<table><tr>{head}</tr><tr>{row}</tr></table>"


def _mesh_section(summ: dict) -> list[str]:
    m = summ["mesh"]
    conv = m.get("convergence")
    lines = [f"<p>{m['intervals']} intervals ({_e(m['scheme'])}), shortest {1e3 * m['min_interval_s']:.2f} ms, "
             f"longest {1e3 * m['max_interval_s']:.1f} ms.</p>"]
    if conv is None:
        lines.append("<p>Mesh convergence was not checked: the figures are this mesh's.</p>")
        return lines
    word = '<span class="ok">converged</span>' if conv["converged"] else \
        f'<span class="bad">NOT converged</span> ({_e(conv["reason"])})'
    lines.append(f"<p>Mesh convergence: {word}.</p>")
    if conv.get("resumed_after_mesh") is not None:
        lines.append(f"<p>Resumed from its checkpoint after mesh {conv['resumed_after_mesh'] + 1} (an interrupted "
                     "run): the times are summed over both runs.</p>")
    rows = ["<table><tr><th>mesh</th><th>intervals</th><th>objective</th>"
            + "".join(f"<th>{_e(t)}</th>" for _, t in PEAKS[:3]) + "<th>iterations</th><th>time (s)</th></tr>"]
    for k, r in enumerate(m.get("history", [])):
        rows.append(f"<tr><td>{k + 1}</td><td>{r['intervals']}</td><td>{_num(r.get('objective'), '.6g')}</td>"
                    + "".join(f"<td>{_num(r.get('peaks', {}).get(key), '.3f')}</td>" for key, _ in PEAKS[:3])
                    + f"<td>{r.get('iterations', '')}</td><td>{_num(r.get('wall_time_s'), '.1f')}</td></tr>")
    rows.append("</table>")
    return lines + rows


def _attempts_section(summ: dict) -> list[str]:
    attempts = summ.get("attempts") or []
    if not attempts:
        return []
    rows = ["<h2>Starts</h2><table><tr><th class=\"l\">start</th><th class=\"l\">status</th><th>iterations</th>"
            "<th>objective</th>" + "".join(f"<th>{_e(t)}</th>" for _, t in PEAKS[:3]) + "<th>kept</th></tr>"]
    for a in attempts:
        p = a.get("peaks") or {}
        rows.append(f"<tr><td class=\"l\">{_e(a['start'])}</td><td class=\"l\">{_e(a['status'])}</td>"
                    f"<td>{a['iterations']}</td><td>{_num(a.get('objective'), '.6g')}</td>"
                    + "".join(f"<td>{_num(p.get(k), '.3f')}</td>" for k, _ in PEAKS[:3])
                    + f"<td>{'yes' if a.get('chosen') else ''}</td></tr>")
    return rows + ["</table>"]


def _file_list(folder: Path, exclude: set[str] = frozenset()) -> str:
    items = []
    for p in sorted(folder.iterdir()):
        if p.name.startswith(".") or p.name in exclude or p.name == PAGE:
            continue
        size = p.stat().st_size if p.is_file() else None
        label = f"{p.name}/" if p.is_dir() else p.name
        target = f"{p.name}/{PAGE}" if p.is_dir() and (p / PAGE).is_file() else p.name
        items.append(f'<li><a href="{_e(target)}">{_e(label)}</a>'
                     + (f' <span class="small">({size / 1024:.1f} kB)</span>' if size is not None else "") + "</li>")
    return "<ul>" + "\n".join(items) + "</ul>"


def write_case_page(folder: str | Path, summ: dict) -> Path:
    """``index.html`` of one case folder (written after every other file of the folder)."""
    folder = Path(folder)
    s, a, w = summ["solver"], summ["acceptance"], summ["weights"]
    o = a["open_loop"]
    leave = o.get("leaves_optimum_at_s")
    body = [f"<h1>Case {_e(summ['case'])}</h1>",
            f"<p>Weights k_x = {w['k_x']:g}, k_theta = {w['k_theta']:g}, k_mu = {w['k_mu']:g}; model "
            f"{_e(summ.get('model', ''))}; problem file <code>{_e(Path(summ.get('problem_file', '')).name)}</code>.</p>",
            "<h2>Verdicts</h2>",
            f"<p>Solver: {_e(s['status'])}, {s['iterations']} iterations, {s['wall_time_s']:.1f} s, "
            f"objective {s['objective']:.6g}.</p>",
            verdict_words(f"Collocation ({summ['mesh']['intervals']} intervals)", a["collocation"]),
            verdict_words("Forward re-check (" + ("replay of the feedback policy itself" if a["forward"].get("replay")
                                                  == "policy" else "stabilised replay") + ")", a["forward"]),
            "<p class=\"small\">Open-loop replay (reported, not a verdict): "
            + (_e(f"leaves the optimum by more than 1 deg at {leave:.3f} s") if leave is not None
               else "stays within 1 deg of the optimum") + ".</p>",
            "<h2>Motion</h2>"]
    if (folder / "motion.gif").is_file():
        body.append('<img src="motion.gif" alt="animation of the motion: stick figure over the moving platform, '
                    'with the centre of mass and the centre of pressure">')
    body += ["<h2>Peaks</h2>", _peaks_table(summ["peaks"]), "<h2>Trajectories</h2>"]
    for fig in sorted(folder.glob("*.png")):
        body.append(f'<img src="{_e(fig.name)}" alt="{_e(fig.stem)}">')
    body += ["<h2>Mesh</h2>", *_mesh_section(summ), *_attempts_section(summ),
             "<h2>Files</h2>", _file_list(folder),
             f"<p class=\"small\">colloc_balance {_e(summ.get('versions', {}).get('colloc_balance', ''))}, "
             f"configuration {_e(summ.get('config_hash', ''))}</p>"]
    path = folder / PAGE
    path.write_text(_page(f"colloc_balance: {summ['case']}", body))
    return path


def _case_row(link: str, summ: dict) -> str:
    a, p = summ["acceptance"], summ["peaks"]
    conv = summ["mesh"].get("convergence")
    mesh = f"{summ['mesh']['intervals']}" + ("" if conv is None else (" ✓" if conv["converged"] else " ✗"))
    return (f'<tr><td class="l"><a href="{_e(link)}">{_e(summ["case"])}</a></td>'
            f"<td>{summ['weights']['k_x']:g}</td><td>{summ['weights']['k_theta']:g}</td><td>{summ['weights']['k_mu']:g}</td>"
            + "".join(f"<td>{_num(p.get(k))}</td>" for k, _ in PEAKS)
            + f"<td>{summ['solver']['objective']:.5g}</td><td>{mesh}</td>"
            f"<td>{_mark(a['collocation']['accepted'])}</td><td>{_mark(a['forward']['accepted'])}</td></tr>")


def write_study_page(folder: str | Path, title: str, cases: dict[str, Path] | None = None,
                     figures: list[Path] | None = None, note: str = "") -> Path:
    """``index.html`` of a study folder: one row per case (linked to its page), the figures, the files.
    ``cases`` maps case name -> case folder (default: every sub-folder with a summary.json)."""
    folder = Path(folder)
    if cases is None:
        cases = {p.name: p for p in sorted(folder.iterdir()) if (p / "summary.json").is_file()}
    rows = ['<table><tr><th class="l">case</th><th>k_x</th><th>k_theta</th><th>k_mu</th>'
            + "".join(f"<th>{_e(t)}</th>" for _, t in PEAKS)
            + "<th>objective</th><th>intervals</th><th>collocation</th><th>forward</th></tr>"]
    accepted = 0
    for name, case_dir in cases.items():
        summ = json.loads((Path(case_dir) / "summary.json").read_text())
        link = os.path.relpath(Path(case_dir) / PAGE, folder) if (Path(case_dir) / PAGE).is_file() else \
            os.path.relpath(Path(case_dir) / "summary.json", folder)
        rows.append(_case_row(link.replace(os.sep, "/"), summ))
        accepted += accepted_by_both(summ)
    rows.append("</table>")
    body = [f"<h1>{_e(title)}</h1>", f"<p>{len(cases)} cases, {accepted} accepted by both verdicts. "
            "Intervals: the final mesh (✓ converged, ✗ not converged, blank: not checked).</p>"]
    if note:
        body.append(f"<p>{_e(note)}</p>")
    body += ["<h2>Cases</h2>", *rows]
    figures = [f for f in (figures or []) if f.suffix.lower() in (".png", ".gif", ".svg")]
    if figures:
        body.append("<h2>Figures</h2>")
        for f in figures:
            rel = os.path.relpath(f, folder).replace(os.sep, "/")
            body.append(f'<img src="{_e(rel)}" alt="{_e(f.stem)}">')
    body += ["<h2>Files</h2>", _file_list(folder)]
    path = folder / PAGE
    path.write_text(_page(f"colloc_balance: {title}", body))
    return path
