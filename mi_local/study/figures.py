"""The files a report section shows: PNG figures (matplotlib, headless) and the
mapping CSV. :func:`draw` turns a :class:`~mi_local.study.runner.Measured` into
them and records their paths, relative to the report folder, in its section.
"""

from __future__ import annotations

import math
import os
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from mi_local import io, metrics
from mi_local.study import brdf
from mi_local.study.convergence import TARGET
from mi_local.study.runner import Measured


def draw(measured: Measured, out_dir: Path) -> dict:
    """Write the section's figures under ``out_dir/NAME/``; returns the section with
    their paths added."""
    exp, section = measured.experiment, measured.section
    fig_dir = Path(out_dir) / exp.name
    for group, out in zip(exp.groups, section["groups"], strict=True):
        same = measured.equal_time.get(group.name) or [(None, None)] * len(group.pairs)
        shown = [(pair, {"numbers": numbers, "emp": emp, "ref": ref, "emp_t": et, "ref_t": rt})
                 for pair, numbers, (emp, ref), (et, rt) in zip(
                     group.pairs, out["pairs"], measured.converged[group.name], same,
                     strict=True)]
        out["images"], out["figures"] = group_figures(fig_dir, group, shown, measured.budget)
    for plots, out in zip(exp.brdf, section["brdf"], strict=True):
        out["figures"] = brdf_figures(fig_dir, plots, measured.slices[plots.name], out["albedo"])
    for k, table in enumerate(section.get("tables", [])):
        table["figures"] = []
        for i, (caption, rgb) in enumerate(measured.table_images.get(table["name"], {}).items()):
            path = fig_dir / f"table_{k}_{i}.png"
            io.write_png(path, rgb)
            table["figures"].append({"path": _rel(path, Path(out_dir)), "caption": caption})
    if "mapping" in section:
        mapping = section["mapping"]
        csv_path = fig_dir / "exponent_to_alpha.csv"
        io.write_text(csv_path, brdf.mapping_csv(mapping))
        section["mapping"] = {**mapping, "csv": _rel(csv_path, Path(out_dir)),
                              "figures": mapping_figure(fig_dir, mapping)}
    return section


def _plt():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _save(fig, path: Path, margins: dict | None = None) -> None:
    """Write ``fig``; ``margins`` (``subplots_adjust`` fractions) instead of
    ``tight_layout``, which measures every log tick label and costs seconds a figure."""
    import warnings

    if margins is not None:
        fig.subplots_adjust(**margins)
    else:
        with warnings.catch_warnings():  # polar panels cannot always be tightened; harmless
            warnings.simplefilter("ignore", UserWarning)
            fig.tight_layout()
    with io.atomic_path(path, suffix=".png") as tmp:
        fig.savefig(tmp, dpi=110, format="png")  # legible at the printed size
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
        entry = {"head": head, "empirical": pair.empirical.label,
                 "reference": pair.reference.label,
                 "relmse": r["numbers"]["metrics"]["relmse"],
                 **{role: _rel(Path(f"{stem}_{role[:3]}.png"), out_dir)
                    for role in ("emp", "ref", "err")}}
        if r.get("emp_t") is not None:  # the two models after the same render time
            io.write_png(f"{stem}_emp_t.png", r["emp_t"])
            io.write_png(f"{stem}_ref_t.png", r["ref_t"])
            entry["equal_time"] = {"emp": _rel(Path(f"{stem}_emp_t.png"), out_dir),
                                   "ref": _rel(Path(f"{stem}_ref_t.png"), out_dir),
                                   **r["numbers"]["convergence"]["equal_time_image"]}
        images.append(entry)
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
    rows_ = 1 if group.overlay else math.ceil(n / min(n, 4))
    width = fig.get_size_inches()[0]  # margins in inches: the log tick labels need ~0.7 in
    _save(fig, path, {"left": 0.75 / width, "right": 1 - 0.1 / width,
                      "bottom": 0.17 / rows_, "top": 1 - 0.08 / rows_, "wspace": 0.28,
                      "hspace": 0.45})
    figs.append({"path": _rel(path, out_dir), "caption": (
        f"relMSE against cumulative render time of progressive ladders, spp = 1 ... "
        f"{budget.ladder_max} (compile time excluded), log-log; slopes by least squares on "
        f"spp >= 4, of relMSE against spp for (a) and the physical curve (about -1), against "
        f"time for (b); points: mean relMSE over the seeds (at least {budget.seeds}) "
        "with standard "
        "errors (vertical bars) at the median time with its min-max spread (horizontal bars); "
        "grey dashed: 1% relMSE.")})
    return images, figs


