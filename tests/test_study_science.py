"""The report's science: each model's own roughness mapping, the image-weighted BRDF fit,
the closed-form albedos at grazing incidence, the unbiased squared bias with its interval
and equivalence verdict, and the findings written from them."""

from __future__ import annotations

import math

import mitsuba as mi
import numpy as np
import pytest

from mi_local.study import brdf, convergence, findings, mapping


def _lobe(model: str, p: float, norm: str = "energy"):
    return mi.load_dict({"type": model, "exponent": p, "normalization": norm,
                         "diffuse_reflectance": 0.0, "specular_reflectance": 1.0})


# ------------------------------------------------------------ mappings


def test_each_model_has_its_own_walter_mapping():
    ps = np.array([1.0, 10.0, 100.0, 1000.0])
    assert np.allclose(brdf.walter_alpha("blinnphong", ps), np.sqrt(2 / (ps + 2)))
    assert np.allclose(brdf.walter_alpha("phong", ps), np.sqrt(2 / (4 * ps + 2)))
    eta = 1.5
    q = ps * (eta - 1) ** 2 * (eta**2 + 1) / (2 * eta**2)
    assert np.allclose(brdf.walter_alpha("glossydielectric", ps, eta), np.sqrt(2 / (q + 2)))
    for model, e in (("phong", None), ("blinnphong", None), ("glossydielectric", eta)):
        assert np.allclose(brdf.walter_exponent(model, brdf.walter_alpha(model, ps, e), e), ps)
    with pytest.raises(ValueError, match="eta"):
        brdf.walter_alpha("glossydielectric", 10.0)
    with pytest.raises(ValueError, match="lambert"):
        brdf.walter_alpha("lambert", 10.0)


def _half_vector_exponent(bsdf, wi, wo_of, eta_i, eta_o, p, delta=0.01):
    """q with f ~ cos^q(theta_h) near the lobe's axis: from eval at the axis and at a
    small angle ``delta`` from it, theta_h of the generalised half vector
    -(eta_i wi + eta_o wo) (Walter et al. 2007)."""
    def f(d):
        from mi_local.local_frame import interaction, vector3f

        v = bsdf.eval(mi.BSDFContext(), interaction(np.array([wi])), vector3f(
            np.array([wo_of(d)])))
        return float(np.array(v).ravel()[0])

    h = -(eta_i * np.asarray(wi) + eta_o * np.asarray(wo_of(delta)))
    h = h / np.linalg.norm(h) * np.sign(h[2])
    theta_h = math.acos(h[2])
    return -2.0 * math.log(f(delta) / f(0.0)) / theta_h**2


def test_glossydielectric_mapping_is_its_refracted_lobes_width():
    """The refracted cos^p lobe, measured through eval, is a cos^q lobe of the generalised
    half vector with q = p ((eta - 1) / eta)^2 entering and q = p (eta - 1)^2 leaving;
    the model's mapping uses the mean of the two."""
    p, eta = 2000.0, 1.5
    bsdf = mi.load_dict({"type": "glossydielectric", "exponent": p, "int_ior": eta,
                         "ext_ior": 1.0})
    q_in = _half_vector_exponent(bsdf, [0, 0, 1.0], lambda d: [math.sin(d), 0, -math.cos(d)],
                                 1.0, eta, p)
    q_out = _half_vector_exponent(bsdf, [0, 0, -1.0], lambda d: [math.sin(d), 0, math.cos(d)],
                                  eta, 1.0, p)
    assert q_in / p == pytest.approx(((eta - 1) / eta) ** 2, rel=0.02)
    assert q_out / p == pytest.approx((eta - 1) ** 2, rel=0.02)
    cls = brdf.plugin_class("glossydielectric")
    assert float(cls.half_vector_exponent(p, eta)) == pytest.approx(0.5 * (q_in + q_out),
                                                                   rel=0.02)
    # phong's mirror lobe is a cos^(4p) half-vector lobe at normal incidence
    phong = _lobe("phong", p)
    q = _half_vector_exponent(phong, [0, 0, 1.0], lambda d: [math.sin(d), 0, math.cos(d)],
                              -1.0, -1.0, p)  # reflection: h = wi + wo
    assert q / p == pytest.approx(4.0, rel=0.02)


