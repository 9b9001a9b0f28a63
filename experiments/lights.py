"""Lights: the Direct3D 9 spotlight against Mitsuba's spot, and Direct3D
attenuation settings against the inverse-square law.

``d3dspot`` (scenes/d3dspot.xml: inner cone theta = 30 deg, outer cone
phi = 60 deg, falloff exponent 1; the smooth-step is in cos(angle)) against the
built-in ``spot`` with the same cones (scenes/spot_ref.xml: cutoff 30 deg,
beam width 15 deg, falloff linear in angle), both under ``path``. Inside the
inner and outside the outer cone the two agree; the bias comes from the
penumbra's different interpolation. Then ``d3dpoint`` (scenes/d3dpoint.xml)
with attenuation coefficients (k0, k1, k2) against the built-in ``point``
(scenes/point_ref.xml, intensity / d^2): (0, 0, 1) must agree exactly, the
others show how far the empirical falloffs are from physics.
"""

from __future__ import annotations

from mi_local.study.cli import experiment_main
from mi_local.study.spec import Budget, Experiment, Group, Pair, Setup

ORDER = 50
#: (k0, k1, k2) settings compared with inverse square; the first is inverse square itself
ATTENUATIONS = ("0, 0, 1", "1, 0, 0", "0, 1, 0", "1, 0.25, 0.25")


def spec(budget: Budget) -> Experiment:
    pair = Pair("d3dspot vs spot", Setup("d3dspot (path)", scene="d3dspot.xml"),
                Setup("spot (path)", scene="spot_ref.xml"))
    return Experiment(
        name="lights", title="Lights: d3dspot against spot; attenuation against inverse square",
        question=("How far are Direct3D's spotlight and attenuation settings from Mitsuba's spot "
                  "and the inverse-square law?"),
        groups=[
            Group("spot", "d3dspot (theta 30, phi 60, falloff 1) vs spot", [pair]),
            Group("attenuation", "d3dpoint attenuation (k0, k1, k2) vs point (inverse square)",
                  [Pair(f"d3dpoint k=({k}) vs point",
                        Setup(f"d3dpoint k=({k})", scene="d3dpoint.xml",
                              defines={"attenuation": k, "range": 1000}),
                        Setup("point (path)", scene="point_ref.xml"), x=float(i))
                   for i, k in enumerate(ATTENUATIONS)],
                  sweep="attenuation setting"),
        ],
    )


if __name__ == "__main__":
    raise SystemExit(experiment_main(__file__))
