"""d3dpoint and d3dspot: against the built-in point/spot, the attenuation and spot
factor against the lecture's formulas, every integrator, parameters and bad input."""

from __future__ import annotations

import math

import drjit as dr
import mitsuba as mi
import numpy as np
import pytest

import mi_local
from mi_local.attenuation import attenuation, cone_cosines, spot_factor

T = mi.ScalarTransform4f
SPOT_FRAME = T().look_at([0, 4, 0.5], [0, 0, 0], [0, 0, 1])


def diffuse_scene(light: dict, integrator: str = "path", res: int = 32, spp: int = 4, **extra):
    scene = {
        "type": "scene",
        "integrator": {"type": integrator, **({} if integrator == "direct" else {"max_depth": 3})},
        "sensor": {
            "type": "perspective",
            "fov": 45,
            "to_world": T().look_at([0, 1.5, 5], [0, 0, 0], [0, 1, 0]),
            "film": {"type": "hdrfilm", "width": res, "height": res, "rfilter": {"type": "box"}},
            "sampler": {"type": "independent", "sample_count": spp},
        },
        "floor": {
            "type": "rectangle",
            "to_world": T().translate([0, -1, 0]).rotate([1, 0, 0], -90).scale(3),
            "bsdf": {"type": "diffuse"},
        },
        "ball": {"type": "sphere", "bsdf": {"type": "diffuse", "reflectance": {
            "type": "rgb", "value": [0.7, 0.3, 0.2]}}},
        "light": light,
    }
    scene.update(extra)
    return mi.load_dict(scene)


def render(scene, seed: int = 0) -> np.ndarray:
    return np.array(mi.render(scene, seed=seed))


def interaction(points) -> mi.Interaction3f:
    points = np.asarray(points, dtype=np.float32)
    it = dr.zeros(mi.Interaction3f, len(points))
    it.p = mi.Point3f(points.T)
    return it


def radiant(emitter, points) -> np.ndarray:
    """The first channel of sample_direction's value toward each point."""
    _, value = emitter.sample_direction(interaction(points), mi.Point2f(0.5, 0.5))
    return np.array(value)[0]


def rgb(v):
    return {"type": "rgb", "value": [v, v, v] if np.isscalar(v) else v}


# --------------------------------------------------------------- d3dpoint


@pytest.mark.parametrize("integrator", ["path", "direct", "volpath", "ptracer"])
def test_d3dpoint_matches_point(integrator):
    light = {"position": [1, 3, 2], "intensity": rgb([5, 4, 3])}
    ref = render(diffuse_scene({"type": "point", **light}, integrator))
    img = render(diffuse_scene({"type": "d3dpoint", **light}, integrator))
    assert ref.mean() > 0
    np.testing.assert_allclose(img, ref, rtol=1e-5, atol=1e-7)


def test_d3dpoint_to_world_equals_position():
    em_a = mi.load_dict({"type": "d3dpoint", "position": [1, 2, 3]})
    em_b = mi.load_dict({"type": "d3dpoint", "to_world": T().translate([1, 2, 3])})
    pts = [[0, 0, 0], [2, -1, 0.5]]
    np.testing.assert_array_equal(radiant(em_a, pts), radiant(em_b, pts))
    assert list(em_a.bbox().center()) == [1, 2, 3]


def test_d3dpoint_spectral_matches_point():
    mi_local.register("llvm_ad_spectral")
    light = {"position": [1, 3, 2], "intensity": rgb([5, 4, 3])}
    for integrator in ("path", "ptracer"):
        ref = render(diffuse_scene({"type": "point", **light}, integrator, res=16))
        img = render(diffuse_scene({"type": "d3dpoint", **light}, integrator, res=16))
        assert ref.mean() > 0
        np.testing.assert_allclose(img, ref, rtol=1e-5, atol=1e-7)


# ------------------------------------------------------------ attenuation


def test_attenuation_formula():
    rng = np.random.default_rng(1)
    d = np.concatenate([rng.uniform(0.01, 20, 200), [0.5, 1.0, 7.0]]).astype(np.float32)
    for k in ([0, 0, 1], [1, 0, 0], [1, 0.5, 0.25], [0, 2, 0], [0.3, 0, 3]):
        for light_range in (math.inf, 7.0):
            value = np.array(
                attenuation(mi.Float(d * d), mi.Vector3f(*k), mi.Float(light_range))
            )
            dd = d.astype(np.float64)
            expected = 1.0 / (k[0] + k[1] * dd + k[2] * dd * dd)
            expected[dd > light_range] = 0.0
            np.testing.assert_allclose(value, expected, rtol=2e-6)
            if light_range == 7.0:
                assert value[-1] > 0  # exactly at the range: still lit


