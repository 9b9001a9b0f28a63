"""The report: ``report.html`` and ``results.json`` from the experiments' sections.

Every number shown is read from the sections (plain data from
:mod:`mi_local.study.runner`, figure paths from :mod:`mi_local.study.figures`);
the findings and each experiment's answer to its question are generated from those
numbers by :mod:`mi_local.study.findings`. Each section is also kept as
``sections/NAME.json`` beside the report.
"""

from __future__ import annotations

import html
import json
import math
import os
import platform
import time
from pathlib import Path

from mi_local import io
from mi_local.study.convergence import EQUIVALENCE_MARGIN
from mi_local.study.figures import ERR_BAR, colorbar_png
from mi_local.study.findings import MAPPINGS, answer, finding, summary_rows
from mi_local.study.findings import fmt_t as _fmt_t
from mi_local.versions import versions


def _g(v) -> str:
    if v is None:
        return "-"
    if isinstance(v, float):
        if not math.isfinite(v):
            return "nan"
        return "0" if v == 0 else f"{v:.3g}"
    return html.escape(str(v))


# --------------------------------------------------------------------- I/O


def header_info(budget_name: str) -> dict:
    import drjit as dr
    import mitsuba as mi

    cpu = platform.processor() or platform.machine()
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    return {**versions(), "variant": mi.variant(), "cpu": cpu,
            "cores": os.cpu_count(), "threads": dr.thread_count(), "python":
            platform.python_version(), "date": time.strftime("%Y-%m-%d %H:%M:%S %Z"),
            "budget": budget_name}


def write_section(out_dir: Path, section: dict) -> None:
    """``sections/NAME.json``: one experiment's section, kept as soon as it is done."""
    io.write_json(Path(out_dir) / "sections" / f"{section['name']}.json", section)


def findings_markdown(summary: list[dict], header: dict, sections: list[dict] = ()) -> str:
    """The summary as a Markdown table under a line naming the run (the README's
    "What the full report found" is this file of a ``--full`` run, copied)."""
    wall = header.get("wall_seconds")
    flag = (f"--{header['budget']}" if header["budget"] in ("quick", "full")
            else f"--budget {header['budget']}")
    lines = [f"From `mi-local report {flag}` run on {header['date']} "
             f"(mi_local {header['mi_local']}, Mitsuba {header['mitsuba']}, drjit "
             f"{header['drjit']}, LLVM {header['llvm']}, {header['variant']}; {header['cpu']}, "
             f"{header['cores']} cores, {header['threads']} drjit threads"
             + (f"; {wall / 60:.1f} minutes" if wall else "") + ").", ""]
    for sec in sections:  # each experiment's question and its answer from the numbers
        if sec.get("question"):
            lines.append(f"* **{sec['title']}** {sec['question']} {sec.get('answer', '')}")
    lines += ["" if sections else None, "Bias: the relMSE between the pair's converged images "
              "(at the BRDF-space fit where the roughness is mapped), over the group's pairs; "
              "the finding gives the squared bias without the images' noise, its 95 % "
              "interval and the equivalence verdict.", "",
             "| comparison | bias (relMSE) | finding |", "|---|---|---|"]
    for row in summary:
        lo, hi = row["bias_min"], row["bias_max"]
        bias = _g(lo) if _g(lo) == _g(hi) else f"{_g(lo)} - {_g(hi)}"
        text = row["finding"].replace("|", "/")
        lines.append(f"| `{row['experiment']}`: {row['title'].replace('|', '/')} | {bias} "
                     f"| {text} |")
    return "\n".join(line for line in lines if line is not None) + "\n"


