"""absorbingdielectric and glossydielectric (issue 3)."""

from __future__ import annotations

import math
import warnings
from pathlib import Path

import drjit as dr
import mitsuba as mi
import numpy as np
import pytest
from helpers import chi2_test, make_si, to_np, vec

import mi_local
from mi_local.benchmarks._bench_dielectric_cases import bench_cases, glass_scene
from mi_local.params import ParameterError

SCENES = Path(__file__).resolve().parent.parent / "scenes"
RAD, IMP = mi.TransportMode.Radiance, mi.TransportMode.Importance
ETA = 1.5046 / 1.000277


def unit_dirs(n, seed=0, sign=0):
    rng = np.random.default_rng(seed)
    w = rng.normal(size=(n, 3))
    w /= np.linalg.norm(w, axis=1, keepdims=True)
    if sign:
        w[:, 2] = sign * np.abs(w[:, 2])
    return w


def wi_deg(theta):
    t = math.radians(theta)
    return (math.sin(t), 0.0, math.cos(t))


def sample_batch(bsdf, wi, u1, u2, mode=RAD, t=None):
    si = make_si(vec(wi), len(wi))
    if t is not None:
        si.t = mi.Float(np.asarray(t, dtype=np.float32))
    bs, w = bsdf.sample(mi.BSDFContext(mode), si, mi.Float(u1.astype(np.float32)),
                        mi.Point2f(u2[:, 0].astype(np.float32), u2[:, 1].astype(np.float32)))
    return bs, to_np(w)


# ----------------------------------------------------------------- absorbingdielectric


@pytest.mark.parametrize("variant_name", ["llvm_ad_rgb", "llvm_ad_spectral"])
@pytest.mark.parametrize("mode", [RAD, IMP])
def test_absorbing_equals_dielectric_bitwise(variant_name, mode):
    mi_local.register(variant_name)
    n = 20000
    wi = unit_dirs(n, 1)  # both sides
    rng = np.random.default_rng(2)
    u1, u2, t = rng.random(n), rng.random((n, 2)), rng.random(n) * 3
    for extra in ({}, {"int_ior": "water", "ext_ior": 1.2}):
        ours = mi.load_dict({"type": "absorbingdielectric", **extra})
        ref = mi.load_dict({"type": "dielectric", **extra})
        b1, w1 = sample_batch(ours, wi, u1, u2, mode, t)
        b2, w2 = sample_batch(ref, wi, u1, u2, mode, t)
        for field in ("wo", "pdf", "eta", "sampled_type", "sampled_component"):
            assert np.array_equal(to_np(getattr(b1, field)), to_np(getattr(b2, field))), field
        assert np.array_equal(w1, w2)
    assert ours.flags() == ref.flags()
    assert [ours.flags(i) for i in range(2)] == [ref.flags(i) for i in range(2)]


def test_absorbing_scalar_variant():
    mi_local.register("scalar_rgb")
    ours = mi.load_dict({"type": "absorbingdielectric", "sigma_a": 2.0})
    ref = mi.load_dict({"type": "dielectric"})
    si = dr.zeros(mi.SurfaceInteraction3f)
    si.wi = dr.normalize(mi.Vector3f(0.3, 0.2, -0.5))
    si.sh_frame = mi.Frame3f(mi.Vector3f(0, 0, 1))
    si.t = 0.5
    b1, w1 = ours.sample(mi.BSDFContext(), si, 0.7, mi.Point2f(0.5, 0.5))
    b2, w2 = ref.sample(mi.BSDFContext(), si, 0.7, mi.Point2f(0.5, 0.5))
    assert dr.all(b1.wo == b2.wo) and b1.pdf == b2.pdf
    assert np.allclose(np.array(w1), np.array(w2) * math.exp(-1.0), rtol=1e-6)


def test_absorption_only_from_inside():
    sigma = [0.5, 1.0, 4.0]
    ours = mi.load_dict({"type": "absorbingdielectric", "scale": 2.0,
                         "sigma_a": {"type": "rgb", "value": sigma}})
    ref = mi.load_dict({"type": "dielectric"})
    n = 4000
    wi = unit_dirs(n, 3)
    rng = np.random.default_rng(4)
    u1, u2, t = rng.random(n), rng.random((n, 2)), rng.random(n) * 2
    _, w1 = sample_batch(ours, wi, u1, u2, RAD, t)
    _, w2 = sample_batch(ref, wi, u1, u2, RAD, t)
    atten = np.where(wi[:, 2:3] < 0, np.exp(-2.0 * np.outer(t, sigma)), 1.0)
    assert np.allclose(w1, w2 * atten, rtol=2e-5, atol=1e-30)


