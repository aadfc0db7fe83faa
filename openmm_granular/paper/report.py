"""The reproduction report: every claim of the paper beside our measurement, then every figure.

:func:`write_report` reads the protocol summaries under a folder (the JSON files the
protocols write, found recursively), builds the claims table with
:func:`~openmm_granular.paper.claims.claims_of` (verdicts recomputed from the numbers), and
writes ``report.md`` and a self-contained ``report.html`` (figures embedded as base64
PNG) beside them.  Each figure's caption says what was run, read from its summary: N, ε,
U_p, seeds, platform, time step, the largest energy drift.  Nothing is rerun:
``openmm-granular report DIR`` rebuilds the report from the files.

Reduced units throughout (σ, m, K, τ).
"""

from __future__ import annotations

import base64
import html
import json
import math
import time
import warnings
from pathlib import Path

from . import registry
from .claims import claims_of

__all__ = ["collect", "describe", "write_report", "print_claims"]



def collect(folder):
    """Every protocol summary under ``folder``: a list of (path, summary), in report order.

    A JSON file that cannot be read (damaged, truncated, not JSON) is left out with a
    warning naming it; JSON files of other kinds (the store's key records) are skipped.
    """
    found = []
    if not Path(folder).is_dir():
        raise FileNotFoundError(f"{folder} is not a folder (absent, or a file): give the "
                                f"folder that 'reproduce' wrote")
    for path in sorted(Path(folder).rglob("*.json")):
        if path.parent.name in ("packing", "run", "strain") and path.name.endswith(".h5.json"):
            continue  # the store's record of a product's key
        try:
            summary = json.loads(path.read_text())
        except (OSError, ValueError) as exc:
            warnings.warn(f"{path} is unreadable ({type(exc).__name__}: {exc}); left out of "
                          f"the report", stacklevel=2)
            continue
        if isinstance(summary, dict) and "protocol" in summary:
            found.append((path, summary))
    order = registry.names()  # the report's sections in registry order
    rank = {name: i for i, name in enumerate(order)}
    return sorted(found, key=lambda q: (rank.get(q[1]["protocol"], len(order)), str(q[0])))


def _fmt(x, digits=3):
    if x is None:
        return "–"
    if isinstance(x, str):
        return x.replace("|", " or ")
    if isinstance(x, bool):
        return str(x)
    if isinstance(x, int):
        return str(x)
    if not math.isfinite(x):
        return "–"
    return f"{x:.{digits}g}"


def _measured(claim):
    if claim.error is None or claim.error == 0 or isinstance(claim.measured, str):
        return _fmt(claim.measured, 4)
    return f"{_fmt(claim.measured, 4)} ± {_fmt(claim.error, 2)}"


def _tolerance(claim):
    if not claim.tested:
        return "not tested"
    parts = []
    if claim.tolerance:
        parts.append(f"±{_fmt(claim.tolerance, 2)}")
    if claim.count or isinstance(claim.measured, str):
        parts.append("exact")
    elif claim.expected is not None:
        parts.append("2σ")
    if math.isfinite(claim.resolution):
        parts.append(f"tested if 2σ ≤ {_fmt(claim.resolution, 2)}")
    return ", ".join(parts) or "–"


def describe(summary):
    """One line on what a protocol ran (for a figure caption), from its summary."""
    name, p = summary["protocol"], summary.get("parameters", {})
    quick = " (--quick)" if summary.get("quick") else ""
    if "cases" in summary:
        bits = []
        for case in summary["cases"]:
            q = case["parameters"]
            bits.append(f"{case['label']}: N = {q.get('n')}, ε = {_fmt(q.get('epsilon'))}, "
                        f"U_p = {_fmt(q.get('impact_speed'))}, seeds {q.get('seeds')}, "
                        f"{q.get('platform')} ({q.get('precision')}), dt = "
                        f"{_fmt(q.get('dt'))} τ, |ΔE/E| ≤ {_fmt(case.get('energy_drift'), 2)}")
        return f"{name}{quick}. " + "; ".join(bits)
    if name in ("fig3a", "fig3b", "fig3c", "fluid_state"):
        states = summary["fragile"] + [summary["compressed"]]
        return (f"{name}{quick}. N = {p.get('n')}, periodic box of aspect {p.get('aspect')}, "
                f"P = {p.get('fragile_pressure')} (fragile) and {p.get('compressed_pressure')} "
                f"(compressed), E_PC = {_fmt(summary['E_PC'])} K, U_p = "
                + ", ".join(_fmt(s["impact_speed"]) for s in states)
                + f", {p.get('duration')} τ per run, {p.get('platform')}, dt = "
                + ", ".join(_fmt(s["dt"]) for s in states)
                + f" τ, |ΔE/E| ≤ {_fmt(max(s['energy_drift'] for s in states), 2)}")
    if name == "snapshots":
        h, j = p["hexagonal"], p["jammed"]
        runs = summary["runs"]
        return (f"{name}{quick}. Hexagonal {h['nx']}×{h['ny']} (N = {runs['hexagonal']['n']}), "
                f"ε = {h['epsilon']:g} ({h['mass_distribution']}), and a jammed packing "
                f"(N = {runs['jammed']['n']}, P = {j['pressure']:g}) cut open in x; U_p = "
                f"{h['impact_speed']:g}, {h['platform']}; disks to scale, coloured by |v|/U_p")
    shown = ", ".join(f"{k} = {v}" for k, v in _flat(p).items())
    return f"{name}{quick}. {shown}"