def write_report(out_dir: Path, sections: list[dict], header: dict) -> Path:
    """Write ``report.html``, ``results.json`` and ``findings.md`` (the summary as
    Markdown); returns the HTML path."""
    out_dir = Path(out_dir)
    for sec in sections:  # the answers, from the numbers (results.json keeps them)
        sec.setdefault("question", "")
        sec["answer"] = answer(sec)
    summary = summary_rows(sections)
    io.write_json(out_dir / "results.json",
                  {"header": header, "summary": summary, "experiments": sections})
    colorbar_png(out_dir)
    io.write_text(out_dir / "findings.md", findings_markdown(summary, header, sections))
    io.write_text(out_dir / "report.html", render_html(sections, header, summary))
    return out_dir / "report.html"


_CSS = """
body{font-family:system-ui,sans-serif;max-width:1200px;margin:1em auto;padding:0 1em;
color:#222;line-height:1.35}
table{border-collapse:collapse;font-size:12px;margin:.5em 0}
td,th{border:1px solid #ccc;padding:2px 6px;text-align:right}
th{background:#f3f3f3} td.l,th.l{text-align:left}
img{max-width:100%;border:1px solid #eee} figure{margin:.6em 0}
figcaption{font-size:12px;color:#555} h2{border-bottom:2px solid #444;margin-top:2em}
.meta{font-size:12px;color:#444} details{margin:.4em 0} code{font-size:12px}
.grid{display:flex;flex-wrap:wrap;gap:8px}.cell{width:128px;font-size:10px;text-align:center}
.cell img.px{width:128px;image-rendering:pixelated;display:block}
.head{font-weight:bold;font-size:11px}.lab{margin-bottom:3px;color:#444}
ul.toc{font-size:13px;columns:2} details>summary{cursor:pointer}
.cell2{width:264px;font-size:10px;text-align:center}
.cell2 img.px{width:128px;image-rendering:pixelated;display:inline-block}
"""


def _table(head: list[str], rows: list[list], left: int | set[int] = 1) -> str:
    lefts = set(range(left)) if isinstance(left, int) else left
    out = ["<table><tr>" + "".join(
        f"<th class='l'>{html.escape(h)}</th>" if i in lefts else f"<th>{html.escape(h)}</th>"
        for i, h in enumerate(head)) + "</tr>"]
    for row in rows:
        out.append("<tr>" + "".join(
            f"<td class='l'>{c}</td>" if i in lefts else f"<td>{c}</td>"
            for i, c in enumerate(row)) + "</tr>")
    return "\n".join(out) + "</table>"


def _figure(fig: dict) -> str:
    src = html.escape(fig["path"])
    return (f"<figure><a href='{src}'><img src='{src}' alt='{src}'></a>"
            f"<figcaption>{html.escape(fig['caption'])}</figcaption></figure>")


def _speed(p: dict) -> str:
    """Empirical / physical time at equal spp with its 95 % interval, or "tie"."""
    r = p["speed_ratio"]
    text = f"{r['value']:.3f} [{r['low']:.3f}, {r['high']:.3f}]"
    return f"{text} {html.escape(r['verdict'])}"


def _anchor(*names: str) -> str:
    return html.escape("-".join(names).replace(" ", "_"))


def _toc(sections: list[dict]) -> str:
    """Contents: the summary, then each section with its groups."""
    items = ["<li><a href='#summary'>Summary</a></li>"]
    for sec in sections:
        sub = "".join(f"<li><a href='#{_anchor(sec['name'], g['name'])}'>"
                      f"{html.escape(g['title'])}</a></li>" for g in sec["groups"])
        items.append(f"<li><a href='#{_anchor(sec['name'])}'>{html.escape(sec['title'])}</a>"
                     + (f"<ul>{sub}</ul>" if sub else "") + "</li>")
    return ("<nav><details open><summary><b>Contents</b></summary><ul class='toc'>"
            + "".join(items) + "</ul></details></nav>")


