"""The roughness mappings of a mapped pair compared in image space, by their squared bias.

A pair whose physical roughness is mapped from the empirical exponent (a
:class:`~mi_local.study.spec.FittedAlpha`) is measured at every mapping:
the model's own Walter mapping, the BRDF-space grid fit, the image-weighted
BRDF fit and the image-space fit (a golden-section search on log alpha). Each
gets the squared relative bias of :func:`~mi_local.study.convergence.bias_sq`:
the products (e1 - r1)(e2 - r2) of the empirical converged halves e1, e2 and
two independent physical renders r1, r2 at that alpha. Every mapping meets the
same e1, e2, so the differences between mappings are paired.

Plain computation: the executor's fit unit passes a function that renders the
physical side at an alpha (:func:`mi_local.study.execute.fit_unit`). The BRDF-space
fit is a unit as well (:func:`fit_unit`), which the executor runs before planning.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import replace

import numpy as np

from mi_local.study import brdf, convergence, scenes
from mi_local.study.cache import make_key
from mi_local.study.plan import Unit
from mi_local.study.spec import Budget, Experiment, FittedAlpha, MappingFit, Setup
from mi_local.versions import versions

IMAGE_DIRECTION_SAMPLES = 16  # emitter samples per pixel of the image-weighted fit

#: the roughness mappings of a mapped pair, in the order the report lists them
MAPPING_KEYS = ("walter", "brdf_fit", "brdf_image", "image_fit")


def compare(alphas: dict[str, float], terms_at: Callable[[float, int, bool], np.ndarray],
            own_terms: np.ndarray, fit_spp: int, bias_spp: int, iters: int) -> dict:
    """Search the image-space alpha and measure every mapping.

    ``alphas``: mapping name -> alpha (``brdf_fit`` among them: the pair's own alpha,
    whose bias terms ``own_terms`` come from the pair's converged halves);
    ``terms_at(alpha, spp, search)``: :func:`~mi_local.study.convergence.bias_terms` of
    two independent physical renders at that alpha and spp (``search``: the search's
    seeds; the measurements use others, so that the search's luck does not carry into
    the image-space fit's measured bias). The search runs from the
    smallest mapping / 2.5 to the largest x 2.5 at ``fit_spp``; every other mapping
    is measured at ``bias_spp``. ``best`` is the lowest squared bias, ``tied`` the
    mappings whose paired difference from it has a 95 % interval holding 0 (one
    name: it wins outside the noise)."""
    alphas = dict(alphas)
    lo = math.log(min(alphas.values()) / 2.5)  # the bracket holds every mapping
    hi = math.log(max(alphas.values()) * 2.5)
    x, seen = convergence.golden_section(
        lambda la: float(terms_at(math.exp(la), fit_spp, True).mean()), lo, hi, iters)
    alphas["image_fit"] = math.exp(x)
    terms = {k: own_terms if k == "brdf_fit" else terms_at(a, bias_spp, False)
             for k, a in alphas.items()}
    out: dict = {"bias_spp": bias_spp, "search_spp": fit_spp}
    for k, a in alphas.items():
        sq = convergence.interval(float(terms[k].mean()), convergence.block_means(terms[k]))
        out[k] = {"alpha": a, "bias": sq["value"], "bias_sq": sq}
    out["image_fit"].update({"bracket": [math.exp(lo), math.exp(hi)],
                             "evaluations": len(seen)})
    best = min(alphas, key=lambda k: out[k]["bias"])
    out["best"] = best
    out["differences"] = {k: convergence.paired_difference(terms[k], terms[best])
                          for k in alphas if k != best}
    out["tied"] = [best] + [k for k in MAPPING_KEYS
                            if k in out["differences"] and out["differences"][k]["low"] <= 0]
    if "brdf_image" in terms:  # do the two fits that see the image's directions agree?
        out["image_vs_brdf_image"] = convergence.paired_difference(terms["image_fit"],
                                                                   terms["brdf_image"])
    return out


def quartiles(x: np.ndarray) -> list[float]:
    """The 25th, 50th and 75th percentiles (empty for no data)."""
    return [float(v) for v in np.percentile(x, [25, 50, 75])] if len(x) else []


def image_setup(exp: Experiment) -> Setup | None:
    """The physical setup of the first pair with a fitted roughness (its scene is the
    one the image-weighted fit reads directions from), without the fitted values."""
    for g in exp.groups:
        for pair in g.pairs:
            if any(isinstance(v, FittedAlpha) for v in pair.reference.params.values()):
                return replace(pair.reference, params={
                    k: v for k, v in pair.reference.params.items()
                    if not isinstance(v, FittedAlpha)})
    return None


def fit_unit(exp: Experiment, budget: Budget, variant: str):
    """The experiment's exponent -> alpha fits as an executor unit
    (:class:`mi_local.study.plan.Unit`, kind ``mapping``; None where the experiment
    fits none), keyed by what determines them: the grid fit of
    :func:`mi_local.study.brdf.fit_mapping` over the declared exponents and every
    exponent a pair asks for, and (``image_weighted``) the fit over the direction
    pairs the experiment's own image sees (:func:`mi_local.study.brdf.image_directions`
    of the first mapped pair's physical scene). Its one output's meta is
    ``{"mapping": ...}``."""
    spec = exp.mapping
    if spec is None:
        return None
    ps = sorted({float(p) for p in spec.ps} | {
        float(v.p) for g in exp.groups for pair in g.pairs
        for s in (pair.empirical, pair.reference) for v in s.params.values()
        if isinstance(v, FittedAlpha)})
    fields = {"mapping": 4, "models": list(spec.models), "dists": list(spec.distributions),
              "ps": ps, "grid": list(budget.fit_grid), "alphas": budget.fit_alphas,
              "variant": variant, "versions": versions()}
    if spec.int_ior is not None:
        fields["int_ior"] = spec.int_ior
    setup = image_setup(exp) if spec.image_weighted else None
    if setup is not None:
        fields["image"] = [scenes.structure(setup, budget.res), IMAGE_DIRECTION_SAMPLES]
    key = make_key(fields)
    return Unit("mapping", (key,), run_fit, (key, spec, tuple(ps), setup), experiment=exp.name,
                label="exponent -> alpha fit")


def run_fit(renderer, inputs, key: str, spec: MappingFit, ps: tuple[float, ...],
            setup: Setup | None) -> dict:
    """The unit of :func:`fit_unit` (on the executor's renderer, for its budget)."""
    budget = renderer.budget
    t0 = time.perf_counter()
    mapping = brdf.fit_mapping(spec.models, spec.distributions, list(ps), budget.fit_grid,
                               budget.fit_alphas, int_ior=spec.int_ior)
    if setup is not None:
        scene = scenes.load_setup(setup, budget.res)
        wi, wo, w = brdf.image_directions(scene, IMAGE_DIRECTION_SAMPLES)
        del scene
        mapping["image_weighted"] = {
            **brdf.fit_weighted(spec.models, spec.distributions, list(ps), wi, wo, w,
                                budget.fit_alphas),
            "scene": setup.label, "samples_per_pixel": IMAGE_DIRECTION_SAMPLES,
            "theta_i_deg": quartiles(np.degrees(np.arccos(wi[:, 2]))),
            "theta_o_deg": quartiles(np.degrees(np.arccos(wo[:, 2])))}
    mapping["seconds"] = time.perf_counter() - t0
    return {key: (np.zeros(1, np.float32), {"mapping": mapping})}