def test_sigma_inf_terminates_cleanly():
    ours = mi.load_dict({"type": "absorbingdielectric",
                         "sigma_a": {"type": "rgb", "value": [1.0, math.inf, 1.0]}})
    full = mi.load_dict({"type": "absorbingdielectric", "sigma_a": math.inf})
    n = 1000
    wi = unit_dirs(n, 5, sign=-1)
    rng = np.random.default_rng(6)
    u1, u2 = rng.random(n), rng.random((n, 2))
    for t in (np.full(n, 0.3), np.zeros(n)):
        _, w = sample_batch(ours, wi, u1, u2, RAD, t)
        assert np.isfinite(w).all()
        bs, w = sample_batch(full, wi, u1, u2, RAD, t)
        assert np.isfinite(w).all()
        if t[0] > 0:
            assert (w == 0).all() and (to_np(bs.pdf) == 0).all()
        else:  # no length travelled: no absorption, no 0 * inf
            assert (w > 0).all()
    g = mi.load_dict({"type": "glossydielectric", "sigma_a": math.inf, "exponent": 20})
    bs, w = sample_batch(g, wi, u1, u2, RAD, np.full(n, 0.3))
    assert np.isfinite(w).all() and (w == 0).all() and (to_np(bs.pdf) == 0).all()


def slab_transmittance(R, T):
    return (1 - R) ** 2 * T / (1 - R ** 2 * T ** 2)


def test_slab_path_sum_analytic():
    """Sum over the internal round trips of a slab, built from the plugin's samples."""
    beta, d = 0.7, 1.3
    b = mi.load_dict({"type": "absorbingdielectric", "sigma_a": beta})

    def event(wi_z, choose_r, t):
        bs, w = sample_batch(b, np.array([[0.0, 0.0, wi_z]]), np.array([0.0 if choose_r else 1.0]),
                             np.array([[0.5, 0.5]]), IMP, [t])
        return float(to_np(bs.pdf)[0]) * float(w[0, 0])

    enter = event(1.0, False, 5.0)   # outside -> inside
    bounce = event(-1.0, True, d)    # arrives from inside after d, reflects
    leave = event(-1.0, False, d)    # arrives from inside after d, leaves
    total = sum(enter * bounce ** (2 * k) * leave for k in range(200))
    R = float(mi.fresnel(mi.Float(1.0), mi.Float(ETA))[0][0])
    assert total == pytest.approx(slab_transmittance(R, math.exp(-beta * d)), rel=1e-5)


def test_slab_render_analytic():
    """A radiancemeter looks through a thick slab at normal incidence onto an emitter."""
    beta, d, spp = 0.4, 2.0, 200_000
    T = mi.ScalarTransform4f
    scene = mi.load_dict({
        "type": "scene",
        "integrator": {"type": "path", "max_depth": 200, "rr_depth": 300},
        "sensor": {"type": "radiancemeter", "origin": [0, 0, 10], "direction": [0, 0, -1],
                   "sampler": {"type": "independent", "sample_count": spp},
                   "film": {"type": "hdrfilm", "width": 1, "height": 1,
                            "rfilter": {"type": "box"}, "pixel_format": "rgb"}},
        "slab": {"type": "cube", "to_world": T().scale([50, 50, d / 2]),
                 "bsdf": {"type": "absorbingdielectric", "sigma_a": beta}},
        "light": {"type": "rectangle", "to_world": T().translate([0, 0, -5]).scale(100),
                  "emitter": {"type": "area", "radiance": 1.0}},
    })
    value = float(np.array(mi.render(scene)).ravel()[0])
    R = float(mi.fresnel(mi.Float(1.0), mi.Float(ETA))[0][0])
    expected = slab_transmittance(R, math.exp(-beta * d))
    # each sample is 0 or 1: a binomial standard error
    se = math.sqrt(expected * (1 - expected) / spp)
    assert abs(value - expected) < 4 * se + 1e-6


def render_stats(scene_dict, seeds, spp):
    scene = mi.load_dict(scene_dict)
    means = [np.array(mi.render(scene, seed=s, spp=spp)).mean(axis=(0, 1)) for s in seeds]
    return np.array(means)