def _flat(p, prefix=""):
    out = {}
    for key, value in p.items():
        if isinstance(value, dict):
            out.update(_flat(value, f"{prefix}{key}."))
        else:
            out[prefix + key] = value
    return out


def _figures(path, summary):
    """The PNGs a summary's protocol wrote beside it (same stem prefix)."""
    stem = path.stem
    return sorted(q for q in path.parent.glob(f"{stem}*.png"))


def _rows(found):
    """Claims of every summary, each claim once (the four Fig. 3 protocols share one)."""
    rows, seen = [], set()
    for _, summary in found:
        for claim in claims_of(summary):
            key = (claim.figure, claim.key, claim.case)
            if key not in seen:
                seen.add(key)
                rows.append(claim)
    return rows


_HEAD = ("figure", "claim (the paper)", "case", "paper", "theory", "measured", "tolerance",
         "verdict")


def _cells(claim):
    return (claim.figure, claim.statement + (f" — {claim.note}" if claim.note else ""),
            claim.case, _fmt(claim.paper, 4), _fmt(claim.theory, 4), _measured(claim),
            _tolerance(claim), claim.verdict)


def write_report(folder, *, title="Soliton attenuation and emergent hydrodynamics in "
                 "fragile matter: reproduction report"):
    """Write ``report.md`` and ``report.html`` in ``folder`` from its summaries.

    Parameters
    ----------
    folder : str or Path
        Where the protocols wrote their outputs (searched recursively).
    title : str

    Returns
    -------
    dict
        ``markdown`` and ``html`` paths, ``claims`` (list of dicts, verdicts included).
    """
    from .. import __version__

    folder = Path(folder)
    found = collect(folder)
    if not found:
        raise FileNotFoundError(f"no protocol summaries (*.json with a 'protocol' key) under "
                                f"{folder}")
    rows = _rows(found)
    stamp = time.strftime("%Y-%m-%d %H:%M")
    counts = {}
    for c in rows:
        word = c.verdict.split(" ")[0]
        counts[word] = counts.get(word, 0) + 1
    tally = ", ".join(f"{n} {w}" for w, n in sorted(counts.items()))
    intro = (f"openmm-granular {__version__}, {stamp}. {len(rows)} claims: {tally}. "
             "Reduced units: σ (mean diameter), m (mean mass), K, τ = σ(m/K)^{1/2}. "
             "Verdicts are recomputed from the measured numbers (openmm_granular.paper.claims); "
             "'inconclusive' means our uncertainty cannot tell the claim from its rivals.")
    md = [f"# {title}", "", intro, "", "| " + " | ".join(_HEAD) + " |",
          "|" + "---|" * len(_HEAD)]
    md += ["| " + " | ".join(str(x).replace("|", "\\|") for x in _cells(c)) + " |"
           for c in rows]
    body = [f"<h1>{html.escape(title)}</h1>", f"<p>{html.escape(intro)}</p>",
            "<table><tr>" + "".join(f"<th>{html.escape(h)}</th>" for h in _HEAD) + "</tr>"]
    for c in rows:
        cells = _cells(c)
        css = c.verdict.split(" ")[0]
        body.append("<tr>" + "".join(f"<td>{html.escape(str(x))}</td>" for x in cells[:-1])
                    + f'<td class="{css}">{html.escape(cells[-1])}</td></tr>')
    body.append("</table>")
    md += ["", "## Figures", ""]
    body.append("<h2>Figures</h2>")
    for path, summary in found:
        caption = describe(summary)
        for png in _figures(path, summary):
            rel = png.relative_to(folder).as_posix()
            md += [f"![{png.stem}]({rel})", "", f"*{png.stem}*: {caption}", ""]
            data = base64.b64encode(png.read_bytes()).decode("ascii")
            body.append(f'<figure><img alt="{html.escape(png.stem)}" '
                        f'src="data:image/png;base64,{data}"><figcaption><b>'
                        f'{html.escape(png.stem)}</b>: {html.escape(caption)}</figcaption>'
                        "</figure>")
    style = ("body{font-family:sans-serif;max-width:1200px;margin:2em auto;line-height:1.4}"
             "table{border-collapse:collapse;font-size:0.85em}"
             "td,th{border:1px solid #bbb;padding:3px 6px;vertical-align:top}"
             ".agrees{background:#d8f0d8}.disagrees{background:#f6d0d0}"
             ".inconclusive{background:#eee}.reported{background:#e0e8f6}"
             "img{max-width:100%}figure{margin:2em 0}")
    page = ("<!DOCTYPE html><html><head><meta charset='utf-8'><title>"
            f"{html.escape(title)}</title><style>{style}</style></head><body>"
            + "\n".join(body) + "</body></html>\n")
    md_path, html_path = folder / "report.md", folder / "report.html"
    md_path.write_text("\n".join(md) + "\n")
    html_path.write_text(page)
    return dict(markdown=md_path, html=html_path, claims=[c.as_dict() for c in rows])


def print_claims(claims, file=None):
    """One line per claim (dicts from :func:`write_report`): where, measured, expected, verdict."""
    import sys

    for c in claims:
        measured = _fmt(c["measured"], 4)
        if c["error"] and not isinstance(c["measured"], str) and c["measured"] is not None:
            measured += f" ± {_fmt(c['error'], 2)}"
        print(f"{c['figure']:>14} | {c['key']:<20} | {c['case']:<18} | measured {measured} "
              f"vs {_fmt(c['expected'], 4)}: {c['verdict']}", file=file or sys.stdout)
