"""The plugin benchmark: pairs of setups timed against each other, interleaved.

A benchmark declares :class:`~mi_local.study.spec.Pair` objects (empirical =
the mi_local plugin, reference = its nearest built-in; ``goal``: the largest
acceptable time ratio), loaded and rendered by a
:class:`~mi_local.study.execution.renderer.Renderer`. Every scene is loaded before the
first timing, so a missing plugin fails at once. Each pair is compiled first
(:meth:`~mi_local.study.execution.renderer.Renderer.compile`, its one-off cost reported
apart), then rendered A B A B ... (traced renders, timed after ``dr.sync_thread()``) so
that machine load affects both alike; the table gives the fastest warm render of each
and their ratio.
"""

from __future__ import annotations

import json
import math
import os
import resource
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable, Sequence
from pathlib import Path

from mi_local._cliutil import Parser, UsageError, add_debug_flag, run
from mi_local.io import write_json
from mi_local.render import timed
from mi_local.study.execution.renderer import Renderer
from mi_local.study.spec import Pair


def measure(pairs: Sequence[Pair], res: int, spp: int, repeats: int,
            log: Callable[[str], None] = print) -> list[dict]:
    """One row per pair: the fastest warm render of each side, their ratio, compile times."""
    r = Renderer(res=res)
    loaded = [(pair, r.load(pair.empirical), r.load(pair.reference)) for pair in pairs]
    rows = []
    for pair, ours, builtin in loaded:
        scenes = {"ours": ours, "builtin": builtin}
        compile_s = {key: r.compile(scene, spps=(spp,)) for key, scene in scenes.items()}
        best = {"ours": math.inf, "builtin": math.inf}
        for _ in range(repeats):
            for key, scene in scenes.items():
                best[key] = min(best[key], r.timed_once(scene, spp, 0)[1])
        ratio = best["ours"] / best["builtin"]
        # whitted's per-vertex (per-face) lighting pass, inside each render: shown apart
        pass_s = getattr(ours.integrator(), "vertex_pass_seconds", None)
        rows.append({"pair": pair.name, "ours": pair.empirical.label,
                     "builtin": pair.reference.label, "ours_s": best["ours"],
                     "builtin_s": best["builtin"], "ratio": ratio,
                     "ours_compile_s": compile_s["ours"],
                     "builtin_compile_s": compile_s["builtin"], "ours_pass_s": pass_s or None,
                     "goal": pair.goal,
                     "meets_goal": None if pair.goal is None else ratio <= pair.goal})
        log(f"  {pair.name}: {ratio:.3f}")
    return rows


def _step_seconds(r: Renderer, scene, key: str, spp: int, seed: int) -> float:
    """One optimisation step: the primal render with params, then the adjoint of
    the image mean into ``params[key]`` (evaluated and synchronised)."""
    import drjit as dr
    import mitsuba as mi

    params = mi.traverse(scene)

    def step() -> None:
        img = r.differentiable(scene, params, spp, seed)
        dr.backward(dr.mean(img, axis=None))
        dr.eval(dr.grad(params[key]))

    _, seconds = timed(step)
    dr.set_grad(params[key], 0.0)
    return seconds


def measure_steps(steps: Sequence[tuple[Pair, str, str]], res: int, spp: int, repeats: int,
                  log: Callable[[str], None] = print) -> list[dict]:
    """One row per (pair, our parameter key, the built-in's key): the fastest
    optimisation step (primal + adjoint) over the fastest primal render at equal
    spp, for each side, and the ratio of the two ratios (goal: ``pair.goal``)."""
    import drjit as dr
    import mitsuba as mi

    r = Renderer(res=res)
    rows = []
    for pair, key_ours, key_builtin in steps:
        sides = {"ours": (r.load(pair.empirical), key_ours),
                 "builtin": (r.load(pair.reference), key_builtin)}
        for scene, key in sides.values():
            params = mi.traverse(scene)
            dr.enable_grad(params[key])
            params.update()
            r.compile(scene)
            _step_seconds(r, scene, key, 1, 0)  # traces and compiles the adjoint pass
        best = {f"{side}_{kind}": math.inf for side in sides for kind in ("primal", "step")}
        for i in range(repeats):
            for side, (scene, key) in sides.items():
                best[f"{side}_primal"] = min(best[f"{side}_primal"],
                                             r.timed_once(scene, spp, i)[1])
                best[f"{side}_step"] = min(best[f"{side}_step"],
                                           _step_seconds(r, scene, key, spp, i))
        ours = best["ours_step"] / best["ours_primal"]
        builtin = best["builtin_step"] / best["builtin_primal"]
        relative = ours / builtin
        rows.append({"pair": pair.name, **best, "ours_ratio": ours, "builtin_ratio": builtin,
                     "relative": relative, "goal": pair.goal,
                     "meets_goal": None if pair.goal is None else relative <= pair.goal})
        log(f"  {pair.name}: step / primal {ours:.3f} vs {builtin:.3f}")
    return rows