@pytest.mark.slow
@pytest.mark.parametrize("shape", ["sphere", "slab", "cube"])
def test_render_matches_volpath_reference(shape):
    seeds, spp = range(12), 16
    ours = render_stats(glass_scene(shape, "absorbing", res=40), seeds, spp)
    ref = render_stats(glass_scene(shape, "reference", res=40), [100 + s for s in seeds], spp)
    se = np.sqrt(ours.var(0, ddof=1) / len(ours) + ref.var(0, ddof=1) / len(ref))
    z = (ours.mean(0) - ref.mean(0)) / se
    assert np.all(np.abs(z) < 3.0), z


def lecture_refraction(wi, eta_ratio_int_ext):
    """t = eta v + (eta C1 - sqrt(1 + eta^2 (C1^2 - 1))) n, v = -wi, n facing wi's side."""
    wi = np.asarray(wi, dtype=np.float64)
    outside = wi[:, 2] >= 0
    n = np.where(outside[:, None], [0, 0, 1.0], [0, 0, -1.0])
    eta = np.where(outside, 1.0 / eta_ratio_int_ext, eta_ratio_int_ext)  # n_1 / n_2
    v = -wi
    c1 = np.sum(n * -v, axis=1)
    k = 1 + eta ** 2 * (c1 ** 2 - 1)
    t = eta[:, None] * v + (eta * c1 - np.sqrt(np.maximum(k, 0)))[:, None] * n
    return t, k


@pytest.mark.parametrize("name", ["absorbingdielectric", "glossydielectric"])
def test_refracted_vector_and_tir_match_lecture(name):
    extra = {"exponent": 1e9} if name == "glossydielectric" else {}
    b = mi.load_dict({"type": name, **extra})
    n = 20000
    wi = unit_dirs(n, 7)
    wi = wi[np.abs(wi[:, 2]) > 1e-3]
    t_ref, k = lecture_refraction(wi, ETA)
    eta = float(mi.fresnel(mi.Float(1.0), mi.Float(ETA))[2][0])
    # sample1 -> 1: transmission wherever it exists
    bs, w = sample_batch(b, wi, np.full(len(wi), 0.999999), np.full((len(wi), 2), 0.5), RAD)
    wo = to_np(bs.wo)
    transmitted = to_np(bs.sampled_component) == 1
    clear = np.abs(k) > 1e-5
    # TIR exactly where 1 + eta^2 (C1^2 - 1) < 0
    assert np.array_equal(transmitted[clear], (k >= 0)[clear])
    ok = transmitted & clear
    tol = 1e-5 if name == "absorbingdielectric" else 1e-3
    assert np.abs(wo[ok] - t_ref[ok]).max() < tol
    assert eta == pytest.approx(ETA, rel=1e-6)


@pytest.mark.parametrize("sigma", [0.0, 0.8])
def test_absorbing_weights_at_most_one(sigma):
    b = mi.load_dict({"type": "absorbingdielectric", "sigma_a": sigma})
    n = 20000
    wi = unit_dirs(n, 8)
    rng = np.random.default_rng(9)
    u1, u2, t = rng.random(n), rng.random((n, 2)), rng.random(n)
    _, w = sample_batch(b, wi, u1, u2, IMP, t)  # importance: no eta^2 scaling
    assert np.isfinite(w).all() and w.max() <= 1.0 + 1e-6
    bs, w = sample_batch(b, wi, u1, u2, RAD, t)  # radiance: divide the eta_ti^2 out
    e = to_np(bs.eta)
    w_div = np.where(to_np(bs.sampled_component)[:, None] == 1, w * e[:, None] ** 2, w)
    assert w_div.max() <= 1.0 + 1e-5


# ----------------------------------------------------------------- glossydielectric


CHI2_ANGLES = {"outside": 35.0, "grazing outside": 80.0, "inside": 160.0,
               "beyond critical": 125.0}


@pytest.mark.parametrize("p", [10, 100, 1000])
@pytest.mark.parametrize("where", list(CHI2_ANGLES))
def test_glossy_chi2_radiance(p, where, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)  # chi2 writes chi2_data.py on failure
    axis = (0, 0, 1) if p >= 100 else None
    test = chi2_test({"type": "glossydielectric", "exponent": p}, wi_deg(CHI2_ANGLES[where]),
                     lobe_axis=axis, ctx=mi.BSDFContext(RAD))
    assert test.run(), test.messages