def test_grid_fit_lies_above_the_own_walter_mapping_and_the_near_normal_fit_on_it():
    """The fit over theta <= 80 deg gives alphas 1.2-1.8x each model's own Walter alpha
    (oblique angles, where the F = 1 microfacet lobe's f cos grows as D G / (4 cos_i)
    while the empirical lobes' albedo falls), the same fit over theta <= 20 deg lands on
    it. (Against Blinn-Phong's Walter alpha phong's fit looked close, 0.76x: the factor
    4 and the oblique bias cancelling.)"""
    ps = [30.0, 100.0, 300.0]
    m = brdf.fit_mapping(["phong", "blinnphong"], ["beckmann"], ps, grid=(48, 16, 16))
    wi, wo = brdf.rusinkiewicz_grid(48, 16, 16, max_theta_deg=20.0)
    near = brdf.fit_weighted(["phong", "blinnphong"], ["beckmann"], ps, wi, wo,
                             np.ones(len(wi)))
    for model in ("phong", "blinnphong"):
        own = brdf.walter_alpha(model, ps)
        assert np.allclose(m["walter"][model], own)
        ratio = np.asarray(m["fits"][f"{model}/beckmann"]["alpha"]) / own
        assert np.all((ratio > 1.2) & (ratio < 1.8)), (model, ratio)
        ratio20 = np.asarray(near["fits"][f"{model}/beckmann"]["alpha"]) / own
        assert np.all((ratio20 > 0.8) & (ratio20 < 1.25)), (model, ratio20)
        assert np.all(np.diff(m["fits"][f"{model}/beckmann"]["alpha"]) < 0)


def test_uniform_weights_reproduce_the_grid_fit():
    ps = [10.0, 100.0]
    m = brdf.fit_mapping(["phong"], ["ggx"], ps, grid=(24, 8, 8), n_alpha=48)
    wi, wo = brdf.rusinkiewicz_grid(24, 8, 8)
    w = brdf.fit_weighted(["phong"], ["ggx"], ps, wi, wo, np.full(len(wi), 3.0), n_alpha=48,
                            alpha_range=(1e-3, 1.5))  # the grid fit's range
    assert w["fits"]["phong/ggx"]["alpha"] == pytest.approx(m["fits"]["phong/ggx"]["alpha"])


def test_image_directions_are_the_objects_and_fit_near_the_own_mapping():
    from mi_local.study import scenes
    from mi_local.study.spec import Setup

    rc = {"type": "roughconductor", "material": "none", "distribution": "beckmann",
          "alpha": 0.1}
    scene = scenes.load_setup(Setup("rc", overrides={"material": rc}), 48)
    wi, wo, w = brdf.image_directions(scene, 8)
    assert len(wi) > 1000 and np.all(w > 0)
    assert np.all(wi[:, 2] > 0) and np.all(wo[:, 2] > 0)
    assert np.allclose(np.linalg.norm(wi, axis=1), 1, atol=1e-4)
    # the sphere is seen from its whole visible side: incidences from 0 to ~90 deg
    theta_i = np.degrees(np.arccos(wi[:, 2]))
    assert theta_i.min() < 15 and theta_i.max() > 75
    ps = [10.0, 100.0, 1000.0]
    fit = brdf.fit_weighted(["phong", "blinnphong"], ["beckmann"], ps, wi, wo, w)
    for model in ("phong", "blinnphong"):
        ratio = np.asarray(fit["fits"][f"{model}/beckmann"]["alpha"]) / brdf.walter_alpha(
            model, ps)
        assert np.all((ratio > 0.75) & (ratio < 1.35)), (model, ratio)


# ------------------------------------------------------------ albedo at grazing angles


def test_albedo_at_80_degrees_closed_forms():
    """p = 1000, k_s = 1, theta_i = 80 deg, by quadrature: Phong's energy normalization
    reflects cos 80 deg = 0.1736 (its lobe keeps its shape around the mirror direction,
    weighted by cos_o ~ cos_i), the exact Blinn-Phong 0.0321 (its closed form
    cos^2 + 2 sin^2 / p, BlinnPhong.lobe_albedo; cos^2 80 deg alone = 0.0302),
    an F = 1 Beckmann roughconductor at Walter's alpha 0.997: not a lobe cut by the
    horizon."""
    assert brdf.quadrature_albedo(_lobe("phong", 1000.0), 80.0) == pytest.approx(
        math.cos(math.radians(80)), abs=2e-4)
    assert brdf.quadrature_albedo(_lobe("phong", 1000.0), 80.0) == pytest.approx(0.1736,
                                                                                 abs=1e-4)
    assert brdf.quadrature_albedo(_lobe("blinnphong", 1000.0, "exact"), 80.0) == \
        pytest.approx(0.0321, abs=1e-4)
    assert float(brdf.plugin_class("blinnphong").lobe_albedo(1000.0, 80.0, "exact")) == \
        pytest.approx(0.0321, abs=1e-4)
    rc = mi.load_dict(brdf.microfacet_dict("beckmann", float(brdf.walter_alpha("blinnphong",
                                                                               1000.0))))
    assert brdf.quadrature_albedo(rc, 80.0) == pytest.approx(0.997, abs=1e-3)