def _group_html(g: dict) -> str:
    parts = [f"<h3>{html.escape(g['title'])}</h3>"]
    if g.get("note"):
        parts.append(f"<p>{html.escape(g['note'])}</p>")
    parts.append(f"<p><b>Finding:</b> {html.escape(finding(g))}</p>")
    rows = []
    for p in g["pairs"]:
        m, c = p["metrics"], p["convergence"]
        md = ", ".join(f"{d:+.3g}&plusmn;{s:.2g}" for d, s in zip(m["mean_diff"],
                                                               m["mean_diff_se"], strict=True))
        rows.append([html.escape(p["name"]), _g(m["relmse"]),
                     _sq(p["bias_sq"]) if "bias_sq" in p else "-", _g(c["noise_floor"]),
                     _g(m.get("flip")), _g(m["mape"]), md, _g(c.get("slope_own_spp")),
                     _g(c["slope_phys"]), _fmt_t(c["time_stops_improving"]),
                     _fmt_t(c["time_to_target"]) + (" (extrap.)" if
                                                    c["time_to_target_extrapolated"] else ""),
                     _fmt_t(c["time_to_target_ref"]), _speed(p), _timing(c)])
    parts.append(_table(["pair", "relMSE (converged)", "squared bias [95%] verdict",
                         "noise floor", "FLIP", "MAPE",
                         "mean diff R,G,B ± s.e.", "slope (a) in spp", "slope (b) in time",
                         "stops improving", "emp. to 1%", "phys. to 1%",
                         "time ratio emp./phys. at equal spp [95%]", "timing"], rows))
    mapped = [p for p in g["pairs"] if "mapping" in p]
    if mapped:
        keys = [k for k in MAPPINGS if all(k in p["mapping"] for p in mapped)]
        rows = [[html.escape(p["name"])] + [
            f"{p['mapping'][k]['alpha']:.4g} / {_sq(p['mapping'][k]['bias_sq'])}"
            + (" <b>closest</b>" if p["mapping"].get("tied") == [k] else "") for k in keys]
            + [html.escape(", ".join(p["mapping"].get("tied", [])))] for p in mapped]
        m0 = mapped[0]["mapping"]
        parts.append(f"<p class='meta'>The physical roughness at each mapping: alpha / squared "
                     f"relative bias [95 %] against the empirical image, estimated as the "
                     f"pair's own from the empirical converged halves and two independent "
                     f"physical renders at that alpha ({m0['bias_spp']} spp each; at the "
                     f"BRDF-space grid fit the pair's converged halves, so it is the pair's "
                     f"squared bias). The image-space fit is a golden-section search on log "
                     f"alpha from the smallest mapping / 2.5 to the largest x 2.5 at "
                     f"{m0['search_spp']} spp. A mapping is the closest only when its paired "
                     f"difference from every other lies outside the 95 % interval; otherwise "
                     f"the last column lists the tie. The curves and tables above use the "
                     f"BRDF-space grid fit.</p>")
        parts.append(_table(["pair"] + [f"{MAPPINGS[k].replace('the ', '', 1)} alpha / bias^2"
                                        for k in keys] + ["closest (tie)"], rows))
    parts.append(_images_html(g))
    for fig in g["figures"]:
        parts.append(_figure(fig))
    det = []
    for p in g["pairs"]:
        c = p["convergence"]
        rows = [[_fmt_t(r["time"]), r["ref_spp"],
                 f"{_g(r['ref_relmse'])} &plusmn; {_g(r['ref_relmse_noise'])}", _g(r["emp_spp"]),
                 f"{_g(r['emp_relmse'])} &plusmn; {_g(r['emp_relmse_noise'])}"
                 + (" *" if r["emp_extrapolated"] else ""), _g(r["difference_95"]), r["winner"]]
                for r in c["equal_time"]]
        det.append(f"<p><b>{html.escape(p['name'])}</b> ({html.escape(p['empirical'])} vs "
                   f"{html.escape(p['reference'])}; params {html.escape(str(p['params_empirical']))}"
                   f" / {html.escape(str(p['params_reference']))})</p>")
        det.append(_table(["time budget", "phys. spp", "phys. relMSE ± noise", "emp. spp",
                           "emp. relMSE vs phys. ± noise", "95% half-width", "winner"], rows))
    parts.append("<details><summary>Equal-time tables (relMSE against the physical "
                 "converged image; * extrapolated along the fitted slope; ± each side's 95% "
                 "half-width: Student's t on the seeds' standard error of relMSE, with half "
                 "the seeds' spread of time carried along the curve; a winner only where "
                 "the difference exceeds their combined half-width, else tie)</summary>"
                 + "\n".join(det) + "</details>")
    return "\n".join(parts)