@pytest.mark.parametrize("p", [10, 100, 1000])
@pytest.mark.parametrize("where", ["outside", "inside", "beyond critical"])
def test_glossy_chi2_importance(p, where, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    axis = (0, 0, 1) if p >= 100 else None
    test = chi2_test({"type": "glossydielectric", "exponent": p}, wi_deg(CHI2_ANGLES[where]),
                     lobe_axis=axis, ctx=mi.BSDFContext(IMP))
    assert test.run(), test.messages


@pytest.mark.parametrize("mode", [RAD, IMP])
def test_glossy_weight_is_eval_over_pdf(mode):
    b = mi.load_dict({"type": "glossydielectric", "exponent": 30,
                      "sigma_a": {"type": "rgb", "value": [0.1, 0.5, 2.0]}})
    n = 20000
    wi = unit_dirs(n, 10)
    rng = np.random.default_rng(11)
    u1, u2, t = rng.random(n), rng.random((n, 2)), rng.random(n)
    bs, w = sample_batch(b, wi, u1, u2, mode, t)
    si = make_si(vec(wi), n)
    si.t = mi.Float(t.astype(np.float32))
    value, pdf = b.eval_pdf(mi.BSDFContext(mode), si, bs.wo)
    value, pdf = to_np(value), to_np(pdf)
    valid = to_np(bs.pdf) > 0
    assert valid.mean() > 0.7 and np.isfinite(w).all()
    assert np.allclose(to_np(bs.pdf)[valid], pdf[valid], rtol=1e-4)
    assert np.allclose(w[valid], value[valid] / pdf[valid, None], rtol=1e-4, atol=1e-7)
    if mode == RAD:  # energy: reflection weights <= 1, transmission <= eta_ti^2
        e = to_np(bs.eta)
        w_div = np.where(to_np(bs.sampled_component)[:, None] == 1, w * e[:, None] ** 2, w)
        assert w_div.max() <= 1.0 + 1e-5


def test_glossy_importance_is_exact_adjoint():
    b = mi.load_dict({"type": "glossydielectric", "exponent": 12})
    n = 50000
    wi, wo = unit_dirs(n, 12), unit_dirs(n, 13)
    f_imp = to_np(b.eval(mi.BSDFContext(IMP), make_si(vec(wi), n), vec(wo)))[:, 0]
    f_rad = to_np(b.eval(mi.BSDFContext(RAD), make_si(vec(wo), n), vec(wi)))[:, 0]
    expected = f_rad * np.abs(wo[:, 2]) / np.abs(wi[:, 2])
    assert (f_imp > 0).mean() > 0.2
    assert np.allclose(f_imp, expected, rtol=2e-4, atol=1e-6)


@pytest.mark.parametrize("mode", [RAD, IMP])
@pytest.mark.parametrize("theta", [40.0, 150.0, 125.0])
def test_glossy_large_p_tends_to_dielectric(mode, theta):
    n = 200_000
    wi = np.tile(wi_deg(theta), (n, 1))
    rng = np.random.default_rng(14)
    u1, u2 = rng.random(n), rng.random((n, 2))
    g = mi.load_dict({"type": "glossydielectric", "exponent": 1e5})
    d = mi.load_dict({"type": "dielectric"})
    bs_g, w_g = sample_batch(g, wi, u1, u2, mode)
    bs_d, w_d = sample_batch(d, wi, u1, u2, mode)
    for comp in (0, 1):
        eg = np.where(to_np(bs_g.sampled_component) == comp, w_g[:, 0], 0).mean()
        ed = np.where(to_np(bs_d.sampled_component) == comp, w_d[:, 0], 0).mean()
        assert eg == pytest.approx(ed, rel=0.02, abs=2e-3), (comp, eg, ed)


@pytest.mark.slow
def test_glossy_ptracer_agrees_with_path():
    T = mi.ScalarTransform4f

    def scene(integrator):
        return {
            "type": "scene",
            "integrator": {"type": integrator, "max_depth": 8, "hide_emitters": True},
            "sensor": {"type": "perspective", "fov": 30,
                       "to_world": T().look_at(origin=[0, -4, 2.5], target=[0, 0, 0.5], up=[0, 0, 1]),
                       "sampler": {"type": "independent", "sample_count": 16},
                       "film": {"type": "hdrfilm", "width": 24, "height": 24,
                                "rfilter": {"type": "box"}, "pixel_format": "rgb"}},
            "ball": {"type": "sphere", "center": [0, 0, 0.8], "radius": 0.7,
                     "bsdf": {"type": "glossydielectric", "exponent": 20,
                              "sigma_a": {"type": "rgb", "value": [0.1, 0.4, 0.8]}}},
            "floor": {"type": "rectangle", "to_world": T().scale(3),
                      "bsdf": {"type": "diffuse", "reflectance": 0.6}},
            "lamp": {"type": "rectangle", "to_world": T().translate([0.5, 0, 3]).scale(0.7),
                     "flip_normals": True,
                     "emitter": {"type": "area", "radiance": 8.0}},
        }

    a = render_stats(scene("path"), range(10), 16)
    b = render_stats(scene("ptracer"), range(50, 60), 16)
    se = np.sqrt(a.var(0, ddof=1) / len(a) + b.var(0, ddof=1) / len(b))
    z = (a.mean(0) - b.mean(0)) / se
    assert np.all(np.abs(z) < 3.5), (a.mean(0), b.mean(0), z)


# ----------------------------------------------------------------- parameters, scenes


@pytest.mark.parametrize("name", ["absorbingdielectric", "glossydielectric"])
@pytest.mark.parametrize("param,value", [
    ("int_ior", 0.0), ("int_ior", -1.5), ("int_ior", math.nan), ("int_ior", "unobtainium"),
    ("ext_ior", math.nan), ("ext_ior", 0.0), ("sigma_a", -0.1), ("sigma_a", math.nan),
    ("sigma_a", {"type": "rgb", "value": [0.1, -2.0, 0.3]}),
    ("sigma_a", {"type": "rgb", "value": [0.1, math.nan, 0.3]}), ("scale", -1.0),
])
def test_bad_input_names_parameter(name, param, value):
    with pytest.raises(Exception, match=f"{name}: parameter '{param}'"):
        mi.load_dict({"type": name, param: value})


@pytest.mark.parametrize("value", [-1.0, math.nan, math.inf])
def test_bad_exponent(value):
    with pytest.raises(Exception, match="parameter 'exponent'"):
        mi.load_dict({"type": "glossydielectric", "exponent": value})


def test_ior_names_and_unbounded_sigma():
    b = mi.load_dict({"type": "absorbingdielectric", "int_ior": "water", "ext_ior": "1.0",
                      "sigma_a": {"type": "rgb", "value": [3.0, 0.5, 100.0]}})
    params = mi.traverse(b)
    assert params["eta"][0] == pytest.approx(1.333)
    assert np.allclose(np.array(params["sigma_a.value"]).ravel(), [3.0, 0.5, 100.0])
    # a sweep through traverse: the values are opaque variables, no rebuild
    params["scale"] = 0.5
    params["eta"] = 1.7
    params.update()
    assert b.to_string().count("eta=1.7") == 1
    with pytest.raises(ParameterError, match="eta"):
        params["eta"] = -1.0
        params.update()


def test_spectral_rgb_sigma_above_one_is_rescaled():
    mi_local.register("llvm_ad_spectral")
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        b = mi.load_dict({"type": "absorbingdielectric",
                          "sigma_a": {"type": "rgb", "value": [3.0, 3.0, 3.0]}})
    assert any("spectral" in str(w.message) for w in caught)
    assert mi.traverse(b)["scale"][0] == pytest.approx(3.0)
    with pytest.raises(Exception, match="parameter 'sigma_a'"):
        mi.load_dict({"type": "absorbingdielectric",
                      "sigma_a": {"type": "rgb", "value": [1.0, math.inf, 1.0]}})


@pytest.mark.parametrize("name", ["glass_absorbing", "glass_absorbing_ref", "glass_glossy",
                                  "glass_glossy_ref"])
def test_scenes_render_finite(name):
    scene = mi.load_file(str(SCENES / f"{name}.xml"), res="24", spp="4")
    img = np.array(mi.render(scene))
    assert np.isfinite(img).all() and img.mean() > 0.01


def test_bench_cases_load():
    cases = bench_cases(res=16)
    assert len(cases) >= 2
    for case in cases:
        assert {"label", "ours", "builtin", "ours_name", "builtin_name"} <= set(case)
        mi.load_dict(case["ours"])
        mi.load_dict(case["builtin"])