# ------------------------------------------------------------ the squared bias


def _renders(rng, truth_e, truth_r, sigma):
    return [t + rng.normal(0, sigma, t.shape) for t in (truth_e, truth_r, truth_e, truth_r)]


def test_bias_sq_is_unbiased_and_its_interval_covers():
    """Synthetic images with a known relative bias and noise: the estimator's mean over
    trials is the true squared bias (the one-image estimator is off by the noise), and
    the 95 % interval covers the truth in about 95 % of the trials."""
    rng = np.random.default_rng(7)
    w = np.full((32, 32, 3), 1.0 - convergence.RELMSE_EPS)
    truth_r = w
    truth_e = w * 1.05  # relative bias 0.05: bias^2 = 0.0025
    true = float((((truth_e - truth_r) / (w + convergence.RELMSE_EPS)) ** 2).mean())
    est, covered, naive = [], 0, []
    for _ in range(300):
        e1, r1, e2, r2 = _renders(rng, truth_e, truth_r, 0.1)
        sq = convergence.bias_sq(e1, r1, e2, r2, w)
        est.append(sq["value"])
        covered += sq["low"] <= true <= sq["high"]
        naive.append(convergence.cross_relmse(r1, r2, e1, w))  # the old, one-image e
    est = np.asarray(est)
    assert abs(est.mean() - true) < 3 * est.std() / math.sqrt(len(est))
    assert 0.9 <= covered / len(est) <= 0.99
    assert np.mean(naive) > 3 * true  # bias^2 + Var(e) / w^2 = 0.0025 + 0.01


def test_bias_sq_verdicts():
    rng = np.random.default_rng(1)
    w = np.full((64, 64, 3), 0.5)
    same = w + rng.normal(0, 0.05, w.shape)
    zero = convergence.bias_sq(same, same, same * 0.9, same * 0.9, w)  # common random numbers
    assert (zero["value"], zero["low"], zero["high"], zero["verdict"]) == (0, 0, 0, "agrees")
    far = convergence.bias_sq(*_renders(rng, w * 1.5, w, 0.05), w)
    assert far["verdict"] == "differs" and far["low"] > convergence.EQUIVALENCE_MARGIN
    near = convergence.bias_sq(*_renders(rng, w * 1.01, w, 0.01), w)
    assert near["verdict"] == "agrees" and near["high"] < convergence.EQUIVALENCE_MARGIN
    noisy = convergence.bias_sq(*_renders(rng, w * 1.03, w, 0.5), w)
    assert noisy["verdict"] == "undecided"


def test_mappings_tie_unless_one_wins_outside_the_paired_interval():
    rng = np.random.default_rng(2)
    w = np.full((32, 32, 3), 0.5)
    e1, e2 = (w + rng.normal(0, 0.02, w.shape) for _ in range(2))

    def terms_at(alpha, spp, search):  # physical image off by (alpha - 0.1) relative
        r1, r2 = (w * (1 + (alpha - 0.1)) + rng.normal(0, 0.02, w.shape) for _ in range(2))
        return convergence.bias_terms(e1, r1, e2, r2, w)

    own = terms_at(0.3, 8, False)
    out = mapping.compare({"walter": 0.1, "brdf_fit": 0.3, "brdf_image": 0.1001}, terms_at,
                          own, 2, 8, 8)
    assert out["best"] in ("walter", "brdf_image", "image_fit")
    assert "brdf_fit" not in out["tied"] and len(out["tied"]) >= 2
    assert out["differences"].get("brdf_fit", {"low": 1})["low"] > 0
    assert out["brdf_fit"]["bias"] == pytest.approx(float(own.mean()))
    lo, hi = out["image_fit"]["bracket"]
    assert lo <= 0.1 / 2.4 and hi >= 0.3 * 2.4


# ------------------------------------------------------------ findings


