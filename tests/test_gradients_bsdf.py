"""Gradients at the BSDF level, and the textured exponent's values.

BSDF level: ``dr.forward`` of ``eval`` (f cos_o) on a batch of direction
pairs against central differences of the float64 reference
(mi_local.stability.reference).
"""

from __future__ import annotations

import math

import drjit as dr
import mitsuba as mi
import numpy as np
import pytest
from helpers import exponent_texture, make_si, to_np, vec

import mi_local
from mi_local.descriptor import params_of
from mi_local.registry import plugin_classes
from mi_local.stability import reference

T = mi.ScalarTransform4f

# ----------------------------------------------------------------------------
# BSDF level: d(eval)/d(parameter) against the float64 reference
# ----------------------------------------------------------------------------

RNG = np.random.default_rng(12)


def _dirs(n: int, upper: bool, rng=None) -> np.ndarray:
    rng = RNG if rng is None else rng
    v = rng.normal(size=(n, 3))
    v /= np.linalg.norm(v, axis=1, keepdims=True)
    if upper:
        v[:, 2] = np.abs(v[:, 2]) + 0.05
        v /= np.linalg.norm(v, axis=1, keepdims=True)
    return v


def with_gradient(plugin: dict, key: str):
    """(the loaded plugin, theta): parameter ``key`` replaced by its value + theta, theta = 0
    with gradients enabled, so that dr.forward(theta) gives derivatives in ``key``."""
    bsdf = mi.load_dict(plugin)
    params = mi.traverse(bsdf)
    x0 = type(params[key])(params[key])
    theta = mi.Float(0.0)
    dr.enable_grad(theta)
    params[key] = x0 + theta
    params.update()
    return bsdf, theta


def eval_derivative(plugin: dict, key: str, wi, wo, t: float = 0.0) -> np.ndarray:
    """dr.forward of eval (first channel) in the parameter ``key``."""
    bsdf, theta = with_gradient(plugin, key)
    si = make_si(vec(wi), len(wi))
    si.t = mi.Float(t)
    value = bsdf.eval(mi.BSDFContext(), si, vec(wo))
    dr.forward(theta)
    return to_np(dr.grad(value))[:, 0]


def reference_derivative(plugin: str, params: dict, name: str, h: float, wi, wo) -> np.ndarray:
    up = reference.eval_cos(plugin, {**params, name: params[name] + h}, wi, wo)
    down = reference.eval_cos(plugin, {**params, name: params[name] - h}, wi, wo)
    return (up - down) / (2.0 * h)


def _eval_cases() -> list[tuple[str, dict, str, str]]:
    """(plugin, parameters, name, traversed key) of every registered BSDF whose class names a
    reflection model in ``REFERENCE``: each differentiable number or texture parameter at the
    plugin's declared defaults, under each normalization the reference writes."""
    cases = []
    for cls in plugin_classes():
        if cls.KIND != "bsdf" or cls.REFERENCE not in ("lambert", "phong", "blinnphong"):
            continue
        diff = [p for p in params_of(cls) if p.kind in ("float", "texture") and not p.custom
                and "differentiable" in (p.flags or ())]
        base = {p.name: float(p.default) for p in diff}
        norms = [n for p in params_of(cls) if p.name == "normalization" for n in p.choices
                 if n in ("energy", "classic")] or [None]
        for n in norms:
            params = base if n is None else {**base, "normalization": n}
            cases += [(cls.NAME, params, p.name, p.name if p.kind == "float" else
                       f"{p.name}.value") for p in diff]
    return cases


EVAL_CASES = _eval_cases()


@pytest.mark.parametrize("plugin, params, name, key", EVAL_CASES,
                         ids=[f"{c[0]}-{c[1].get('normalization', '')}-{c[2]}" for c in EVAL_CASES])