def format_step_table(rows: Sequence[dict], markdown: bool) -> str:
    head = ["optimisation step (primal + adjoint) vs primal", "mi_local step / primal (s)",
            "ratio", "built-in step / primal (s)", "ratio", "ours / built-in", "goal"]
    body = []
    for r in rows:
        goal = "" if r["goal"] is None else f"<= {r['goal']:.2f} " + (
            "met" if r["meets_goal"] else "MISSED")
        body.append([r["pair"], f"{r['ours_step']:.3f} / {r['ours_primal']:.3f}",
                     f"{r['ours_ratio']:.3f}",
                     f"{r['builtin_step']:.3f} / {r['builtin_primal']:.3f}",
                     f"{r['builtin_ratio']:.3f}", f"{r['relative']:.3f}", goal])
    return _table(head, body, markdown)


def _table(head: list[str], body: list[list[str]], markdown: bool) -> str:
    if markdown:
        lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
        lines += ["| " + " | ".join(row) + " |" for row in body]
        return "\n".join(lines)
    widths = [max(len(x) for x in col) for col in zip(head, *body)]
    fmt = "  ".join(f"{{:<{w}}}" for w in widths)
    return "\n".join([fmt.format(*head)] + [fmt.format(*row) for row in body])


def format_table(rows: Sequence[dict], markdown: bool) -> str:
    head = ["pair", "mi_local (s)", "built-in (s)", "ratio", "goal", "compile ours / built-in (s)"]
    body = []
    for r in rows:
        goal = "" if r["goal"] is None else f"<= {r['goal']:.2f} " + (
            "met" if r["meets_goal"] else "MISSED")
        body.append([r["pair"], f"{r['ours_s']:.3f}", f"{r['builtin_s']:.3f}",
                     f"{r['ratio']:.3f}", goal,
                     f"{r['ours_compile_s']:.2f} / {r['builtin_compile_s']:.2f}"
                     + (f" (lighting pass {r['ours_pass_s'] * 1e3:.1f} ms per render)"
                        if r.get("ours_pass_s") else "")])
    return _table(head, body, markdown)


def bench_main(pairs: Callable[[int], list[Pair]], doc: str | None,
               argv: Sequence[str] | None = None,
               steps: Callable[[], list[tuple[Pair, str, str]]] | None = None) -> int:
    """The benchmark's command line: ``pairs(res)`` declares what it times, and
    ``steps()`` the optimisation steps (a pair and the two parameter keys).

    Exit status 1 when a pair or a step misses its goal."""
    parser = Parser(prog="bench_plugins.py", description=(doc or "").split("\n\n")[0])
    parser.add_argument("--spp", type=int, default=64)
    parser.add_argument("--res", type=int, default=256)
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--variant", default="llvm_ad_rgb")
    parser.add_argument("--markdown", action="store_true", help="print a Markdown table")
    parser.add_argument("--only-steps", action="store_true",
                        help="time the optimisation steps only")
    parser.add_argument("--only", nargs="+", metavar="TEXT", default=None,
                        help="time only the pairs whose name contains one of these texts "
                             "(and no optimisation step)")
    add_debug_flag(parser)
    parser.set_defaults(func=lambda args: _bench(pairs, args, steps))
    return run(parser, argv)


