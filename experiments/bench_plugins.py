"""Plugin benchmark: each mi_local plugin beside its nearest Mitsuba built-in.

    python experiments/bench_plugins.py [--spp 64] [--res 256] [--repeats 5] [--markdown]

Both members of a pair render the same scene at the same spp in this one run,
interleaved (A B A B ...) so that machine load affects both alike; the table
gives the fastest warm render of each (kernel cached), their ratio, and the
one-off tracing + compilation time apart. Goals: lambert / diffuse <= 1.05 and
phong (k_s = 0) / diffuse <= 1.05.
"""

from __future__ import annotations

import argparse
import importlib
import math
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import mi_local

SCENES = Path(__file__).resolve().parent.parent / "scenes"
if not SCENES.is_dir():  # installed package: scenes live in mi_local.scenes
    import mi_local.scenes as _s

    SCENES = Path(_s.__file__).parent


@dataclass
class Pair:
    label: str
    ours: Callable[[], object]  # () -> mi.Scene
    builtin: Callable[[], object]
    ours_name: str
    builtin_name: str
    goal: float | None = None


def preview(bsdf: str, res: int, **defines) -> Callable[[], object]:
    import mitsuba as mi

    def load():
        return mi.load_file(str(SCENES / "material_preview.xml"), bsdf=bsdf, res=str(res),
                            **{k: str(v) for k, v in defines.items()})
    return load


def preview_material(material: dict, res: int, **defines) -> Callable[[], object]:
    """The preview scene with its material replaced through a dict (any parameters)."""
    return lambda: _with_material(material, res, defines)


def _with_material(material: dict, res: int, defines: dict):
    """The preview XML with its $bsdf line replaced by ``material`` and its parameters."""
    import mitsuba as mi

    xml = (SCENES / "material_preview.xml").read_text()
    start = xml.index('<bsdf type="$bsdf" id="material"/>')
    params = "".join(_xml_param(k, v) for k, v in material.items() if k != "type")
    xml = (xml[:start] + f'<bsdf type="{material["type"]}" id="material">{params}</bsdf>'
           + xml[start + len('<bsdf type="$bsdf" id="material"/>'):])
    xml = xml.replace('<default name="bsdf" value="phong"/>', "")
    return mi.load_string(xml, res=str(res), **{k: str(v) for k, v in defines.items()})


def _xml_param(name: str, value) -> str:
    if isinstance(value, str):
        return f'<string name="{name}" value="{value}"/>'
    return f'<float name="{name}" value="{value}"/>'


def reflection_pairs(res: int, p: float = 100.0) -> list[Pair]:
    alpha = math.sqrt(2.0 / (p + 2.0))
    return [
        Pair("lambert vs diffuse", preview("lambert", res), preview("diffuse", res),
             "lambert", "diffuse", goal=1.05),
        Pair("phong (k_s = 0) vs diffuse",
             preview_material({"type": "phong", "specular_reflectance": 0.0}, res),
             preview("diffuse", res), "phong k_s=0", "diffuse", goal=1.05),
        Pair(f"phong vs roughplastic (beckmann, alpha={alpha:.3f})",
             preview_material({"type": "phong", "exponent": p}, res),
             preview_material({"type": "roughplastic", "distribution": "beckmann",
                               "alpha": alpha}, res),
             f"phong p={p:g}", "roughplastic"),
        Pair(f"blinnphong vs roughconductor (beckmann, alpha={alpha:.3f})",
             preview_material({"type": "blinnphong", "exponent": p,
                               "diffuse_reflectance": 0.0, "specular_reflectance": 1.0}, res),
             preview_material({"type": "roughconductor", "distribution": "beckmann",
                               "alpha": alpha, "material": "none"}, res),
             f"blinnphong p={p:g}", "roughconductor"),
    ]