def brdf_figures(fig_dir: Path, plots, panels: list[dict], albedo: list[dict]) -> list[dict]:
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
    styles = ("k-", "k--", "k:")
    for (model, walter), style in zip(mapping["walter"].items(), styles, strict=False):
        ax.loglog(mapping["p"], walter, style, lw=2, label=f"Walter, {model}'s own")
    image = mapping.get("image_weighted")
    for name, fit in mapping["fits"].items():
        line, = ax.loglog(mapping["p"], fit["alpha"], "o-", ms=3, label=f"grid fit {name}")
        ax2.semilogx(mapping["p"], fit["residual"], "o-", ms=3, label=name)
        if image:
            ax.loglog(mapping["p"], image["fits"][name]["alpha"], "s:", ms=3,
                      color=line.get_color(), label=f"image-weighted fit {name}")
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
        "space over the direction grid (circles) and, where drawn, over the directions the "
        "experiment's image sees (squares), beside each model's own Walter mapping (black); "
        "the grid fit's residual at the optimum (right).")}]



def plot_convergence(ax, conv: dict, *, title: str = "", overlay_label: str | None = None,
         color=None, show_ref: bool = True) -> None:
    """Draw one pair's curves on ``ax`` (log-log), with bias floor and t*."""
    t_e, t_r = np.asarray(conv["time_emp"]), np.asarray(conv["time_ref"])

    def bars(t, lo, hi, err, se, fmt, **kw):
        xerr = [t - np.asarray(conv[lo]), np.asarray(conv[hi]) - t]
        ax.errorbar(t, conv[err], xerr=xerr, yerr=conv[se], fmt=fmt, ms=3, capsize=1.5,
                    elinewidth=0.7, **kw)

    if overlay_label is None:
        bars(t_e, "time_emp_low", "time_emp_high", "relmse_own", "relmse_own_se", "o-",
             label=f"(a) empirical vs own converged, slope {conv['slope_own_spp']:.2f} in spp")
        bars(t_e, "time_emp_low", "time_emp_high", "relmse_phys", "relmse_phys_se", "s--",
             label=f"(b) empirical vs physical, slope {conv['slope_phys']:.2f}")
    else:
        bars(t_e, "time_emp_low", "time_emp_high", "relmse_phys", "relmse_phys_se", "o-",
             color=color, label=f"{overlay_label}, slope {conv['slope_phys_spp']:.2f} in spp")
    if show_ref:
        bars(t_r, "time_ref_low", "time_ref_high", "relmse_ref", "relmse_ref_se", "^:",
             color="k" if overlay_label else None,
             label=f"physical vs own converged, slope {conv['slope_ref_spp']:.2f} in spp")
    ax.set_xscale("log")
    ax.set_yscale("log")
    bias = conv["bias"]
    if overlay_label is None:
        if bias > 0:
            ax.axhline(bias, color="r", lw=0.8, ls="-.", label=f"bias floor {bias:.2g}")
        else:
            ax.text(0.02, 0.04, "bias = 0 exactly", transform=ax.transAxes, fontsize=7)
        if conv["time_stops_improving"]:
            ax.axvline(conv["time_stops_improving"], color="r", lw=0.8, ls=":",
                       label=f"stops improving at {conv['time_stops_improving']:.2g} s")
    ax.axhline(TARGET, color="0.6", lw=0.6, ls="--")
    ax.set_xlabel("render time [s] (compile excluded)")
    ax.set_ylabel("relMSE")
    ax.set_title(title, fontsize=8)
    ax.legend(fontsize=7, loc="best")
    ax.grid(True, which="both", lw=0.3, alpha=0.5)
    from matplotlib.ticker import NullFormatter

    ax.xaxis.set_minor_formatter(NullFormatter())  # minor labels collide on short decades


def plot_slices(fig, panels: list[dict], incidences: Sequence[float]) -> None:
    """One polar panel per entry ``{"title", "curves": {theta_i: (to, emp, ref)}}``."""
    import matplotlib.pyplot as plt

    cols = min(len(panels), 3)
    rows = math.ceil(len(panels) / cols)
    colors = plt.cm.viridis(np.linspace(0, 0.9, len(incidences)))
    for k, panel in enumerate(panels):
        ax = fig.add_subplot(rows, cols, k + 1, projection="polar")
        ax.set_theta_zero_location("N")
        ax.set_thetamin(-90)
        ax.set_thetamax(90)
        peak = max(max(np.max(c[1]), np.max(c[2])) for c in panel["curves"].values()) or 1.0
        for color, ti in zip(colors, incidences, strict=True):
            to, emp, ref = panel["curves"][ti]
            ax.plot(np.radians(to), emp / peak, color=color, lw=1.2, label=f"{ti:g} deg")
            ax.plot(np.radians(to), ref / peak, color=color, lw=1.0, ls="--")
        ax.set_title(panel["title"], fontsize=8)
        ax.tick_params(labelsize=6)
        if k == 0:
            ax.legend(fontsize=6, loc="lower left", title="theta_i (solid: empirical, "
                      "dashed: physical)", title_fontsize=6)