def test_eval_derivative_matches_reference(plugin, params, name, key):
    n = 2000
    wi, wo = _dirs(n, True), _dirs(n, True)
    wo[: n // 2] = wi[: n // 2] * np.array([-1, -1, 1]) + 0.1 * RNG.normal(size=(n // 2, 3))
    wo /= np.linalg.norm(wo, axis=1, keepdims=True)
    got = eval_derivative({"type": plugin, **params}, key, wi, wo)
    h = 1e-4 * max(abs(params[name]), 1.0)
    expected = reference_derivative(plugin, params, name, h, wi, wo)
    scale = np.abs(expected).max()
    assert scale > 0
    np.testing.assert_allclose(got, expected, rtol=1e-3, atol=1e-4 * scale)


GD_REF = {"exponent": 30.0, "eta": 1.5, "sigma_a": 0.4, "scale": 1.5, "t": 2.0,
          "specular_reflectance": 0.9, "specular_transmittance": 0.8}
GD_KEYS = {"exponent": "exponent", "eta": "eta", "sigma_a": "sigma_a.value", "scale": "scale",
           "specular_reflectance": "specular_reflectance.value",
           "specular_transmittance": "specular_transmittance.value"}


@pytest.mark.parametrize("name", list(GD_KEYS))
def test_glossydielectric_eval_derivative(name):
    n = 3000
    # its own generator: the cases above (one per registered BSDF parameter) do not shift it
    rng = np.random.default_rng(13)
    wi, wo = _dirs(n, False, rng), _dirs(n, False, rng)
    # a third near the mirror direction, a third near the refracted one
    wo[: n // 3] = wi[: n // 3] * np.array([-1, -1, 1]) + 0.15 * rng.normal(size=(n // 3, 3))
    wo[n // 3: 2 * n // 3] = -wi[n // 3: 2 * n // 3] + 0.15 * rng.normal(size=(n // 3, 3))
    wo /= np.linalg.norm(wo, axis=1, keepdims=True)
    plugin = {"type": "glossydielectric", "int_ior": GD_REF["eta"], "ext_ior": 1.0,
              **{k: GD_REF[k] for k in GD_KEYS if k != "eta"}}
    got = eval_derivative(plugin, GD_KEYS[name], wi, wo, t=GD_REF["t"])
    h = 1e-4 * max(abs(GD_REF[name]), 1.0)
    expected = reference_derivative("glossydielectric", GD_REF, name, h, wi, wo)
    scale = np.abs(expected).max()
    assert scale > 0
    # Near the critical angle (from inside) float32's R itself differs from float64's
    # by up to 1.3 % (R is steep there; the stability table bounds that value error),
    # and a derivative carries the value's relative error: it widens the tolerance.
    si = make_si(vec(wi), len(wi))
    si.t = mi.Float(GD_REF["t"])
    value = to_np(mi.load_dict(plugin).eval(mi.BSDFContext(), si, vec(wo)))[:, 0]
    ref = reference.eval_cos("glossydielectric", GD_REF, wi, wo)
    value_error = np.abs(value - ref) / np.maximum(np.abs(ref), 1e-30)
    tol = (2e-3 + 2.0 * value_error) * np.abs(expected) + 1e-4 * scale
    bad = np.abs(got - expected) > tol
    assert not bad.any(), (name, got[bad][:4], expected[bad][:4], value_error[bad][:4])
    assert np.median(value_error[ref > 0]) < 1e-5  # the widening is local


def test_absorbingdielectric_weight_derivative():
    """The sampled weight of the delta dielectric carries dR/R (reflection) and
    dT/T * d(atten)/atten (transmission from inside): its expectation's
    derivative in eta and sigma_a against the float64 Fresnel and Beer-Lambert."""
    eta, sigma, t = 1.5, 0.4, 2.0
    cos = np.array([0.9, 0.5, 0.2, -0.9, -0.5])
    wi = np.column_stack([np.sqrt(1 - cos**2), np.zeros_like(cos), cos])
    for key, name in (("eta", "eta"), ("sigma_a.value", "sigma_a")):
        bsdf, theta = with_gradient({"type": "absorbingdielectric", "int_ior": eta,
                                     "ext_ior": 1.0, "sigma_a": sigma}, key)
        expected = np.zeros(len(cos))
        got = np.zeros(len(cos))
        for u in (0.0, 0.99999):  # reflect, then transmit (where R < 1: TIR reflects again)
            si = make_si(vec(wi), len(wi))
            si.t = mi.Float(t)
            bs, weight = bsdf.sample(mi.BSDFContext(), si, mi.Float(np.full(len(cos), u, np.float32)),
                                     mi.Point2f(0.5, 0.5))
            dr.forward(theta, dr.ADFlag.ClearVertices)
            refl = (to_np(bs.sampled_type).astype(np.int64) & int(mi.BSDFFlags.DeltaReflection)) != 0
            r = reference.fresnel(cos, eta)[0]
            prob = np.where(refl, r, 1 - r)
            count = refl if u == 0.0 else ~refl
            got += np.where(count, prob * to_np(dr.grad(weight))[:, 0], 0.0)

        def expected_weight(e, s):
            r, eta_ti = reference.fresnel(cos, e)
            atten = np.where(cos < 0, np.exp(-s * t), 1.0)
            return (r + (1 - r) * eta_ti**2) * atten

        h = 1e-5
        if name == "eta":
            expected = (expected_weight(eta + h, sigma) - expected_weight(eta - h, sigma)) / (2 * h)
        else:
            expected = (expected_weight(eta, sigma + h) - expected_weight(eta, sigma - h)) / (2 * h)
        np.testing.assert_allclose(got, expected, rtol=2e-3, atol=1e-5, err_msg=name)


# ----------------------------------------------------------------------------
# The textured exponent: values, refusals, and a constant that stays a float
# ----------------------------------------------------------------------------

#: the BSDFs with a float that may be a texture (the exponent)
TEXTURED = [cls.NAME for cls in plugin_classes() if cls.KIND == "bsdf"
            and any(p.textured and p.name == "exponent" for p in params_of(cls))]


@pytest.mark.parametrize("plugin", TEXTURED)
def test_textured_exponent_is_the_exponent_per_texel(plugin):
    """A 2x1 texture (p = 5 | p = 400) gives, at each uv, the float model's eval."""
    wi, wo = _dirs(500, True), _dirs(500, True)
    wo[:250] = wi[:250] * np.array([-1, -1, 1]) + 0.05 * RNG.normal(size=(250, 3))
    wo /= np.linalg.norm(wo, axis=1, keepdims=True)
    textured = mi.load_dict({"type": plugin, "exponent": exponent_texture([[5.0, 400.0]])})
    for u, p in ((0.25, 5.0), (0.75, 400.0)):
        si = make_si(vec(wi), len(wi))
        si.uv = mi.Point2f(u, 0.5)
        got = to_np(textured.eval(mi.BSDFContext(), si, vec(wo)))
        plain = mi.load_dict({"type": plugin, "exponent": p})
        expected = to_np(plain.eval(mi.BSDFContext(), make_si(vec(wi), len(wi)), vec(wo)))
        np.testing.assert_allclose(got, expected, rtol=1e-6, atol=1e-7)


@pytest.mark.parametrize("plugin", TEXTURED)
@pytest.mark.parametrize("bad, message", [(-1.0, "non-negative"), (math.nan, "NaN"),
                                          (math.inf, "finite")])
def test_textured_exponent_bad_texels_are_refused(plugin, bad, message):
    with pytest.raises(Exception, match=rf"{plugin}: parameter 'exponent' .*{message}.*uv"):
        mi.load_dict({"type": plugin, "exponent": exponent_texture([[20.0, bad]])})


@pytest.mark.parametrize("plugin", TEXTURED)
def test_constant_exponent_stays_an_opaque_float(plugin):
    """A number is no texture: traversed as one opaque Float (the kernel of a
    constant exponent is the one of before textures: 1779 operations for phong's
    test_reflection_models sphere, measured at both commits)."""
    params = mi.traverse(mi.load_dict({"type": plugin, "exponent": 25.0}))
    assert isinstance(params["exponent"], mi.Float)
    assert not [k for k in params.keys() if k.startswith("exponent.")]


def test_textured_exponent_in_scalar_rgb():
    mi_local.register("scalar_rgb")
    bsdf = mi.load_dict({"type": "phong", "exponent": exponent_texture([[5.0, 400.0]])})
    si = dr.zeros(mi.SurfaceInteraction3f)
    si.wi = mi.Vector3f(0, 0, 1)
    si.sh_frame = mi.Frame3f(mi.Vector3f(0, 0, 1))
    si.uv = mi.Point2f(0.75, 0.5)
    value = bsdf.eval(mi.BSDFContext(), si, mi.Vector3f(0, 0, 1))
    plain = mi.load_dict({"type": "phong", "exponent": 400.0}).eval(mi.BSDFContext(), si,
                                                                     mi.Vector3f(0, 0, 1))
    assert abs(value[0] - plain[0]) <= 1e-5 * plain[0]