def _sq(sq: dict) -> str:
    """A squared bias, its 95 % interval and its verdict."""
    return f"{_g(sq['value'])} [{_g(sq['low'])}, {_g(sq['high'])}] {html.escape(sq['verdict'])}"


def _timing(c: dict) -> str:
    """How much work each pass timing covered (the row's timing resolution)."""
    t = c.get("timing") or {}
    if not t:
        return "-"
    note = "" if t["reached"] else " (below target: resolution)"
    return f"&ge; {_fmt_t(t['min_timed_seconds'])} per timing{note}"


def _images_html(g: dict) -> str:
    cells = []
    for im in g.get("images", []):
        cell = [f"<div class='cell'><div class='head'>{html.escape(im['head'])}</div>"]
        for role, label in (("emp", im["empirical"]), ("ref", im["reference"]),
                            ("err", f"relMSE {im['relmse']:.3g}")):
            src = html.escape(im[role])
            cell.append(f"<a href='{src}'><img class='px' src='{src}' alt='{src}'></a>"
                        f"<div class='lab'>{html.escape(label)}</div>")
        cells.append("".join(cell) + "</div>")
    same = [im for im in g.get("images", []) if "equal_time" in im]
    if same:
        cells.append("</div><div class='grid'>")
        for im in same:
            e = im["equal_time"]
            cells.append(
                f"<div class='cell2'><div class='head'>{html.escape(im['head'])}: equal time "
                f"{_fmt_t(e['time'])}</div>"
                f"<a href='{html.escape(e['emp'])}'><img class='px' src='{html.escape(e['emp'])}' "
                f"alt='{html.escape(e['emp'])}'></a>"
                f"<a href='{html.escape(e['ref'])}'><img class='px' src='{html.escape(e['ref'])}' "
                f"alt='{html.escape(e['ref'])}'></a><div class='lab'>left: empirical, "
                f"{e['emp_spp']} spp in {_fmt_t(e['emp_time'])}, relMSE {e['emp_relmse']:.3g}; "
                f"right: physical, {e['ref_spp']} spp, relMSE {e['ref_relmse']:.3g} "
                "(against the physical converged image)</div></div>")
    return ("<div class='grid'>" + "".join(cells) + "</div><p class='meta'>Per column: the "
            "empirical and the physical model at convergence, and their per-pixel relMSE "
            "(colour scale at the top of the report). Second row: the empirical and the physical "
            "image after the same render time, from the first seed's progressive ladders.</p>")