def _pair(name, x, value, low, high, verdict, walter=None):
    sq = {"value": value, "low": low, "high": high, "verdict": verdict, "margin": 1e-3}
    p = {"name": name, "x": x, "bias_sq": sq,
         "convergence": {"bias": value + 0.01, "bias_significant": True,
                         "time_to_target": 1.0, "time_stops_improving": None}}
    if walter is not None:
        ws = {"value": walter, "low": walter * 0.9, "high": walter * 1.1, "verdict": "differs"}
        p["mapping"] = {"walter": {"alpha": 0.1, "bias": walter, "bias_sq": ws},
                        "brdf_fit": {"alpha": 0.2, "bias": value, "bias_sq": sq},
                        "best": "walter", "tied": ["walter"]}
    return p


def test_ngan_answer_from_the_numbers():
    def group(name, values, walter):
        return {"name": name, "title": name, "sweep": "p", "overlay": False, "note": "",
                "pairs": [_pair(f"{name} {p}", p, v, v * 0.8, v * 1.2,
                                "differs" if v > 0.002 else "agrees", w)
                          for p, v, w in zip((10.0, 1000.0), values, walter, strict=True)]}

    sec = {"name": "phong_vs_microfacet", "groups": [
        group("phong_energy_conductor_beckmann", [0.02, 0.03], [0.04, 0.05]),
        group("blinnphong_energy_conductor_beckmann", [0.01, 0.012], [0.01, 0.012]),
        group("phong_classic_conductor_beckmann", [0.2, 0.3], [0.2, 0.3]),
        group("blinnphong_classic_conductor_beckmann", [0.1, 0.2], [0.1, 0.2])]}
    text = findings.answer(sec)
    assert text.startswith("Image: Blinn-Phong is closer") and "closer at 2 of 2" in text
    assert "missing (p+8)/8 normalization, not the shape of its lobe" in text
    assert "`" not in text and "<" not in text and "whichever" not in text
    sec["groups"][1] = group("blinnphong_energy_conductor_beckmann", [0.5, 0.6], [0.5, 0.6])
    text = findings.answer(sec)
    assert text.startswith("Image: Phong is closer") and "missing (p+8)/8" not in text


def test_group_finding_states_verdicts_and_ties():
    g = {"name": "g", "title": "g", "sweep": "p", "overlay": False, "note": "",
         "pairs": [_pair("a", 10.0, 0.05, 0.04, 0.06, "differs", 0.05)]}
    g["pairs"][0]["mapping"]["tied"] = ["walter", "brdf_fit"]
    text = findings.finding(g)
    assert "a tie between the model's own Walter mapping and the BRDF-space grid fit" in text
    assert "differs: squared relative bias 0.05 [0.04, 0.06] (margin 0.001)" in text
    g["pairs"][0]["mapping"]["tied"] = ["walter"]
    assert "at p = 10 the model's own Walter mapping is closest" in findings.finding(g)


def _overlay(name, times, reference="m lobe+MIS", ties=()):
    pairs = []
    for label, t in times.items():
        rows = [{"winner": "tie" if label in ties else "reference"}]
        pairs.append({"name": f"{name} {label}", "x": None, "empirical": label,
                      "reference": reference,
                      "convergence": {"time_to_target": t, "bias": 0.0,
                                      "time_to_target_extrapolated": False,
                                      "equal_time": rows, "time_stops_improving": None}})
    return {"name": name, "title": name, "sweep": None, "overlay": True, "note": "",
            "pairs": pairs}


def test_sampling_answer_is_one_sentence_over_every_group():
    sec = {"name": "sampling_efficiency", "groups": [
        _overlay("m_p10", {"m lobe+MIS": 0.2, "m cosine+MIS": 0.21, "m lobe only": 30.0},
                 ties=("m cosine+MIS",)),
        _overlay("m_p1000", {"m lobe+MIS": 0.25, "m cosine+MIS": 2.5, "m lobe only": 50.0}),
        _overlay("m_p10000", {"m lobe+MIS": 0.3, "m cosine+MIS": None, "m lobe only": 60.0})]}
    text = findings.answer(sec)
    assert text.startswith("lobe+MIS reaches 1% relMSE first in 3 of 3 cases (200 ms to 300 ms)")
    assert "cosine+MIS 1.05x to 10x (tied at every equal time in 1 of 2)" in text
    assert "lobe only 150x to 200x" in text
    assert "not reached within 10000x the ladder's longest render: cosine+MIS in 1 case" in text
    far = _overlay("m_p1e5", {"m lobe+MIS": 0.3, "m cosine+MIS": 3e20, "m lobe only": 60.0})
    for p in far["pairs"]:
        p["convergence"]["time_emp"] = [0.01, 0.1, 0.4]
    text = findings.answer({**sec, "groups": [*sec["groups"], far]})
    assert "e+2" not in text and "render: cosine+MIS in 2 cases." in text
    group_text = findings.finding(far)
    assert "e+2" not in group_text
    assert group_text.endswith("not converging at a usable rate within the budget: m cosine+MIS")
    assert text.count(". ") == 0 and text.endswith(".")  # one sentence


