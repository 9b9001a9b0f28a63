"""Ambient against global illumination: bias against variance.

``whitted`` (scenes/whitted.xml: the lecture's I = k_a L_a + direct light, with
mirror/glass recursion and shadow rays) against ``path`` with a ``constant``
environment of radiance L_a where Whitted has its ambient term
(scenes/whitted_path.xml). Whitted converges fast to a biased image; the path
tracer converges, slowly, to the physical one: the convergence plot shows where
the two cross.
"""

from __future__ import annotations

from mi_local.study.cli import experiment_main
from mi_local.study.spec import Budget, Experiment, Group, Pair, Setup

ORDER = 60


def spec(budget: Budget) -> Experiment:
    pair = Pair("whitted vs path", Setup("whitted + ambient", scene="whitted.xml"),
                Setup("path + constant env", scene="whitted_path.xml"))
    return Experiment(
        name="ambient_vs_global", title="Ambient term (whitted) against path tracing",
        question=("How far is Whitted's ambient term from global illumination, and when does the "
                  "path tracer's noise fall below that bias?"),
        groups=[Group("whitted", "whitted (ambient 0.1) vs path with a constant environment",
                      [pair])],
    )


if __name__ == "__main__":
    raise SystemExit(experiment_main(__file__))
