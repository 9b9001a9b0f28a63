"""The report folder: ``report.html``, ``results.json``, ``findings.md``.

Every number shown is read from the sections (plain data from
:mod:`mi_local.study.runner`, image, data and figure paths from
:mod:`mi_local.study.figures`); the summary findings are generated from those
numbers by :func:`finding`. :mod:`mi_local.study.page` lays the page out; this
module writes it with its static assets, colour maps and tables as CSV. Each
section is also kept as ``sections/NAME.json`` beside the report.
"""

from __future__ import annotations

import json
import math
import os
import platform
import shutil
import time
from pathlib import Path

import numpy as np

from mi_local import io
from mi_local.study import page, viewer
from mi_local.study.convergence import TARGET
from mi_local.study.figures import colorbar_png
from mi_local.study.page import MAPPINGS
from mi_local.study.page import fmt_g as _g
from mi_local.study.page import fmt_t as _fmt_t
from mi_local.versions import versions

# ----------------------------------------------------------------- findings


def mapping_finding(group: dict) -> str | None:
    """The bias under the best of the three roughness mappings, named (None: unmapped)."""
    pairs = [p for p in group["pairs"] if "mapping" in p]
    if not pairs:
        return None
    best = [p["mapping"]["best"] for p in pairs]
    names = sorted(set(best), key=best.index)
    who = (MAPPINGS[names[0]] + (" at every " + (group["sweep"] or "pair") if len(pairs) > 1
                                 else "") if len(names) == 1 else
           " or ".join(MAPPINGS[n] for n in names) + " (whichever is closer)")
    parts = []
    for key in ("walter", "brdf_fit", "image_fit"):
        b = [p["mapping"][key]["bias"] for p in pairs]
        parts.append(f"{MAPPINGS[key].replace('the ', '')} {_span(b)}")
    top = [p["mapping"][p["mapping"]["best"]]["bias"] for p in pairs]
    ok = sum(b < TARGET for b in top)
    verdict = ("within 1% relMSE everywhere" if ok == len(top) else "never within 1% relMSE"
               if ok == 0 else f"within 1% relMSE at {ok} of {len(top)}")
    return (f"best physical match: {who}, bias relMSE {_span(top)}, {verdict} "
            f"(bias by mapping: {', '.join(parts)})")


def _span(values: list[float]) -> str:
    lo, hi = min(values), max(values)
    return f"{lo:.2g}" if f"{lo:.2g}" == f"{hi:.2g}" else f"{lo:.2g}-{hi:.2g}"


def _speed_finding(group: dict) -> str:
    ratios = [p["speed_ratio"] for p in group["pairs"] if "speed_ratio" in p]
    if len(ratios) != 1:
        return ""
    r = ratios[0]
    return (f"; time ratio at equal spp {r['value']:.3f} [{r['low']:.3f}, {r['high']:.3f}]: "
            f"{r['verdict']}")


def finding(group: dict) -> str:
    """One sentence about a group, generated from its numbers."""
    mapped = mapping_finding(group)
    text = _finding(group)
    return f"{mapped}; at the BRDF-space fit: {text}" if mapped else text