def _bench(pairs: Callable[[int], list[Pair]], args, steps=None) -> int:
    import drjit as dr
    import mitsuba as mi

    import mi_local
    from mi_local.versions import versions

    mi_local.register(args.variant)
    t0 = time.perf_counter()
    log = lambda s: print(s, file=sys.stderr)  # noqa: E731
    selected = pairs(args.res)
    if args.only:
        selected = [p for p in selected if any(text in p.name for text in args.only)]
        if not selected:
            raise UsageError(f"--only: no pair's name contains {' or '.join(args.only)!r}")
    rows = [] if args.only_steps else measure(selected, args.res, args.spp, args.repeats, log=log)
    step_rows = (measure_steps(steps(), args.res, args.spp, args.repeats, log=log)
                 if steps and not args.only else [])
    v = versions()
    print(f"# {args.res}x{args.res}, {args.spp} spp, best of {args.repeats} interleaved runs, "
          f"{mi.variant()}, mitsuba {v['mitsuba']}, drjit {v['drjit']}, LLVM {v['llvm']}, "
          f"{dr.thread_count()} threads ({time.perf_counter() - t0:.0f} s)")
    if rows:
        print(format_table(rows, args.markdown))
    if step_rows:
        print(format_step_table(step_rows, args.markdown))
    return 0 if all(r["meets_goal"] in (None, True) for r in rows + step_rows) else 1


# ------------------------------------------------ the cluster benchmark


def report_run(config: str, budget: str, only: list[str], root: Path,
               python: str | None = None) -> dict:
    """One ``mi-local report`` of ``python``'s mi_local (this interpreter's unless given)
    on an empty cache and an empty HOME, started in ``root`` (so that no checkout is on
    its path); its wall time and counts."""
    out, cache, home = root / config / "rep", root / config / "cache", root / config / "home"
    shutil.rmtree(root / config, ignore_errors=True)
    home.mkdir(parents=True)
    cmd = [python or sys.executable, "-m", "mi_local.cli", "report", "--budget", budget, "-q",
           "--out", str(out), "--cache", str(cache)]
    if only:
        cmd += ["--only", *only]
    if config != "in-process":
        n, t = config.split("x")
        cmd += ["--workers", n, "--threads-per-worker", t]
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.perf_counter()
    subprocess.run(cmd, check=True, cwd=root, env={**os.environ, "HOME": str(home)})
    wall = time.perf_counter() - t0
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    header = json.loads((out / "results.json").read_text())["header"]
    return {"config": config, "wall_seconds": wall, "cpu_seconds": cpu,
            "rendered": header["cache"]["rendered"], "report_seconds": header["wall_seconds"],
            "date": header["date"], "out": str(out)}


def cluster_bench_main(doc: str | None, argv: Sequence[str] | None = None) -> int:
    """The cluster benchmark's command line (``benchmarks/bench_cluster.py``)."""
    parser = Parser(prog="bench_cluster.py", description=(doc or "").split("\n\n")[0])
    parser.add_argument("--budget", default="quick", choices=("tiny", "quick", "full"))
    parser.add_argument("--only", nargs="+", default=[])
    parser.add_argument("--configs", nargs="+", default=["in-process", "2x1", "1x2"])
    parser.add_argument("--repeats", type=int, default=2)
    parser.add_argument("--units", type=int, default=300)
    parser.add_argument("--json", default=None,
                        help="also write the numbers here (after every run, atomically)")
    parser.add_argument("--keep", default=None, metavar="DIR",
                        help="keep each run's report in DIR/CONFIG-REPEAT (default: delete)")
    add_debug_flag(parser)
    parser.set_defaults(func=_bench_cluster)
    return run(parser, argv)