def render_html(sections: list[dict], header: dict, summary: list[dict]) -> str:
    h = header
    out = ["<!DOCTYPE html><html><head><meta charset='utf-8'>",
           "<title>mi_local: empirical vs physical</title>", f"<style>{_CSS}</style></head><body>",
           "<h1>Empirical lighting models against physically based references</h1>",
           f"<p class='meta'>mitsuba {_g(h['mitsuba'])} &middot; drjit {_g(h['drjit'])} &middot; "
           f"LLVM {_g(h['llvm'])} &middot; mi_local {_g(h['mi_local'])} &middot; variant "
           f"{_g(h['variant'])}<br>CPU {_g(h['cpu'])} ({h['cores']} cores, {h['threads']} "
           f"drjit threads) &middot; Python {_g(h['python'])} &middot; {_g(h['date'])} &middot; "
           f"budget <b>{_g(h['budget'])}</b>"
           + (f" &middot; wall time {_fmt_t(h.get('wall_seconds'))}" if h.get("wall_seconds")
              else "") + "</p>",
           "<p>relMSE is pbrt's (x-r)^2/(r+0.01)^2, averaged over pixels and channels. "
           "The relMSE of the two models' converged images carries both images' noise; the "
           "<i>squared bias</i> is estimated without it, as mean((e1 - r1)(e2 - r2) / (r + "
           "0.01)^2) over two independent halves of each converged image (e1, r1 with one "
           "seed, e2, r2 with another), with a 95 % interval over 8 x 8 tiles of pixels. A pair "
           "<i>agrees</i> when two one-sided tests at 5 % put it within the margin "
           f"{EQUIVALENCE_MARGIN:g} (a tenth of the 1 % relMSE target), <i>differs</i> when a "
           "one-sided test puts it above, and is <i>undecided</i> otherwise. "
           "Times are render times with the one-off kernel compilation "
           "excluded (reported per setup at the end of each section). All numbers are in "
           "<a href='results.json'>results.json</a>.</p>",
           f"<p class='meta'>Error maps: <img src='{ERR_BAR}' alt='colour scale' "
           "style='height:40px;vertical-align:middle;border:0'></p>",
           _toc(sections), "<h2 id='summary'>Summary</h2>"]
    rows = [[f"<a href='#{_anchor(r['experiment'])}'>{html.escape(r['experiment'])}</a>",
             f"<a href='#{_anchor(r['experiment'], r['group'])}'>{html.escape(r['title'])}</a>",
             _g(r["bias_min"]) if r["bias_min"] == r["bias_max"]
             else f"{_g(r['bias_min'])} - {_g(r['bias_max'])}",
             _fmt_t(r["time_to_1pct"]), html.escape(r["finding"])] for r in summary]
    out.append(_table(["experiment", "pair", "bias (relMSE at convergence)",
                       "time to 1% relMSE", "finding"], rows, left={0, 1, 4}))
    out.append("<p class='meta'>Time to 1%: for a sweep, the slowest step (never when any step's "
               "bias floor is above 1%); for a set of sampling strategies, the fastest one.</p>")
    for sec in sections:
        out.append(f"<h2 id='{_anchor(sec['name'])}'>{html.escape(sec['title'])}</h2>")
        if sec.get("question"):
            out.append(f"<p><b>Question:</b> {html.escape(sec['question'])}<br><b>Answer:</b> "
                       f"{html.escape(sec.get('answer') or answer(sec))}</p>")
        out.append(f"<p>{html.escape(sec['description'])}</p>")
        many = len(sec["groups"]) > 2  # long runs of groups fold; a short section stays open
        for g in sec["groups"]:
            out.append(f"<details id='{_anchor(sec['name'], g['name'])}'"
                       f"{'' if many else ' open'}><summary><b>{html.escape(g['title'])}</b>: "
                       f"{html.escape(finding(g))}</summary>{_group_html(g)}</details>")
        for b in sec["brdf"]:
            out.append(f"<h3>{html.escape(b['title'])}</h3>")
            out.extend(_figure(f) for f in b["figures"])
        if "mapping" in sec:
            out.append(_mapping_html(sec["mapping"]))
        for t in sec.get("tables", []):
            out.append(f"<h3>{html.escape(t['title'])}</h3>")
            if t["note"]:
                out.append(f"<p>{html.escape(t['note'])}</p>")
            out.append(_table(t["columns"], [[html.escape(c) for c in row] for row in t["cells"]],
                              left={0, len(t["columns"]) - 1}))
            out.extend(_figure(f) for f in t.get("figures", []))
        comp = ", ".join(f"{html.escape(k)} {_fmt_t(v)}" for k, v in sec["compile_seconds"].items()
                         if v is not None)
        out.append(f"<p class='meta'>{sec['renders']} renders; section wall time "
                   f"{_fmt_t(sec['wall_seconds'])}; compile time per setup (apart from render "
                   f"times): {comp or 'all cached'}.</p>")
    out.append("</body></html>")
    return "\n".join(out)


