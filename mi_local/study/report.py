"""The report: figures (PNG), ``report.html`` and ``results.json``.

Every number shown is read from the experiments' result sections; the summary
findings are generated from those numbers by :func:`finding`. Each section is
also kept as ``sections/NAME.json`` beside the report.
"""

from __future__ import annotations

import html
import json
import math
import os
import platform
import time
from pathlib import Path

import numpy as np

from mi_local import io
from mi_local.study.convergence import TARGET
from mi_local.study.convergence import plot as plot_convergence


def _plt():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _save(fig, path: Path) -> None:
    import warnings

    with warnings.catch_warnings():  # polar panels cannot always be tightened; harmless
        warnings.simplefilter("ignore", UserWarning)
        fig.tight_layout()
    with io.atomic_path(path, suffix=".png") as tmp:
        fig.savefig(tmp, dpi=90, format="png")
    _plt().close(fig)


def _rel(path: Path, out_dir: Path) -> str:
    return Path(os.path.relpath(path, out_dir)).as_posix()


# ----------------------------------------------------------------- figures


#: the false-colour scale of every error map in the report (per-pixel relMSE)
ERR_RANGE = (1e-4, 10.0)
ERR_BAR = "error_colorbar.png"


def error_png(path: Path, err: np.ndarray) -> None:
    """Per-pixel relMSE as a false-colour PNG on the report-wide log scale."""
    import matplotlib

    lo, hi = ERR_RANGE
    t = (np.log10(np.clip(np.nan_to_num(err, nan=hi), lo, hi)) - math.log10(lo)) / math.log10(
        hi / lo)
    rgb = (matplotlib.colormaps["inferno"](t)[..., :3] * 255).astype(np.uint8)
    io.write_bytes(path, _png_bytes(rgb))


def _png_bytes(rgb: np.ndarray) -> bytes:
    import io as _io

    import matplotlib.image

    buf = _io.BytesIO()
    matplotlib.image.imsave(buf, rgb, format="png")
    return buf.getvalue()


def colorbar_png(out_dir: Path) -> str:
    """The legend of the error maps, once per report."""
    from matplotlib.colors import LogNorm

    plt = _plt()
    fig, ax = plt.subplots(figsize=(4.0, 0.45))
    fig.colorbar(plt.cm.ScalarMappable(norm=LogNorm(*ERR_RANGE), cmap="inferno"), cax=ax,
                 orientation="horizontal", label="per-pixel relMSE (x-r)^2/(r+0.01)^2")
    path = Path(out_dir) / ERR_BAR
    _save(fig, path)
    return path.name


