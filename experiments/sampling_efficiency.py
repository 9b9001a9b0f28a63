"""Sampling efficiency: why importance sampling matters.

The same scene and material, rendered with four strategies for direct
illumination (Mitsuba's ``direct`` integrator, so every strategy estimates the
same quantity): the cos^p lobe importance-sampled plus light sampling with MIS
(``sampling="lobe"``, 1 + 1 samples), cosine-hemisphere BSDF sampling plus
light sampling with MIS (``sampling="cosine"``), light sampling only
(``bsdf_samples=0``) and lobe sampling only (``emitter_samples=0``). All are
unbiased, so each is compared with the lobe+MIS converged image; the bias
column is a consistency check of pdf and eval, and the curves measure the
variance per unit time. The exponent is swept in place (p = 10 ... 10^4).
"""

from __future__ import annotations

from mi_local.study.cli import experiment_main
from mi_local.study.spec import Budget, Experiment, Group, Pair, Setup

ORDER = 20
EXPONENTS = {"tiny": (10.0, 1000.0), "quick": (10.0, 100.0, 1000.0, 10000.0),
             "full": (10.0, 100.0, 1000.0, 10000.0)}
MODELS = {"tiny": ("phong",), "quick": ("phong",),
          "full": ("phong", "blinnphong")}
#: label -> (BSDF sampling parameter, direct integrator samples)
STRATEGIES = {
    "lobe+MIS": ("lobe", {"emitter_samples": 1, "bsdf_samples": 1}),
    "cosine+MIS": ("cosine", {"emitter_samples": 1, "bsdf_samples": 1}),
    "light only": ("lobe", {"emitter_samples": 1, "bsdf_samples": 0}),
    "lobe only": ("lobe", {"emitter_samples": 0, "bsdf_samples": 1}),
}


def setup(model: str, strategy: str, p: float) -> Setup:
    sampling, samples = STRATEGIES[strategy]
    material = {"type": model, "diffuse_reflectance": [0.2, 0.2, 0.25],
                "specular_reflectance": 0.6, "exponent": 100.0, "sampling": sampling}
    return Setup(f"{model} {strategy}", overrides={
        "material": material, "integrator": {"type": "direct", **samples}},
        params={"exponent": p})


def spec(budget: Budget) -> Experiment:
    groups = []
    for model in MODELS[budget.name]:
        for p in EXPONENTS[budget.name]:
            best = setup(model, "lobe+MIS", p)
            pairs = [Pair(f"{model} p={p:g} {s}", setup(model, s, p), best, x=p)
                     for s in STRATEGIES]
            groups.append(Group(f"{model}_p{p:g}", f"{model}, p = {p:g}: sampling strategies",
                                pairs, overlay=True))
    return Experiment(
        name="sampling_efficiency",
        title="Sampling efficiency: lobe, cosine and light sampling",
        question=("Which sampling strategy reaches a given error first for glossy lobes, and by "
                  "how much?"),
        groups=groups,
    )


if __name__ == "__main__":
    raise SystemExit(experiment_main(__file__))
