"""Report benchmark: where the report's time goes, per experiment, in one run.

    python benchmarks/bench_report.py [--budget quick] [--only NAME ...] [--warm]
                                      [--startup N] [--figures S] [--json FILE] [--keep DIR]
                                      [--against PYTHON [--pairs N]]

Runs ``mi-local report`` as its own process, as a user would on a fresh machine (an
empty render cache and an empty HOME, so an empty drjit kernel cache; ``--warm``: a
first run fills one HOME's kernel cache, and the second run is shown), and prints
per experiment, measured side by side in that one run: the render time (the timed
renders, after ``dr.sync_thread()``), the compile time (``warm_up``: tracing and
compiling a scene's kernels), the table time (a table's renders and numbers, e.g. the
stability table), the figure time (images, viewer data, plots) and everything else,
and the ratio of the wall time to the render time. The last row is the whole
command, imports, planning and the page included. ``--startup N`` also times
``mi-local --help`` and ``mi-local render`` (8x8, 1 spp) N times each, in turn;
``--figures S`` lists each plot file the report drew (its build and save), marking those
over S seconds and any drawn twice.

``--against PYTHON [--pairs N]`` times instead this install's report against another
interpreter's mi_local (a venv with another commit installed by ``pip install .``, not
editable: an editable install's experiments are its checkout's), N pairs alternated,
and prints each pair's ratio, their median and range (a range that holds 1 is a tie).
"""

from __future__ import annotations

from mi_local.study.execution.bench import report_bench_main

if __name__ == "__main__":
    raise SystemExit(report_bench_main(__doc__))