def test_d3dpoint_attenuation_through_the_emitter():
    k = [1.0, 0.5, 0.25]
    em = mi.load_dict({"type": "d3dpoint", "position": [0, 0, 0], "intensity": rgb(3.0),
                       "attenuation": "1, 0.5, 0.25", "range": 4.0})
    d = np.array([0.5, 1, 2, 3.9, 4.1, 10])
    pts = np.stack([d * 0.6, d * 0.8, 0 * d], axis=1)
    expected = 3.0 / (k[0] + k[1] * d + k[2] * d * d)
    expected[d > 4] = 0.0
    np.testing.assert_allclose(radiant(em, pts), expected, rtol=1e-5)
    ds, _ = em.sample_direction(interaction(pts), mi.Point2f(0.5, 0.5))
    value = np.array(em.eval_direction(interaction(pts), ds))[0]
    np.testing.assert_allclose(value, expected, rtol=1e-5)
    assert np.all(np.array(em.pdf_direction(interaction(pts), ds)) == 0)


def test_attenuation_is_traversable():
    scene = diffuse_scene({"type": "d3dpoint", "position": [1, 3, 2], "intensity": rgb(5)})
    base = render(scene)
    params = mi.traverse(scene)
    params["light.attenuation"] = mi.Vector3f(0, 0, 4)
    params.update()
    np.testing.assert_allclose(render(scene), base / 4, rtol=1e-5, atol=1e-8)
    params["light.range"] = 0.5  # nothing is that close to the light
    params.update()
    assert render(scene).max() == 0
    params["light.attenuation"] = mi.Vector3f(0, 0, 0)
    with pytest.raises(Exception, match="parameter 'attenuation'"):
        params.update()


# ------------------------------------------------------------ spot factor


def spot_reference(rho, cos_inner, cos_outer, falloff):
    rho = np.asarray(rho, np.float64)
    band = cos_inner - cos_outer
    out = np.zeros_like(rho)
    out[rho > cos_inner] = 1.0
    between = (rho > cos_outer) & (rho <= cos_inner)
    if np.any(between):
        out[between] = ((rho[between] - cos_outer) / band) ** falloff
    return out


@pytest.mark.parametrize("falloff", [0.0, 1.0, 10.0, 0.5])
@pytest.mark.parametrize("theta, phi", [(30.0, 60.0), (10.0, 170.0), (1.0, 2.0), (40.0, 40.0)])
def test_spot_factor_formula(theta, phi, falloff):
    ci, co = (np.float32(c) for c in cone_cosines(theta, phi))
    rng = np.random.default_rng(0)
    lo = max(float(co) - 0.05, -1.0)
    rho = np.concatenate([
        rng.uniform(lo, 1.0, 500),
        [ci, co, np.nextafter(ci, 1), np.nextafter(ci, -1), np.nextafter(co, 1),
         np.nextafter(co, -1), 1.0, -1.0],
    ]).astype(np.float32)
    value = np.array(spot_factor(mi.Float(rho), mi.Float(ci), mi.Float(co), mi.Float(falloff)))
    expected = spot_reference(rho, float(ci), float(co), falloff)
    assert np.all(np.isfinite(value))
    np.testing.assert_allclose(value, expected, rtol=2e-5, atol=1e-7)
    n = 500
    # exactly at theta/2 the factor is 1 (0 for theta == phi: rho <= cos(phi/2) wins)
    assert value[n] == (1.0 if ci > co else 0.0)
    assert value[n + 1] == 0.0, "exactly at phi/2 the factor is 0"
    assert value[n + 2] == 1.0 and value[n + 5] == 0.0
    if falloff == 0.0:  # 1 everywhere inside the outer cone, no 0^0
        np.testing.assert_array_equal(value, (rho > co).astype(np.float32))
    if theta == phi:  # a hard edge
        np.testing.assert_array_equal(value, (rho > ci).astype(np.float32))


@pytest.mark.parametrize("falloff", [0.0, 1.0, 10.0])
def test_d3dspot_through_the_emitter(falloff):
    theta, phi = 30.0, 60.0
    em = mi.load_dict({"type": "d3dspot", "to_world": T().look_at([0, 0, 0], [0, 0, 1], [0, 1, 0]),
                       "intensity": rgb(2.0), "theta": theta, "phi": phi, "falloff": falloff})
    angles = np.radians([0, 5, 14, 16, 20, 25, 29, 31, 45, 90, 135])
    d = 2.0
    pts = np.stack([d * np.sin(angles), 0 * angles, d * np.cos(angles)], axis=1)
    ci, co = cone_cosines(theta, phi)
    expected = 2.0 * spot_reference(np.cos(angles), ci, co, falloff) / d**2
    np.testing.assert_allclose(radiant(em, pts), expected, rtol=1e-4, atol=1e-7)