def _mapping_html(m: dict) -> str:
    keys = list(m["fits"])
    image = m.get("image_weighted")
    rows = []
    for i, p in enumerate(m["p"]):
        row = [_g(p)]
        for k in keys:
            own = m["walter"][k.split("/")[0]][i]
            row.append(f"{_g(own)}")
            row.append(f"{m['fits'][k]['alpha'][i]:.4g} ({m['fits'][k]['alpha'][i] / own:.2f}x)")
            if image:
                a = image["fits"][k]["alpha"][i]
                row.append(f"{a:.4g} ({a / own:.2f}x)")
        rows.append(row)
    against = ("F = 1 roughconductor" if m.get("int_ior") is None else
               f"roughdielectric of int_ior {html.escape(str(m['int_ior']))} (eta "
               f"{m['eta']:.4f}), over its whole BSDF: the grid on both sides of the surface "
               f"and as many pairs around the Snell direction (the angle from it spaced "
               f"quadratically) into and out of the interior")
    parts = ["<h3>Exponent to roughness</h3>",
             f"<p>Grid fit: least squares in BRDF space, cube-root-weighted L2 (Ngan et al. "
             f"2005) over {m['n_directions']} direction pairs of a Rusinkiewicz grid "
             f"{m['grid']} (theta_i, theta_o &le; 80&deg;), {m['n_alpha']} alphas per "
             f"distribution, against {against}. Walter: each model's own mapping, "
             f"sqrt(2/(p+2)) for a half-vector lobe (blinnphong), sqrt(2/(4p+2)) for a "
             f"mirror-direction lobe (phong: cos^p(2 theta_h) ~ cos^(4p)(theta_h)), the "
             f"refracted lobe's equivalent for glossydielectric. Table as CSV: "
             f"<a href='{html.escape(m['csv'])}'>{html.escape(m['csv'])}</a>.</p>"]
    if image:
        parts.append(
            f"<p>Image-weighted fit: the same least squares over the {image['n_directions']} "
            f"direction pairs this experiment's image sees ({html.escape(image['scene'])}: "
            f"one ray per pixel, {image['samples_per_pixel']} light samples at each first hit "
            f"on the object, weighted by radiance / pdf; theta_i quartiles "
            f"{', '.join(f'{v:.0f}' for v in image['theta_i_deg'])} deg, theta_o "
            f"{', '.join(f'{v:.0f}' for v in image['theta_o_deg'])} deg).</p>")
    if m.get("int_ior") is None:  # the reasons below are the reflection lobes'
        parts.append(
            "<p>Why the grid fit lies above Walter's: the grid weighs every direction up to "
            "80&deg; alike, and at oblique angles an F = 1 microfacet lobe's f cos grows as "
            "D G / (4 cos theta_i) while the empirical lobes' albedo falls as cos theta_i "
            "(Phong) or about cos^2 theta_i (Blinn-Phong): their normalizations are exact at "
            "normal incidence only. The fit widens alpha to lower the microfacet peak there. "
            "The image-weighted fit sees the directions the image sees instead.</p>")
    parts.extend(_figure(f) for f in m["figures"])
    head = ["p"]
    for k in keys:
        head += [f"Walter {k.split('/')[0]}", f"grid fit {k} (vs Walter)"]
        if image:
            head.append(f"image-weighted fit {k} (vs Walter)")
    parts.append(_table(head, rows))
    return "\n".join(parts)


def load_sections(out_dir: Path, names: list[str]) -> list[dict]:
    return [json.loads((Path(out_dir) / "sections" / f"{n}.json").read_text()) for n in names]
