"""lambert vs diffuse: the pipeline's sanity check.

The ``lambert`` plugin and Mitsuba's ``diffuse`` compute the same BRDF with the
same cosine-hemisphere sampling, so at equal seeds they must give the same
pixels: relMSE exactly 0 at convergence, the two convergence curves on top of
each other, identical BRDF slices and albedos. Any other outcome is a bug in
the plugin or in the measurement machinery.
"""

from __future__ import annotations

from mi_local.study.cli import experiment_main
from mi_local.study.spec import BRDFPlots, Budget, Experiment, Group, Pair, Setup

ORDER = 0
ALBEDO = [0.6, 0.35, 0.2]


def spec(budget: Budget) -> Experiment:
    lambert = {"type": "lambert", "reflectance": ALBEDO}
    diffuse = {"type": "diffuse", "reflectance": ALBEDO}
    pair = Pair("lambert vs diffuse",
                Setup("lambert", overrides={"material": lambert}),
                Setup("diffuse", overrides={"material": diffuse}))
    return Experiment(
        name="lambert_vs_diffuse",
        title="Lambert against Mitsuba's diffuse (sanity check)",
        question="Do lambert and Mitsuba's diffuse give the same pixels at equal seeds?",
        # the timing machinery's own check: more seeds than the budget's, for a tight ratio
        groups=[Group("lambert", "lambert vs diffuse, material_preview.xml under path",
                      [pair], seeds=8)],
        brdf=[BRDFPlots("lambert_brdf", "BRDF space: lambert vs diffuse",
                        [("lambert vs diffuse", lambert, diffuse)])],
    )


if __name__ == "__main__":
    raise SystemExit(experiment_main(__file__))