def test_d3dspot_hard_edge_matches_spot():
    """theta == phi: the built-in spot with beam_width == cutoff_angle (no transition)."""
    for integrator in ("path", "ptracer"):
        ref = render(diffuse_scene({"type": "spot", "to_world": SPOT_FRAME, "cutoff_angle": 25,
                                    "beam_width": 25, "intensity": rgb(5)}, integrator))
        img = render(diffuse_scene({"type": "d3dspot", "to_world": SPOT_FRAME, "theta": 50,
                                    "phi": 50, "intensity": rgb(5)}, integrator))
        assert ref.mean() > 0
        np.testing.assert_allclose(img, ref, rtol=1e-4, atol=1e-6)


def test_d3dspot_between_cones_differs_from_spot_as_predicted():
    """Both lights inside the inner cone: equal; in the band: D3D (power of cosines) vs
    spot (linear in angle)."""
    spot = mi.load_dict({"type": "spot", "cutoff_angle": 30, "beam_width": 10})
    d3d = mi.load_dict({"type": "d3dspot", "theta": 20, "phi": 60, "falloff": 1})
    angles = np.radians([0, 5, 9, 15, 20, 25, 29, 35])
    pts = np.stack([np.sin(angles), 0 * angles, np.cos(angles)], axis=1)
    a, b = radiant(spot, pts), radiant(d3d, pts)
    np.testing.assert_allclose(a[:3], b[:3], rtol=1e-6)
    assert a[-1] == b[-1] == 0
    linear = (np.radians(30) - angles[3:7]) / np.radians(20)
    np.testing.assert_allclose(a[3:7], linear, rtol=1e-4)
    np.testing.assert_allclose(b[3:7], spot_reference(np.cos(angles[3:7]), *cone_cosines(20, 60),
                                                      1.0), rtol=1e-4)


def test_d3dspot_traverse():
    scene = diffuse_scene({"type": "d3dspot", "to_world": SPOT_FRAME, "theta": 20, "phi": 40,
                           "intensity": rgb(5)})
    base = render(scene)
    params = mi.traverse(scene)
    params["light.falloff"] = 0.0
    params["light.phi"] = 60.0
    params.update()
    wide = render(scene)
    assert wide.sum() > base.sum()
    params["light.phi"] = 10.0  # < theta
    with pytest.raises(Exception, match="parameter 'phi'"):
        params.update()


# ------------------------------------------------ all integrators, ptracer


LIGHTS = {
    "d3dpoint": {"type": "d3dpoint", "position": [1, 3, 2], "intensity": rgb(5),
                 "attenuation": "0.5, 0.2, 0.5", "range": 6.0},
    "d3dspot": {"type": "d3dspot", "to_world": SPOT_FRAME, "intensity": rgb(8), "theta": 30,
                "phi": 70, "falloff": 2, "attenuation": "0, 0.5, 1"},
}


@pytest.mark.parametrize("integrator", ["path", "direct", "volpath", "ptracer", "prb", "whitted"])
@pytest.mark.parametrize("light", sorted(LIGHTS))
def test_lights_render_finite_everywhere(light, integrator):
    img = render(diffuse_scene(LIGHTS[light], integrator, res=16))
    assert np.all(np.isfinite(img)) and img.mean() > 0


@pytest.mark.parametrize("light", ["d3dpoint", "d3dspot"])
def test_path_and_ptracer_agree(light):
    """Default attenuation: the light tracer's sample_ray and the path tracer's
    sample_direction describe the same light (within noise)."""
    desc = dict(LIGHTS[light])
    desc.pop("attenuation")
    desc.pop("range", None)
    a = render(diffuse_scene(desc, "path", res=32, spp=64))
    b = render(diffuse_scene(desc, "ptracer", res=32, spp=64))
    assert abs(a.mean() - b.mean()) < 0.03 * a.mean()
    blocks = lambda x: x.reshape(4, 8, 4, 8, 3).mean(axis=(1, 3))  # noqa: E731
    np.testing.assert_allclose(blocks(b), blocks(a), rtol=0.12, atol=0.01 * a.max())


# ------------------------------------------------------- the shared base