def _bench_cluster(args) -> int:
    from mi_local.study.execution import cluster
    root = Path(tempfile.mkdtemp(prefix="mi_local_bench_cluster_"))
    runs: list[dict] = []
    try:
        for rep in range(args.repeats):
            for config in args.configs:
                runs.append(report_run(config, args.budget, args.only, root))
                if args.keep:
                    kept = Path(args.keep) / f"{config}-{rep}"
                    shutil.rmtree(kept, ignore_errors=True)
                    shutil.copytree(runs[-1]["out"], kept)
                    runs[-1]["out"] = str(kept)
                print(f"{config}: {runs[-1]['wall_seconds']:.1f} s, load "
                      f"{os.getloadavg()[0]:.1f}", file=sys.stderr, flush=True)
                if args.json:
                    write_json(Path(args.json), {"runs": runs, "budget": args.budget,
                                                 "only": args.only, "complete": False})
    finally:
        shutil.rmtree(root, ignore_errors=True)
    rows = [min((r for r in runs if r["config"] == c), key=lambda r: r["wall_seconds"])
            for c in args.configs]
    over = cluster.unit_overhead(args.units)
    base = next((r["wall_seconds"] for r in rows if r["config"] == "in-process"), None)
    load = os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")
    print(f"| {args.budget} report{' --only ' + ' '.join(args.only) if args.only else ''} "
          f"| wall (s) | CPU (s) | renders | vs in-process |")
    print("|---|---|---|---|---|")
    for r in rows:
        name = r["config"] if r["config"] == "in-process" else \
            "--workers {} --threads-per-worker {}".format(*r["config"].split("x"))
        speed = f"{base / r['wall_seconds']:.2f}x" if base else "-"
        print(f"| {name} | {r['wall_seconds']:.1f} | {r['cpu_seconds']:.1f} | {r['rendered']} "
              f"| {speed} |")
    print(f"\nper render unit (1 worker x 1 thread, {args.units} units): latency "
          f"{over['latency'] * 1e3:.1f} ms, streamed {over['stream'] * 1e3:.2f} ms, the same work "
          f"in-process {over['in_process'] * 1e3:.3f} ms; {os.cpu_count()} cores, "
          f"load average {load:.1f} at the end")
    if args.json:
        write_json(Path(args.json), {"runs": runs, "rows": rows, "overhead": over, "load": load,
                                     "budget": args.budget, "only": args.only,
                                     "complete": True})
    return 0


# ------------------------------------------------- the report's time, by kind


#: the report as a user runs it (``mi-local report ...``), then the seconds by kind that
#: it spent (:data:`mi_local.render.SPENT`, filed per experiment) written to argv[1]
_SPLIT_PROBE = ("import json, sys\nfrom mi_local import render\nfrom mi_local.cli import main\n"
                "status = main(sys.argv[2:])\n"
                "open(sys.argv[1], 'w').write(json.dumps({'log': render.SPENT.log, "
                "'peaks': render.SPENT.peaks, 'items': render.SPENT.items}))\n"
                "raise SystemExit(status)")
#: the kinds of :class:`mi_local.render.Spent`, in the table's order
KINDS = ("render", "compile", "table", "figure")


def split_run(budget: str, only: list[str], root: Path, warm_home: Path | None = None) -> dict:
    """One ``mi-local report`` in its own process on an empty cache (and an empty HOME,
    so an empty kernel cache, unless ``warm_home``): its wall and CPU seconds, each
    experiment's wall seconds by kind and each plot file's (its build and save, in the
    order drawn: ``figures``)."""
    out, cache = root / "rep", root / "cache"
    home = warm_home or root / "home"
    home.mkdir(parents=True, exist_ok=True)
    split = root / "split.json"
    cmd = [sys.executable, "-c", _SPLIT_PROBE, str(split), "report", "--budget", budget, "-q",
           "--out", str(out), "--cache", str(cache)] + (["--only", *only] if only else [])
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.perf_counter()
    subprocess.run(cmd, check=True, env={**os.environ, "HOME": str(home)})
    wall = time.perf_counter() - t0
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    results = json.loads((out / "results.json").read_text())
    walls = {e["name"]: e["wall_seconds"] for e in results["experiments"]}
    rows = []
    probe = json.loads(split.read_text())
    for (name, spent), peak in zip(probe["log"], probe["peaks"], strict=True):
        exp_wall = walls.get(name)
        if exp_wall is None:  # what came before the first experiment
            continue
        rows.append({"experiment": name, "wall": exp_wall,
                     **{k: spent.get(k, 0.0) for k in KINDS},
                     "other": exp_wall - sum(spent.get(k, 0.0) for k in KINDS),
                     "peak_mib": peak})
    return {"wall": wall, "cpu": (after.ru_utime - before.ru_utime)
            + (after.ru_stime - before.ru_stime), "report_wall": results["header"]["wall_seconds"],
            "rows": rows, "figures": probe["items"], "load": os.getloadavg()[0],
            "peak_mib": after.ru_maxrss / 1024}


