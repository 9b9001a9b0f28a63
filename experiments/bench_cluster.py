"""Cluster benchmark: the report's wall time in-process and on Dask LocalClusters.

    python experiments/bench_cluster.py [--budget quick] [--only NAME ...]
                                        [--configs in-process 2x1 1x2] [--repeats 2]
                                        [--units 300]

Each configuration runs ``mi-local report`` as its own process, exactly as a
user would on a fresh machine: an empty render cache and an empty HOME (so an
empty drjit kernel cache too) (``in-process``: no flag; ``NxT``: ``--workers N
--threads-per-worker T``), the configurations in turn ``--repeats`` times (so
that other load hits them alike), and the table gives the fastest wall time of
each (worker start-up included), the CPU seconds of its whole process tree, the
renders it made and its speed against in-process. The
per-render-unit overhead is what Dask adds to a unit of work that does not
render: a task that sets its worker up (:func:`mi_local.cluster.prepare`, as
every render task does) and sends a 64x64 RGB image back, timed one at a time
(latency: submit, run, result) and as a stream of ``--units`` tasks
(throughput, as the report submits them) on one worker of one thread.
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from mi_local import cluster
from mi_local.io import write_json


def null_unit(variant: str, i: int) -> tuple[np.ndarray, dict]:
    """A render unit's framing without the render."""
    with cluster.RENDER_LOCK:
        cluster.prepare(variant, 1)
        return np.zeros((64, 64, 3), np.float32), {"unit": i}


def report_run(config: str, budget: str, only: list[str], root: Path) -> dict:
    """One ``mi-local report`` on an empty cache and an empty HOME; its wall time and counts."""
    out, cache, home = root / config / "rep", root / config / "cache", root / config / "home"
    shutil.rmtree(root / config, ignore_errors=True)
    home.mkdir(parents=True)
    cmd = [sys.executable, "-m", "mi_local.cli", "report", "--budget", budget, "-q",
           "--out", str(out), "--cache", str(cache)]
    if only:
        cmd += ["--only", *only]
    if config != "in-process":
        n, t = config.split("x")
        cmd += ["--workers", n, "--threads-per-worker", t]
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.perf_counter()
    subprocess.run(cmd, check=True, env={**os.environ, "HOME": str(home)})
    wall = time.perf_counter() - t0
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    header = json.loads((out / "results.json").read_text())["header"]
    return {"config": config, "wall_seconds": wall, "cpu_seconds": cpu,
            "rendered": header["cache"]["rendered"], "report_seconds": header["wall_seconds"],
            "date": header["date"], "out": str(out)}


def unit_overhead(units: int, variant: str = "llvm_ad_rgb") -> dict:
    """Seconds Dask adds per render unit on one worker of one thread."""
    from distributed import Client, LocalCluster, as_completed

    local = LocalCluster(n_workers=1, threads_per_worker=1, processes=True,
                         dashboard_address=":0", silence_logs=40,
                         preload=["mi_local.cluster"], env={cluster.ENV_VARIANT: variant})
    client = Client(local)
    try:
        client.register_plugin(cluster.WorkerSetup(variant))
        client.gather(client.map(null_unit, [variant] * 20, range(20), pure=False))  # warm
        t0 = time.perf_counter()
        for i in range(50):
            client.submit(null_unit, variant, i, pure=False).result()
        latency = (time.perf_counter() - t0) / 50
        t0 = time.perf_counter()
        futures = client.map(null_unit, [variant] * units, range(units), pure=False)
        for fut in as_completed(futures):
            fut.result()
        throughput = (time.perf_counter() - t0) / units
        null_unit(variant, -1)  # this process set up once, as a worker is
        t0 = time.perf_counter()
        for i in range(units):
            null_unit(variant, i)
        local_seconds = (time.perf_counter() - t0) / units
    finally:
        client.close()
        local.close()
    return {"latency": latency, "stream": throughput, "in_process": local_seconds}


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--budget", default="quick", choices=("tiny", "quick", "full"))
    parser.add_argument("--only", nargs="+", default=[])
    parser.add_argument("--configs", nargs="+", default=["in-process", "2x1", "1x2"])
    parser.add_argument("--repeats", type=int, default=2)
    parser.add_argument("--units", type=int, default=300)
    parser.add_argument("--json", default=None,
                        help="also write the numbers here (after every run, atomically)")
    parser.add_argument("--keep", default=None, metavar="DIR",
                        help="keep each run's report in DIR/CONFIG-REPEAT (default: delete)")
    args = parser.parse_args(argv)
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
    over = unit_overhead(args.units)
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


if __name__ == "__main__":
    raise SystemExit(main())