def extra_pairs(res: int) -> list[Pair]:
    """Pairs contributed by the other plugin families (experiments/_bench_*_cases.py)."""
    import mitsuba as mi

    pairs = []
    for module_name in ("_bench_dielectric_cases", "_bench_lights_cases"):
        try:
            module = importlib.import_module(module_name)
        except ImportError:
            continue
        for case in module.bench_cases(res=res):
            pairs.append(Pair(case["label"],
                              lambda d=case["ours"]: mi.load_dict(d),
                              lambda d=case["builtin"]: mi.load_dict(d),
                              case["ours_name"], case["builtin_name"], case.get("goal")))
    return pairs


def measure(pairs: list[Pair], spp: int, repeats: int, log=print) -> list[dict]:
    from mi_local.render import timed_render

    rows = []
    for pair in pairs:
        scenes = {"ours": pair.ours(), "builtin": pair.builtin()}
        best = {"ours": math.inf, "builtin": math.inf}
        compile_s = {}
        for key, scene in scenes.items():  # trace + compile once, apart from the timing
            _, _, compile_s[key] = timed_render(scene, 1, repeats=1)
        for _ in range(repeats):
            for key, scene in scenes.items():
                _, seconds, _ = timed_render(scene, spp, repeats=1)
                best[key] = min(best[key], seconds)
        ratio = best["ours"] / best["builtin"]
        row = {"pair": pair.label, "ours": pair.ours_name, "builtin": pair.builtin_name,
               "ours_s": best["ours"], "builtin_s": best["builtin"], "ratio": ratio,
               "ours_compile_s": compile_s["ours"], "builtin_compile_s": compile_s["builtin"],
               "goal": pair.goal, "meets_goal": None if pair.goal is None else ratio <= pair.goal}
        rows.append(row)
        log(f"  {pair.label}: {ratio:.3f}")
    return rows


def format_table(rows: list[dict], markdown: bool) -> str:
    head = ["pair", "mi_local (s)", "built-in (s)", "ratio", "goal", "compile ours / built-in (s)"]
    body = []
    for r in rows:
        goal = "" if r["goal"] is None else f"<= {r['goal']:.2f} " + (
            "met" if r["meets_goal"] else "MISSED")
        body.append([r["pair"], f"{r['ours_s']:.3f}",
                     f"{r['builtin_s']:.3f}", f"{r['ratio']:.3f}", goal,
                     f"{r['ours_compile_s']:.2f} / {r['builtin_compile_s']:.2f}"])
    if markdown:
        lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
        lines += ["| " + " | ".join(row) + " |" for row in body]
        return "\n".join(lines)
    widths = [max(len(x) for x in col) for col in zip(head, *body)]
    fmt = "  ".join(f"{{:<{w}}}" for w in widths)
    return "\n".join([fmt.format(*head)] + [fmt.format(*row) for row in body])


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--spp", type=int, default=64)
    ap.add_argument("--res", type=int, default=256)
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--variant", default="llvm_ad_rgb")
    ap.add_argument("--markdown", action="store_true", help="print a Markdown table")
    args = ap.parse_args(argv)

    sys.path.insert(0, str(Path(__file__).resolve().parent))
    mi_local.register(args.variant)
    import drjit as dr
    import mitsuba as mi

    pairs = reflection_pairs(args.res) + extra_pairs(args.res)
    t0 = time.perf_counter()
    rows = measure(pairs, args.spp, args.repeats, log=lambda s: print(s, file=sys.stderr))
    llvm = ".".join(map(str, dr.detail.llvm_version()))
    print(f"# {args.res}x{args.res}, {args.spp} spp, best of {args.repeats} interleaved runs, "
          f"{mi.variant()}, mitsuba {mi.__version__}, drjit {dr.__version__}, LLVM {llvm}, "
          f"{dr.thread_count()} threads ({time.perf_counter() - t0:.0f} s)")
    print(format_table(rows, args.markdown))
    return 0 if all(r["meets_goal"] in (None, True) for r in rows) else 1


if __name__ == "__main__":
    sys.exit(main())