def group_figures(fig_dir: Path, group, shown: list, budget) -> tuple[list[dict], list[dict]]:
    """(images: converged PNGs + error maps per pair, figures: convergence plots)."""
    from mi_local import metrics

    plt = _plt()
    out_dir = fig_dir.parent
    n = len(shown)
    images = []
    for k, (pair, r) in enumerate(shown):
        head = f"{group.sweep} = {pair.x:g}" if (group.sweep and pair.x is not None) else pair.name
        stem = fig_dir / f"{group.name}_{k}"
        io.write_png(f"{stem}_emp.png", r["emp"])
        io.write_png(f"{stem}_ref.png", r["ref"])
        error_png(Path(f"{stem}_err.png"), metrics.relmse_map(r["emp"], r["ref"]))
        images.append({"head": head, "empirical": pair.empirical.label,
                       "reference": pair.reference.label,
                       "relmse": r["numbers"]["metrics"]["relmse"],
                       **{role: _rel(Path(f"{stem}_{role[:3]}.png"), out_dir)
                          for role in ("emp", "ref", "err")}})
    figs = []

    if group.overlay:
        fig, ax = plt.subplots(figsize=(6.4, 4.2))
        colors = plt.cm.tab10(np.arange(n) % 10)
        for k, (pair, r) in enumerate(shown):
            plot_convergence(ax, r["numbers"]["convergence"], overlay_label=pair.empirical.label,
                             color=colors[k], show_ref=False)
        ax.set_title(group.title, fontsize=8)
    else:
        cols = min(n, 4)
        rows = math.ceil(n / cols)
        fig, axs = plt.subplots(rows, cols, figsize=(4.2 * cols, 3.3 * rows), squeeze=False)
        for k, (pair, r) in enumerate(shown):
            head = f"{group.sweep} = {pair.x:g}" if group.sweep and pair.x is not None \
                else pair.name
            plot_convergence(axs[k // cols][k % cols], r["numbers"]["convergence"], title=head)
        for k in range(n, rows * cols):
            axs[k // cols][k % cols].axis("off")
    path = fig_dir / f"{group.name}_convergence.png"
    _save(fig, path)
    figs.append({"path": _rel(path, out_dir), "caption": (
        f"relMSE against render time for spp = 1 ... {budget.ladder_max} (compile time excluded), "
        "log-log with least-squares slopes (fitted on spp >= 4); grey dashed: 1% relMSE.")})
    return images, figs


def brdf_figures(fig_dir: Path, plots, panels: list[dict], albedo: list[dict]) -> list[dict]:
    from mi_local.study.brdf import plot_slices

    plt = _plt()
    out_dir = fig_dir.parent
    cols = min(len(panels), 3)
    rows = math.ceil(len(panels) / cols)
    fig = plt.figure(figsize=(4.2 * cols, 3.0 * rows))
    plot_slices(fig, panels, plots.incidences)
    p1 = fig_dir / f"{plots.name}_slices.png"
    _save(fig, p1)
    fig, axs = plt.subplots(rows, cols, figsize=(4.2 * cols, 3.0 * rows), squeeze=False)
    for k, a in enumerate(albedo):
        ax = axs[k // cols][k % cols]
        ax.errorbar(a["theta"], a["empirical"], yerr=a["empirical_se"], fmt="o-", ms=2,
                    label="empirical")
        ax.errorbar(a["theta"], a["reference"], yerr=a["reference_se"], fmt="s--", ms=2,
                    label="physical")
        ax.set_title(a["label"], fontsize=8)
        ax.set_xlabel("incidence angle theta_i [deg]", fontsize=7)
        ax.set_ylabel("directional albedo", fontsize=7)
        ax.tick_params(labelsize=6)
        ax.grid(True, lw=0.3)
        ax.legend(fontsize=6)
    for k in range(len(albedo), rows * cols):
        axs[k // cols][k % cols].axis("off")
    p2 = fig_dir / f"{plots.name}_albedo.png"
    _save(fig, p2)
    return [{"path": _rel(p1, out_dir), "caption": (
                "In-plane f cos(theta_o) through each plugin's eval, normalized to the panel's "
                "peak; solid: empirical, dashed: physical; theta_o < 0 is the mirror side.")},
            {"path": _rel(p2, out_dir), "caption": (
                "Directional albedo: mean of eval/pdf at the plugin's own samples, with "
                "standard errors.")}]


def mapping_figure(fig_dir: Path, mapping: dict) -> list[dict]:
    plt = _plt()
    fig, (ax, ax2) = plt.subplots(1, 2, figsize=(10, 3.8))
    ax.loglog(mapping["p"], mapping["walter"], "k-", lw=2, label="Walter sqrt(2/(p+2))")
    for name, fit in mapping["fits"].items():
        ax.loglog(mapping["p"], fit["alpha"], "o-", ms=3, label=f"fit {name}")
        ax2.semilogx(mapping["p"], fit["residual"], "o-", ms=3, label=name)
    ax.set_xlabel("exponent p")
    ax.set_ylabel("alpha")
    ax.legend(fontsize=7)
    ax.grid(True, which="both", lw=0.3)
    ax2.set_xlabel("exponent p")
    ax2.set_ylabel("relative RMS cube-root residual")
    ax2.legend(fontsize=7)
    ax2.grid(True, which="both", lw=0.3)
    path = fig_dir / "exponent_to_alpha.png"
    _save(fig, path)
    return [{"path": _rel(path, fig_dir.parent), "caption": (
        "Exponent -> roughness: alpha minimizing the cube-root-weighted L2 distance in BRDF "
        "space (left) and the residual at the optimum (right).")}]


# ----------------------------------------------------------------- findings


def _fmt_t(t) -> str:
    if t is None or not (isinstance(t, float) and math.isfinite(t)):
        return "never"
    if t < 1e-3:
        return f"{t * 1e6:.0f} us"
    if t < 1:
        return f"{t * 1e3:.3g} ms"
    if t < 120:
        return f"{t:.3g} s"
    return f"{t / 60:.3g} min"


def _g(v) -> str:
    if v is None:
        return "-"
    if isinstance(v, float):
        if not math.isfinite(v):
            return "nan"
        return "0" if v == 0 else f"{v:.3g}"
    return html.escape(str(v))


def finding(group: dict) -> str:
    """One sentence about a group, generated from its numbers."""
    pairs = group["pairs"]
    conv = [p["convergence"] for p in pairs]
    biases = [c["bias"] for c in conv]
    if group["overlay"]:
        times = [(c["time_to_target"], p["empirical"]) for c, p in zip(conv, pairs, strict=True)]
        reach = sorted((t, n) for t, n in times if t is not None)
        never = [n for t, n in times if t is None]
        if not reach:
            return "no strategy reaches 1% relMSE: " + ", ".join(never)
        best_t, best = reach[0]
        parts = [f"{best} reaches 1% relMSE first ({_fmt_t(best_t)})"]
        for t, n in reach[1:]:
            parts.append(f"{n} {t / best_t:.3g}x slower")
        if never:
            parts.append("not converging at a usable rate within the budget: " + ", ".join(never))
        return "; ".join(parts)
    if all(b == 0 for b in biases):
        return "identical pixels: relMSE exactly 0 at convergence, curves on top of each other"
    if not any(c["bias_significant"] for c in conv):
        return (f"agrees within Monte Carlo noise (max relMSE {max(biases):.2g} <= 3x the "
                f"noise floor)")
    xs = [p["x"] for p in pairs]
    if len(pairs) > 1 and all(x is not None for x in xs):
        lo, hi = int(np.argmin(biases)), int(np.argmax(biases))
        text = (f"bias relMSE {biases[lo]:.2g} at {group['sweep']}={xs[lo]:g} to "
                f"{biases[hi]:.2g} at {group['sweep']}={xs[hi]:g}")
    else:
        text = f"bias relMSE {biases[0]:.2g}"
    ok = [p["x"] if p["x"] is not None else p["name"] for p, b in zip(pairs, biases, strict=True)
          if b < TARGET]
    if not ok:
        text += "; never reaches 1% relMSE (the bias floor alone is above it)"
    elif len(ok) < len(pairs):
        text += f"; reaches 1% relMSE only at {group['sweep'] or ''} " + ", ".join(
            f"{x:g}" if isinstance(x, float) else str(x) for x in ok)
    else:
        t = max(c["time_to_target"] or math.inf for c in conv)
        text += f"; reaches 1% relMSE within {_fmt_t(t if math.isfinite(t) else None)}"
    stops = [c["time_stops_improving"] for c in conv if c["time_stops_improving"]]
    if stops:
        span = (_fmt_t(min(stops)) if min(stops) == max(stops)
                else f"{_fmt_t(min(stops))}-{_fmt_t(max(stops))}")
        text += f"; stops improving after {span}"
    return text


def summary_rows(sections: list[dict]) -> list[dict]:
    rows = []
    for sec in sections:
        for g in sec["groups"]:
            conv = [p["convergence"] for p in g["pairs"]]
            biases = [c["bias"] for c in conv]
            times = [c["time_to_target"] for c in conv]
            rows.append({
                "experiment": sec["name"], "group": g["name"], "title": g["title"],
                "bias_min": min(biases), "bias_max": max(biases),
                # a sweep reaches 1% when its slowest step does; a set of strategies
                # when its fastest one does (the rule stated under the summary table)
                "time_to_1pct": (min((t for t in times if t is not None), default=None)
                                 if g["overlay"] else
                                 None if any(t is None for t in times) else max(times)),
                "time_to_1pct_all": times,
                "finding": finding(g),
            })
    return rows


# --------------------------------------------------------------------- I/O


def header_info(budget_name: str) -> dict:
    import drjit as dr
    import mitsuba as mi

    import mi_local

    llvm = dr.detail.llvm_version()
    cpu = platform.processor() or platform.machine()
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    return {"mitsuba": mi.__version__, "drjit": dr.__version__,
            "llvm": ".".join(map(str, llvm)) if llvm else "none",
            "mi_local": mi_local.__version__, "variant": mi.variant(), "cpu": cpu,
            "cores": os.cpu_count(), "threads": dr.thread_count(), "python":
            platform.python_version(), "date": time.strftime("%Y-%m-%d %H:%M:%S %Z"),
            "budget": budget_name}


def write_section_json(out_dir: Path, section: dict) -> None:
    from mi_local.study.runner import dump_json

    io.write_text(Path(out_dir) / "sections" / f"{section['name']}.json", dump_json(section))


def write_report(out_dir: Path, sections: list[dict], header: dict) -> Path:
    """Write ``report.html`` and ``results.json``; returns the HTML path."""
    from mi_local.study.runner import dump_json

    out_dir = Path(out_dir)
    summary = summary_rows(sections)
    io.write_text(out_dir / "results.json", dump_json(
        {"header": header, "summary": summary, "experiments": sections}))
    colorbar_png(out_dir)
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
    """Physical / empirical render time of the converged images (same spp)."""
    t = p["converged_seconds"]
    return f"{t['reference'] / t['empirical']:.2f}x" if t["empirical"] > 0 else "-"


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
        rows.append([html.escape(p["name"]), _g(m["relmse"]), _g(c["noise_floor"]),
                     _g(m.get("flip")), _g(m["mape"]), md, _g(c["slope_own"]),
                     _g(c["slope_phys"]), _fmt_t(c["time_stops_improving"]),
                     _fmt_t(c["time_to_target"]) + (" (extrap.)" if
                                                    c["time_to_target_extrapolated"] else ""),
                     _fmt_t(c["time_to_target_ref"]), _speed(p)])
    parts.append(_table(["pair", "relMSE (bias)", "noise floor", "FLIP", "MAPE",
                         "mean diff R,G,B ± s.e.", "slope (a)", "slope (b)",
                         "stops improving", "emp. to 1%", "phys. to 1%",
                         "speed-up at equal spp"], rows))
    parts.append(_images_html(g))
    for fig in g["figures"]:
        parts.append(_figure(fig))
    det = []
    for p in g["pairs"]:
        c = p["convergence"]
        rows = [[_fmt_t(r["time"]), r["ref_spp"], _g(r["ref_relmse"]), _g(r["emp_spp"]),
                 _g(r["emp_relmse"]) + (" *" if r["emp_extrapolated"] else ""), r["winner"]]
                for r in c["equal_time"]]
        det.append(f"<p><b>{html.escape(p['name'])}</b> ({html.escape(p['empirical'])} vs "
                   f"{html.escape(p['reference'])}; params {html.escape(str(p['params_empirical']))}"
                   f" / {html.escape(str(p['params_reference']))})</p>")
        det.append(_table(["time budget", "phys. spp", "phys. relMSE", "emp. spp",
                           "emp. relMSE vs phys.", "lower error"], rows))
    parts.append("<details><summary>Equal-time tables (relMSE against the physical "
                 "converged image; * extrapolated along the fitted slope)</summary>"
                 + "\n".join(det) + "</details>")
    return "\n".join(parts)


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
    return ("<div class='grid'>" + "".join(cells) + "</div><p class='meta'>Per column: the "
            "empirical and the physical model at convergence, and their per-pixel relMSE "
            "(colour scale at the top of the report).</p>")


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
           "<i>Bias</i> is the relMSE between the two models' converged images; the noise floor "
           "is what the converged images' own noise contributes (a bias below 3x the floor is "
           "not significant). Times are render times with the one-off kernel compilation "
           "excluded (reported per setup at the end of each section). All numbers are in "
           "<a href='results.json'>results.json</a>.</p>",
           f"<p class='meta'>Error maps: <img src='{ERR_BAR}' alt='colour scale' "
           "style='height:40px;vertical-align:middle;border:0'></p>",
           "<h2>Summary</h2>"]
    rows = [[html.escape(r["experiment"]), html.escape(r["title"]),
             _g(r["bias_min"]) if r["bias_min"] == r["bias_max"]
             else f"{_g(r['bias_min'])} - {_g(r['bias_max'])}",
             _fmt_t(r["time_to_1pct"]), html.escape(r["finding"])] for r in summary]
    out.append(_table(["experiment", "pair", "bias (relMSE at convergence)",
                       "time to 1% relMSE", "finding"], rows, left={0, 1, 4}))
    out.append("<p class='meta'>Time to 1%: for a sweep, the slowest step (never when any step's "
               "bias floor is above 1%); for a set of sampling strategies, the fastest one.</p>")
    for sec in sections:
        out.append(f"<h2 id='{html.escape(sec['name'])}'>{html.escape(sec['title'])}</h2>")
        out.append(f"<p>{html.escape(sec['description'])}</p>")
        for g in sec["groups"]:
            out.append(_group_html(g))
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
        comp = ", ".join(f"{html.escape(k)} {_fmt_t(v)}" for k, v in sec["compile_seconds"].items()
                         if v is not None)
        out.append(f"<p class='meta'>{sec['renders']} renders; section wall time "
                   f"{_fmt_t(sec['wall_seconds'])}; compile time per setup (apart from render "
                   f"times): {comp or 'all cached'}.</p>")
    out.append("</body></html>")
    return "\n".join(out)


def _mapping_html(m: dict) -> str:
    keys = list(m["fits"])
    rows = []
    for i, p in enumerate(m["p"]):
        rows.append([_g(p), _g(m["walter"][i])] + [
            f"{m['fits'][k]['alpha'][i]:.4g} ({m['fits'][k]['alpha'][i] / m['walter'][i]:.2f}x)"
            for k in keys])
    parts = ["<h3>Exponent to roughness</h3>",
             f"<p>Least squares in BRDF space, cube-root-weighted L2 (Ngan et al. 2005) over "
             f"{m['n_directions']} direction pairs of a Rusinkiewicz grid {m['grid']} "
             f"(theta_i, theta_o &le; 80&deg;), {m['n_alpha']} alphas per distribution, "
             f"against F = 1 roughconductor. Table as CSV: <a href='{html.escape(m['csv'])}'>"
             f"{html.escape(m['csv'])}</a>.</p>",
             "<p>Why the fit need not equal Walter's sqrt(2/(p+2)): Walter matches the "
             "Blinn-Phong <i>distribution</i> of half vectors to Beckmann's D(h). A fit of whole "
             "BRDFs also sees the microfacet factor G / (4 cos_i cos_o) and the coupling of a "
             "microfacet lobe's height to its width (D ~ 1/alpha^2), which pull the fitted alpha "
             "up; Phong's lobe around the mirror direction is about twice as narrow in theta_h "
             "(cos^p(2 theta_h) at normal incidence), which pulls it down.</p>"]
    parts.extend(_figure(f) for f in m["figures"])
    parts.append(_table(["p", "Walter alpha"] + [f"fit {k} (vs Walter)" for k in keys], rows))
    return "\n".join(parts)


def load_sections(out_dir: Path, names: list[str]) -> list[dict]:
    return [json.loads((Path(out_dir) / "sections" / f"{n}.json").read_text()) for n in names]