def _finding(group: dict) -> str:
    pairs = group["pairs"]
    conv = [p["convergence"] for p in pairs]
    biases = [c["bias"] for c in conv]
    if group["overlay"]:
        times = [(c["time_to_target"], p["empirical"]) for c, p in zip(conv, pairs, strict=True)]
        reach = sorted((t, n) for t, n in times if t is not None)
        never = [n for t, n in times if t is None]
        if not reach:
            return "no strategy reaches 1% relMSE: " + ", ".join(never)
        # a strategy whose every equal-time row is a tie with the reference strategy is
        # not declared slower or faster than it, whatever its time to 1% says
        reference = pairs[0].get("reference", "the reference")
        tied = {p["empirical"] for c, p in zip(conv, pairs, strict=True)
                if p["empirical"] != reference and c.get("equal_time")
                and all(r["winner"] == "tie" for r in c["equal_time"])}
        extrapolated = {p["empirical"] for c, p in zip(conv, pairs, strict=True)
                        if c.get("time_to_target_extrapolated")}
        best_t, best = reach[0]
        parts = [f"{best} reaches 1% relMSE first ({_fmt_t(best_t)}"
                 + (", extrapolated" if best in extrapolated else "") + ")"]
        for t, n in reach[1:]:
            ratio = t / best_t
            parts.append(f"{n} {ratio:.2f}x its time" if ratio < 10 else
                         f"{n} {ratio:.3g}x its time")
            parts[-1] += ((" (extrapolated)" if n in extrapolated else "")
                          + (f" (a tie with {reference} at every equal time)" if n in tied
                             else ""))
        if never:
            parts.append("not converging at a usable rate within the budget: " + ", ".join(never))
        return "; ".join(parts)
    if all(b == 0 for b in biases):
        return ("identical pixels: relMSE exactly 0 at convergence, curves on top of each "
                "other" + _speed_finding(group))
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
        text += "; reaches 1% relMSE only at " + (f"{group['sweep']} " if group["sweep"]
                                                   else "") + ", ".join(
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
                "best_mapping": [p["mapping"]["best"] for p in g["pairs"] if "mapping" in p],
                "bias_best": [p["mapping"][p["mapping"]["best"]]["bias"] for p in g["pairs"]
                              if "mapping" in p],
                "finding": finding(g),
            })
    return rows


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


def findings_markdown(summary: list[dict], header: dict) -> str:
    """The summary as a Markdown table under a line naming the run (the README's
    "What the full report found" is this file of a ``--full`` run, copied)."""
    wall = header.get("wall_seconds")
    flag = (f"--{header['budget']}" if header["budget"] in ("quick", "full")
            else f"--budget {header['budget']}")
    lines = [f"From `mi-local report {flag}` run on {header['date']} "
             f"(mi_local {header['mi_local']}, Mitsuba {header['mitsuba']}, drjit "
             f"{header['drjit']}, LLVM {header['llvm']}, {header['variant']}; {header['cpu']}, "
             f"{header['cores']} cores, {header['threads']} drjit threads"
             + (f"; {wall / 60:.1f} minutes" if wall else "") + "). Bias: the relMSE "
             "between the pair's converged images (at the BRDF-space fit where the "
             "roughness is mapped), over the group's pairs.", "",
             "| comparison | bias (relMSE) | finding |", "|---|---|---|"]
    for row in summary:
        lo, hi = row["bias_min"], row["bias_max"]
        bias = _g(lo) if _g(lo) == _g(hi) else f"{_g(lo)} - {_g(hi)}"
        text = row["finding"].replace("|", "/")
        lines.append(f"| `{row['experiment']}`: {row['title'].replace('|', '/')} | {bias} "
                     f"| {text} |")
    return "\n".join(lines) + "\n"


def write_report(out_dir: Path, sections: list[dict], header: dict) -> Path:
    """Write ``report.html`` (with its assets and each table as CSV under ``tables/``),
    ``results.json`` and ``findings.md`` (the summary as Markdown); returns the HTML path."""
    out_dir = Path(out_dir)
    summary = summary_rows(sections)
    io.write_json(out_dir / "results.json",
                  {"header": header, "summary": summary, "experiments": sections})
    colorbar_png(out_dir)
    io.write_text(out_dir / "findings.md", findings_markdown(summary, header))
    copy_assets(out_dir)
    layout = page.Page(finding)
    scripts = [im["data"] for sec in sections for g in sec["groups"]
               for im in g.get("images", []) if "data" in im]
    text = layout.render(sections, header, summary, scripts)
    for rel, table in layout.csv.items():
        io.write_text(out_dir / rel, table)
    io.write_text(out_dir / "report.html", text)
    return out_dir / "report.html"


def copy_assets(out_dir: Path) -> None:
    """The page's static files (``mi_local/study/assets``) and its colour maps."""
    import importlib.resources

    assets = importlib.resources.files("mi_local.study") / "assets"
    for name in page.ASSETS:
        with importlib.resources.as_file(assets / name) as src, \
                io.atomic_path(Path(out_dir) / name, suffix=Path(name).suffix) as tmp:
            shutil.copyfile(src, tmp)
    io.write_text(Path(out_dir) / page.COLORMAPS, viewer.colormaps_js())


def load_sections(out_dir: Path, names: list[str]) -> list[dict]:
    return [json.loads((Path(out_dir) / "sections" / f"{n}.json").read_text()) for n in names]