def format_split(run: dict) -> str:
    """The Markdown table of :func:`split_run`: per experiment and in all, each kind's
    seconds and the wall time over the render time."""
    head = ["experiment", "wall (s)", *(f"{k} (s)" for k in KINDS), "other (s)", "wall / render",
            "peak RSS so far (MiB)"]
    total = {k: sum(r[k] for r in run["rows"]) for k in ("wall", *KINDS, "other")}
    # the whole process: imports, plans and the page are the rest of its wall time
    whole = {**total, "experiment": "whole command", "wall": run["wall"],
             "other": total["other"] + run["wall"] - total["wall"], "peak_mib": run["peak_mib"]}
    body = [[r["experiment"], *(f"{r[k]:.1f}" for k in ("wall", *KINDS, "other")),
             f"{r['wall'] / r['render']:.2f}" if r["render"] > 0 else "-", f"{r['peak_mib']:.0f}"]
            for r in [*run["rows"], whole]]
    return _table(head, body, True)


def format_figures(run: dict, limit: float) -> str:
    """The Markdown table of each plot file :func:`split_run`'s report drew (its build and
    save: wall seconds and its thread's CPU seconds), slowest first, those over ``limit``
    seconds of wall time and those drawn twice marked."""
    names = [name for name, *_ in run["figures"]]
    body = [[name, f"{wall:.3f}", f"{cpu:.3f}", "over" if wall > limit and not
             name.startswith("(") else "", "twice" if names.count(name) > 1 else ""]
            for name, wall, cpu in sorted(run["figures"], key=lambda f: -f[1])]
    return _table(["figure (build + save)", "wall (s)", "CPU (s)", f"wall > {limit:g} s",
                   "drawn twice"], body, True)