def test_dispersion_answer_states_the_deviation_and_the_cost():
    bands = [{"nm": nm, "difference_deg": d, "pixel_deg": 0.05, "within_pixel": abs(d) < 0.05}
             for nm, d in ((450, 0.001), (550, -0.007), (650, 0.002))]
    cost = {"dispersive": {"cost_ratio": 10.7, "cost_ratio_95": [6.2, 18.6]},
            "constant": {"cost_ratio": 1.0, "cost_ratio_95": [0.6, 1.7]}}
    sec = {"name": "dispersion", "groups": [], "tables": [
        {"name": "deviation", "title": "t", "numbers": {"glass": "n-sf11", "bands": bands}},
        {"name": "hero_cost", "title": "c", "numbers": cost}]}
    text = findings.answer(sec)
    assert text.startswith("Yes: the 3 bands (450, 550, 650 nm) leave the n-sf11 prism within "
                           "0.007 deg")
    assert "10.7x [6.2, 18.6]" in text
    bands[1]["difference_deg"], bands[1]["within_pixel"] = 0.2, False
    assert findings.answer(sec).startswith("No: ")


def test_ranked_answer_names_the_closest_only_outside_the_intervals():
    def group(mode, values):
        return {"name": f"shading_{mode}", "title": mode, "sweep": "triangles",
                "overlay": False, "note": "",
                "pairs": [{**_pair(f"{mode} {x}", x, v, lo, hi, "differs"),
                           "empirical": f"{mode} shading", "reference": "fine",
                           "speed_ratio": {"value": speed}}
                          for x, (v, lo, hi), speed in zip((80.0, 1280.0), values, (0.7, 0.8),
                                                           strict=True)]}

    sec = {"name": "shading_modes", "groups": [
        group("flat", [(0.25, 0.2, 0.3), (0.004, 0.002, 0.006)]),
        group("phong", [(0.03, 0.02, 0.04), (0.001, 0.0006, 0.0013)]),
        group("gouraud", [(0.038, 0.026, 0.05), (0.0028, 0.002, 0.0049)])]}
    text = findings.answer(sec)
    assert text.startswith("At triangles = 80 phong shading comes closest (0.03 [0.02, 0.04]), "
                           "tied within the 95 % intervals with gouraud shading")
    assert "ahead of flat shading (0.25 [0.2, 0.3])" in text
    assert "at triangles = 1280 phong shading comes closest" in text
    assert "gouraud shading 0.7 to 0.8x the time of fine." in text


def test_an_agreeing_pair_has_no_stopping_time():
    g = {"name": "g", "title": "g", "sweep": "k", "overlay": False, "note": "",
         "pairs": [_pair("a", 0.0, 1e-16, 9e-17, 2e-16, "agrees"),
                   _pair("b", 1.0, 5.0, 4.0, 6.0, "differs")]}
    g["pairs"][0]["convergence"]["time_stops_improving"] = 3e12  # float round-off's floor
    g["pairs"][1]["convergence"]["time_stops_improving"] = 0.01
    text = findings.finding(g)
    assert "stops improving after 10 ms" in text and "min" not in text


def test_image_weighted_fit_reaches_below_the_grid_fits_floor():
    """A GGX fit of a sharp mirror lobe over a few off-peak directions wants a tiny alpha;
    the fit says when its optimum is the range's edge."""
    rng = np.random.default_rng(3)

    def directions(n):
        t, f = np.radians(rng.uniform(10, 60, n)), rng.uniform(0, 2 * np.pi, n)
        return np.stack([np.sin(t) * np.cos(f), np.sin(t) * np.sin(f), np.cos(t)], axis=1)

    wi, wo = directions(200), directions(200)
    fit = brdf.fit_weighted(["phong"], ["ggx"], [10.0, 1e4], wi, wo, np.ones(200), 48)
    f = fit["fits"]["phong/ggx"]
    assert len(f["at_edge"]) == 2 and f["at_edge"][0] is False
    narrow = brdf.fit_weighted(["phong"], ["ggx"], [10.0], wi, wo, np.ones(200), 48,
                               (0.5, 1.5))["fits"]["phong/ggx"]
    assert narrow["at_edge"] == [True] and narrow["alpha"][0] < 0.55
