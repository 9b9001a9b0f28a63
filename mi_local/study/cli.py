"""``mi-local report``: run the experiments and write the report.

    mi-local report [--quick|--full|--budget tiny] [--out DIR] [--only NAME ...]
                    [--cache DIR] [--no-cache] [--threads N] [-q]

Experiments are the modules of the ``mi_local.experiments`` package (the
repository's ``experiments/`` folder); names starting with ``_`` or ``bench``
are skipped. Each module defines ``spec(budget) -> Experiment`` and may set
``ORDER`` (its place in the report). ``python experiments/NAME.py [options]``
runs one experiment through :func:`experiment_main` with the same options.
"""

from __future__ import annotations

import argparse
import importlib
import pkgutil
import sys
import time
from collections.abc import Sequence
from pathlib import Path
from types import ModuleType

DEFAULT_OUT = "report"


def discover(names: Sequence[str] | None = None) -> list[ModuleType]:
    """The experiment modules, in report order (``ORDER``, then name)."""
    pkg = importlib.import_module("mi_local.experiments")
    found = {info.name for info in pkgutil.iter_modules(pkg.__path__)
             if not info.name.startswith(("_", "bench"))}
    if names:
        unknown = [n for n in names if n not in found]
        if unknown:
            from mi_local.cli import UsageError

            raise UsageError(f"--only: unknown experiment(s) {', '.join(unknown)}; "
                             f"available: {', '.join(sorted(found))}")
        found = set(names)
    modules = [importlib.import_module(f"mi_local.experiments.{n}") for n in found]
    return sorted(modules, key=lambda m: (getattr(m, "ORDER", 50), m.__name__))


def _add_options(p: argparse.ArgumentParser, default_out: str) -> None:
    mode = p.add_mutually_exclusive_group()
    mode.add_argument("--quick", dest="budget", action="store_const", const="quick",
                      help="small images and few spp: a first look, CI (default)")
    mode.add_argument("--full", dest="budget", action="store_const", const="full",
                      help="paper-quality budget; prints its time estimate first")
    mode.add_argument("--budget", dest="budget", choices=("tiny", "quick", "full"),
                      help="name the budget directly (tiny: for tests)")
    p.add_argument("--out", default=default_out, help=f"output folder (default: {default_out})")
    p.add_argument("--cache", default=None, help="render cache folder (default: "
                   "$MI_LOCAL_CACHE or ~/.cache/mi_local/study)")
    p.add_argument("--no-cache", action="store_true", help="render everything again")
    p.add_argument("--threads", type=int, default=None, help="drjit thread count")
    p.add_argument("-q", "--quiet", action="store_true", help="no progress bar")
    p.set_defaults(budget="quick")


def add_report_command(subparsers) -> None:
    r = subparsers.add_parser("report", help="run the experiments, write report.html + "
                              "results.json")
    _add_options(r, DEFAULT_OUT)
    r.add_argument("--only", nargs="+", metavar="NAME", help="run only these experiments")
    r.add_argument("--debug", action="store_true", help="show tracebacks")
    r.set_defaults(func=cmd_report)


def cmd_report(args) -> int:
    return run(discover(args.only), args)


def _fmt(seconds: float) -> str:
    return f"{seconds:.0f} s" if seconds < 120 else f"{seconds / 60:.1f} min"


def run(modules: list[ModuleType], args) -> int:
    """Run ``modules`` under the options in ``args``; write the report."""
    import drjit as dr

    import mi_local
    from mi_local.study import report
    from mi_local.study.cache import RenderCache
    from mi_local.study.runner import BUDGETS, Runner

    mi_local.register()
    if args.threads:
        dr.set_thread_count(args.threads)
    t0 = time.perf_counter()
    budget = BUDGETS[args.budget]
    out = Path(args.out)
    cache = RenderCache(args.cache, enabled=not args.no_cache)
    runner = Runner(budget, cache, out, progress=not args.quiet)
    say = (lambda m: None) if args.quiet else (lambda m: print(m, file=sys.stderr, flush=True))
    specs = [m.spec(budget) for m in modules]
    resolved = [runner.resolve(e)[0] for e in specs]
    jobs = [j for e in resolved for j in runner.plan(e)]
    est = runner.estimate_seconds(jobs)
    say(f"mi-local report ({budget.name}): {len(specs)} experiment(s), {est['renders']} renders, "
        f"{est['todo']} not in the cache {cache.root}; estimated render time "
        f"{_fmt(est['seconds'])} (+ metrics and figures)")
    runner.start_bar(sum(runner.steps(e) for e in resolved))
    try:
        sections = [runner.run(e) for e in specs]
    finally:
        runner.close_bar()
    header = report.header_info(budget.name)
    header["wall_seconds"] = time.perf_counter() - t0
    header["cache"] = {"root": str(cache.root), "hits": cache.hits, "rendered": runner.rendered,
                       "damaged_recomputed": cache.damaged}
    path = report.write_report(out, sections, header)
    say(f"{path} and {out / 'results.json'} ({_fmt(header['wall_seconds'])}; "
        f"{runner.rendered} rendered, {cache.damaged} damaged cache entries redone)")
    return 0


def experiment_main(module_name: str, argv: Sequence[str] | None = None) -> int:
    """``python experiments/NAME.py``: run that one experiment into ``report_NAME/``."""
    from mi_local.cli import UsageError, _Parser

    name = module_name.rsplit(".", 1)[-1]
    parser = _Parser(prog=f"experiments/{name}.py", description=f"run experiment {name}")
    _add_options(parser, f"report_{name}")
    try:
        args = parser.parse_args(argv)
        return run(discover([name]), args)
    except UsageError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("interrupted (finished renders are cached; rerun to resume)", file=sys.stderr)
        return 130