def startup_times(runs: int, root: Path) -> dict[str, dict[str, float]]:
    """``mi-local --help`` and ``mi-local render`` (scenes/phong.xml at 8x8, 1 spp), each
    its own process, in turn ``runs`` times: median wall and CPU seconds, and for the
    render its start-up, the wall time less the render and compile seconds it writes."""
    from mi_local.io import read_exr
    from mi_local.study.resources import folder

    exr = root / "startup.exr"
    commands = {
        "mi-local --help": ["--help"],
        "mi-local render (8x8, 1 spp)": ["render", str(folder("scenes") / "phong.xml"), "-o",
                                         str(exr), "--spp", "1", "-D", "res=8", "-q"],
    }
    seen: dict[str, list[tuple[float, float, float]]] = {name: [] for name in commands}
    for _ in range(runs):
        for name, args in commands.items():
            before = resource.getrusage(resource.RUSAGE_CHILDREN)
            t0 = time.perf_counter()
            subprocess.run([sys.executable, "-m", "mi_local.cli", *args], check=True,
                           stdout=subprocess.DEVNULL)
            wall = time.perf_counter() - t0
            after = resource.getrusage(resource.RUSAGE_CHILDREN)
            cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
            work = 0.0
            if args[0] == "render":
                header = read_exr(exr)[1]
                work = float(header["render_seconds"]) + float(header["compile_seconds"])
            seen[name].append((wall, cpu, wall - work))
    med = lambda v: sorted(v)[len(v) // 2]  # noqa: E731
    return {name: {"wall": med([w for w, _, _ in v]), "cpu": med([c for _, c, _ in v]),
                   "startup": med([s for _, _, s in v])} for name, v in seen.items()}


def ab_runs(pairs: int, budget: str, only: list[str], against: str, root: Path
            ) -> list[dict]:
    """``pairs`` pairs of :func:`report_run`, this interpreter's mi_local against
    ``against``'s, alternated (this one first in even pairs, the other in odd ones)."""
    out = []
    for i in range(pairs):
        order = ("this", "other") if i % 2 == 0 else ("other", "this")
        got = {}
        for who in order:
            where = root / f"pair{i}-{who}"
            got[who] = report_run("in-process", budget, only, where,
                                  None if who == "this" else against)
            shutil.rmtree(where, ignore_errors=True)
        out.append({"first": order[0], **got})
    return out


def format_pairs(pairs: list[dict]) -> str:
    """The Markdown table of :func:`ab_runs` and its verdict: the median of the pairs'
    wall-time ratios (this / other) and their range; a range that holds 1 is a tie."""
    this, other = ([p[who] for p in pairs] for who in ("this", "other"))
    ratios = sorted(a["wall_seconds"] / b["wall_seconds"]
                    for a, b in zip(this, other, strict=True))
    body = [[str(i + 1), p["first"], f"{a['wall_seconds']:.1f}", f"{b['wall_seconds']:.1f}",
             f"{a['wall_seconds'] / b['wall_seconds']:.3f}",
             f"{a['cpu_seconds'] / b['cpu_seconds']:.3f}"]
            for i, (p, a, b) in enumerate(zip(pairs, this, other, strict=True))]
    lo, hi = ratios[0], ratios[-1]
    median = statistics.median(ratios)
    verdict = ("a tie (the range holds 1)" if lo <= 1.0 <= hi else
               "this one faster in every pair" if hi < 1.0 else "the other faster in every pair")
    return (_table(["pair", "first", "this (s)", "other (s)", "wall ratio", "CPU ratio"], body,
                   True)
            + "\n\n" + f"wall ratio this / other: median {median:.3f}, range {lo:.3f}-{hi:.3f} over "
            f"{len(pairs)} pairs: {verdict}")


def report_bench_main(doc: str | None, argv: Sequence[str] | None = None) -> int:
    """The report benchmark's command line (``benchmarks/bench_report.py``)."""
    parser = Parser(prog="bench_report.py", description=(doc or "").split("\n\n")[0])
    parser.add_argument("--budget", default="quick", choices=("tiny", "quick", "full"))
    parser.add_argument("--only", nargs="+", default=[])
    parser.add_argument("--warm", action="store_true", help="keep one HOME (the kernel "
                        "cache) for the run, warmed by a first run that is not shown")
    parser.add_argument("--startup", type=int, default=0, metavar="N", help="also time "
                        "mi-local --help and mi-local render N times each, in turn")
    parser.add_argument("--json", default=None, help="also write the numbers here")
    parser.add_argument("--keep", default=None, metavar="DIR", help="keep the timed run's "
                        "report in DIR (e.g. to compare its results.json; default: delete)")
    parser.add_argument("--figures", type=float, default=None, metavar="S", help="also "
                        "list each plot file's build and save, marking those over S seconds "
                        "and any drawn twice")
    parser.add_argument("--against", default=None, metavar="PYTHON", help="instead, time "
                        "this install's report against the mi_local of another interpreter "
                        "(a venv with another commit installed, not editable), alternated")
    parser.add_argument("--pairs", type=int, default=5, help="pairs of runs for --against")
    add_debug_flag(parser)
    parser.set_defaults(func=_bench_report)
    return run(parser, argv)


def _bench_report(args) -> int:
    root = Path(tempfile.mkdtemp(prefix="mi_local_bench_report_"))
    if args.against:
        try:
            pairs = ab_runs(args.pairs, args.budget, args.only, args.against, root)
        finally:
            shutil.rmtree(root, ignore_errors=True)
        print(format_pairs(pairs))
        print(f"\n{args.budget} report{' --only ' + ' '.join(args.only) if args.only else ''},"
              f" cold, each run in its own process: this = {sys.executable}, other = "
              f"{args.against}; {os.cpu_count()} cores")
        if args.json:
            write_json(Path(args.json), {"pairs": pairs, "budget": args.budget,
                                         "only": args.only, "against": args.against})
        return 0
    try:
        startup = startup_times(args.startup, root) if args.startup else {}
        home = None
        if args.warm:
            home = root / "home"
            split_run(args.budget, args.only, root / "warm-up", home)
        result = split_run(args.budget, args.only, root / "run", home)
        if args.keep:
            shutil.rmtree(args.keep, ignore_errors=True)
            shutil.copytree(root / "run" / "rep", args.keep)
    finally:
        shutil.rmtree(root, ignore_errors=True)
    print(format_split(result))
    print(f"\n{args.budget} report{' --only ' + ' '.join(args.only) if args.only else ''}, "
          f"{'warm' if args.warm else 'cold'} kernel cache, empty render cache: "
          f"{result['wall']:.1f} s wall, {result['cpu']:.1f} s CPU; {os.cpu_count()} cores, "
          f"load average {result['load']:.1f} at the end. render: timed renders (after "
          "dr.sync_thread); compile: warm_up (tracing, compiling, two renders per pass kernel); table: "
          "a table's own renders and numbers; figure: images, viewer data and plots; other: "
          "the rest of the experiment (scene loading, metrics, BRDF slices, the cache)")
    if args.figures is not None:
        print("\n" + format_figures(result, args.figures))
    if startup:
        print(f"\n| command ({args.startup} runs each, in turn; medians) | wall (s) | CPU (s) "
              "| wall less its render and compile (s) |\n|---|---|---|---|")
        for name, t in startup.items():
            print(f"| {name} | {t['wall']:.2f} | {t['cpu']:.2f} | {t['startup']:.2f} |")
    if args.json:
        write_json(Path(args.json), {**result, "budget": args.budget, "only": args.only,
                                     "warm": args.warm, "startup": startup})
    return 0


# ------------------------------------------------- a render's fixed cost


def render_costs(res: int, spps: Sequence[int], repeats: int) -> list[dict]:
    """Per material of the report's preview scene and spp: the median wall and CPU
    milliseconds of one render, traced (``mi.render`` as the timed passes call it) and
    replayed from its ``dr.freeze`` recording (as the untimed renders of a held scene),
    interleaved render by render; the pixels of the two compared at every render."""
    import numpy as np

    from mi_local.study.execution.renderer import Renderer
    from mi_local.study.spec import Setup

    materials = {"phong (Python)": {"type": "phong", "exponent": 50.0},
                 "roughconductor (C++)": {"type": "roughconductor", "alpha": 0.1,
                                          "material": "none"}}
    med = lambda v: float(np.median(v)) * 1e3  # noqa: E731
    rows = []
    for label, material in materials.items():
        r = Renderer(res=res, freeze=True)
        job = type("Job", (), {"setup": Setup(label, overrides={"material": material}),
                               "structure_key": label, "experiment": "bench",
                               "traverse": ()})()
        scene = r.ready(job)
        for spp in spps:
            r.once(scene, spp, 0)  # records the frozen kernels at this spp
            seen: dict[str, list[tuple[float, float]]] = {"traced": [], "frozen": []}
            same = True
            for i in range(repeats):
                for path in seen:
                    w0, c0 = time.perf_counter(), time.process_time()
                    img = (r.timed_once(scene, spp, i)[0] if path == "traced"
                           else r.once(scene, spp, i))
                    seen[path].append((time.perf_counter() - w0, time.process_time() - c0))
                    if path == "traced":
                        traced_img = img
                    else:
                        same &= bool(np.array_equal(img, traced_img))
            rows.append({"material": label, "spp": spp, "same_pixels": same, **{
                f"{path}_{kind}_ms": med([t[k] for t in v]) for path, v in seen.items()
                for k, kind in enumerate(("wall", "cpu"))}})
    return rows


def render_cost_main(doc: str | None, argv: Sequence[str] | None = None) -> int:
    """The render-cost benchmark's command line (``benchmarks/bench_render.py``)."""
    parser = Parser(prog="bench_render.py", description=(doc or "").split("\n\n")[0])
    parser.add_argument("--res", type=int, default=64)
    parser.add_argument("--spp", type=int, nargs="+", default=[1, 4, 16])
    parser.add_argument("--repeats", type=int, default=30)
    parser.add_argument("--variant", default="llvm_ad_rgb")
    add_debug_flag(parser)
    parser.set_defaults(func=_bench_render)
    return run(parser, argv)


def _bench_render(args) -> int:
    import mi_local

    mi_local.register(args.variant)
    rows = render_costs(args.res, args.spp, args.repeats)
    head = ["material", "spp", "traced wall / CPU (ms)", "frozen wall / CPU (ms)",
            "tracing saved, wall / CPU (ms)", "same pixels"]
    body = [[r["material"], str(r["spp"]), f"{r['traced_wall_ms']:.1f} / {r['traced_cpu_ms']:.1f}",
             f"{r['frozen_wall_ms']:.1f} / {r['frozen_cpu_ms']:.1f}",
             f"{r['traced_wall_ms'] - r['frozen_wall_ms']:.1f} / "
             f"{r['traced_cpu_ms'] - r['frozen_cpu_ms']:.1f}", str(r["same_pixels"])]
            for r in rows]
    print(f"# {args.res}x{args.res}, medians of {args.repeats} interleaved renders, "
          f"{os.cpu_count()} cores, load average {os.getloadavg()[0]:.1f}")
    print(_table(head, body, True))
    return 0 if all(r["same_pixels"] for r in rows) else 1