def test_the_lights_share_one_base():
    """Each light file holds its own model only; the samples, the parameters both
    lights read and the delta-light answers live once, in D3DLight."""
    from mi_local.emitters._d3dlight import D3DLight
    from mi_local.emitters.d3dpoint import D3DPoint
    from mi_local.emitters.d3dspot import D3DSpot

    shared = {"sample_direction", "eval_direction", "sample_position", "pdf_direction",
              "pdf_position", "sample_wavelengths", "eval", "bbox", "_init_light",
              "_emitted_wavelengths"}
    # traverse, the re-checks and to_string come from each light's PARAMS (mi_local.descriptor)
    model = {"_position", "_radiant", "sample_ray", "PARAMS", "parameters_changed"}
    assert shared <= set(vars(D3DLight))
    for cls in (D3DPoint, D3DSpot):
        assert issubclass(cls, D3DLight)
        assert not shared & set(vars(cls)), cls.__name__
        assert model <= set(vars(cls)), cls.__name__


@pytest.mark.parametrize("light", ["d3dpoint", "d3dspot"])
def test_direction_sample_fields(light):
    """A delta sample: pdf 1 and the light's position, except at distance 0 (pdf 0, value 0)."""
    desc = {"type": light, "to_world": T().look_at([0, 0, 3], [0, 0, 0], [0, 1, 0])}
    em = mi.load_dict(desc)
    pts = np.array([[0, 0, 3], [0.1, 0.2, 0], [0.5, -0.3, 1]], dtype=np.float32)
    ds, value = em.sample_direction(interaction(pts), mi.Point2f(0.5, 0.5))
    np.testing.assert_array_equal(np.array(ds.pdf), [0, 1, 1])
    assert np.array(ds.delta).all()
    np.testing.assert_allclose(np.array(ds.p).T, [[0, 0, 3]], atol=1e-6)  # one for all
    to_light = np.array([0, 0, 3]) - pts
    np.testing.assert_allclose(np.array(ds.dist), np.linalg.norm(to_light, axis=1), rtol=1e-6)
    np.testing.assert_allclose(np.array(ds.d).T[1:], (to_light / np.linalg.norm(
        to_light, axis=1, keepdims=True))[1:], rtol=1e-6)
    v = np.array(value)
    assert (v[:, 0] == 0).all() and (v[:, 1:] > 0).all()
    np.testing.assert_array_equal(np.array(em.eval_direction(interaction(pts), ds)), v)


def test_attenuation_clamps_to_the_largest_float():
    """1 / 0 (k0 = 0 at d = 0) is the largest finite float32, dr.largest, never inf."""
    value = attenuation(mi.Float(0.0), mi.Vector3f(0, 0, 1), mi.Float(float("inf")))
    assert float(value[0]) == dr.largest(mi.Float) == float(np.finfo(np.float32).max)


# -------------------------------------------------------------- bad input


BAD = [
    ({"type": "d3dspot", "theta": 50, "phi": 40}, "phi"),
    ({"type": "d3dspot", "theta": 0, "phi": 40}, "theta"),
    ({"type": "d3dspot", "theta": 20, "phi": 180}, "phi"),
    ({"type": "d3dspot", "theta": -5, "phi": 40}, "theta"),
    ({"type": "d3dspot", "theta": float("nan")}, "theta"),
    ({"type": "d3dspot", "falloff": -1}, "falloff"),
    ({"type": "d3dspot", "falloff": float("inf")}, "falloff"),
    ({"type": "d3dpoint", "attenuation": "0, 0, 0"}, "attenuation"),
    ({"type": "d3dpoint", "attenuation": "1, -0.5, 0"}, "attenuation"),
    ({"type": "d3dpoint", "attenuation": "1, nan, 0"}, "attenuation"),
    ({"type": "d3dpoint", "attenuation": "1, inf, 0"}, "attenuation"),
    ({"type": "d3dpoint", "attenuation": "1, 2"}, "attenuation"),
    ({"type": "d3dspot", "attenuation": "a, b, c"}, "attenuation"),
    ({"type": "d3dpoint", "range": 0.0}, "range"),
    ({"type": "d3dpoint", "range": -2.0}, "range"),
    ({"type": "d3dspot", "range": float("nan")}, "range"),
    ({"type": "d3dpoint", "position": [0, 0, 0], "to_world": T().translate([1, 0, 0])},
     "position"),
]


@pytest.mark.parametrize("desc, name", BAD, ids=[f"{d['type']}-{n}-{i}" for i, (d, n) in
                                                  enumerate(BAD)])
def test_bad_input_is_refused(desc, name):
    with pytest.raises(Exception, match=f"{desc['type']}: parameter '{name}'"):
        mi.load_dict(desc)


def test_infinite_range_is_accepted():
    em = mi.load_dict({"type": "d3dpoint", "range": float("inf"), "attenuation": "1 0 0"})
    np.testing.assert_allclose(radiant(em, [[1e4, 0, 0]]), [1.0])
