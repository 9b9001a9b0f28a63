"""Absorbing glass: Beer-Lambert inside a BSDF against a participating medium.

``absorbingdielectric`` under ``path`` (scenes/glass_absorbing.xml) applies
exp(-sigma_a d) along each path segment inside the sphere; the physical twin
(scenes/glass_absorbing_ref.xml) is a smooth ``dielectric`` with a
``homogeneous`` interior of albedo 0 and sigma_t = sigma_a under ``volpath``.
Both compute the same quantity, so the bias measures the plugin; the
speed-up column is what skipping the medium machinery buys. The absorption is
swept in place through the ``scale`` of both (sigma_a = scale * (0.2, 0.6, 1)),
from clear glass to nearly opaque.
"""

from __future__ import annotations

from mi_local.study.cli import experiment_main
from mi_local.study.spec import Budget, Experiment, Group, Pair, Setup

ORDER = 30
SCALES = {"tiny": (0.0, 8.0), "quick": (0.0, 1.5, 8.0, 64.0),
          "full": (0.0, 0.5, 1.5, 4.0, 16.0, 64.0, 512.0)}


def spec(budget: Budget) -> Experiment:
    pairs = [Pair(f"absorbing glass, scale={s:g}",
                  Setup("absorbingdielectric (path)", scene="glass_absorbing.xml",
                        params={"glass.bsdf.scale": s}),
                  Setup("dielectric + medium (volpath)", scene="glass_absorbing_ref.xml",
                        params={"glass.interior_medium.scale": s}), x=s)
             for s in SCALES[budget.name]]
    return Experiment(
        name="absorbing_glass",
        title="Absorbing glass: absorbingdielectric against dielectric + homogeneous medium",
        question=("Does Beer-Lambert absorption inside the BSDF give the image of a dielectric "
                  "with an absorbing homogeneous medium, and at what speed?"),
        groups=[Group("absorbing", "absorbingdielectric (path) vs dielectric + homogeneous "
                      "(volpath)", pairs, sweep="scale")],
    )


if __name__ == "__main__":
    raise SystemExit(experiment_main(__file__))
