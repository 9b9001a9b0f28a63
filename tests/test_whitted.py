"""whitted: against direct, the ambient term, the three shading modes (analytic on
a quad, error ordering on icospheres), delta recursion, scenes and bad input."""

from __future__ import annotations

import warnings
from pathlib import Path

import drjit as dr
import mitsuba as mi
import numpy as np
import pytest

from mi_local.integrators.whitted import face_averaged_normals
from mi_local.meshgen import icosphere, mesh
from mi_local.params import MiLocalWarning

T = mi.ScalarTransform4f
SCENES = Path(__file__).resolve().parent.parent / "scenes"


def rgb(v):
    return {"type": "rgb", "value": [v, v, v] if np.isscalar(v) else v}


def sensor(res=32, spp=4, origin=(0, 1.5, 5), fov=45):
    return {
        "type": "perspective",
        "fov": fov,
        "to_world": T().look_at(list(origin), [0, 0, 0], [0, 1, 0]),
        "film": {"type": "hdrfilm", "width": res, "height": res, "rfilter": {"type": "box"},
                 "pixel_format": "rgba"},
        "sampler": {"type": "independent", "sample_count": spp},
    }


def floor_and_ball(bsdf_floor=None, bsdf_ball=None):
    return {
        "floor": {"type": "rectangle",
                  "to_world": T().translate([0, -1, 0]).rotate([1, 0, 0], -90).scale(3),
                  "bsdf": bsdf_floor or {"type": "diffuse"}},
        "ball": {"type": "sphere",
                 "bsdf": bsdf_ball or {"type": "diffuse", "reflectance": rgb([0.7, 0.3, 0.2])}},
    }


def scene(integrator: dict, shapes: dict, lights: dict | None = None, **kw):
    desc = {"type": "scene", "integrator": integrator, "sensor": sensor(**kw), **shapes}
    desc.update(lights or {})
    return mi.load_dict(desc)


def render(s, seed=0) -> np.ndarray:
    return np.array(mi.render(s, seed=seed))


POINT = {"light": {"type": "d3dpoint", "position": [1, 3, 2], "intensity": rgb([6, 5, 4])}}
SPOT = {"light": {"type": "d3dspot", "intensity": rgb(9), "theta": 30, "phi": 60,
                  "falloff": 2, "to_world": T().look_at([0.5, 4, 0.5], [0, -1, 0], [0, 0, 1])}}


# --------------------------------------------------------- whitted vs direct


@pytest.mark.parametrize("light", ["point", "spot", "builtin_point"])
@pytest.mark.parametrize("ball", ["diffuse", "lambert"])
def test_whitted_equals_direct(light, ball):
    lights = {"point": POINT, "spot": SPOT,
              "builtin_point": {"light": {"type": "point", "position": [1, 3, 2],
                                          "intensity": rgb(5)}}}[light]
    bsdf = {"type": ball, "reflectance": rgb([0.7, 0.3, 0.2])}
    shapes = floor_and_ball(bsdf_ball=bsdf)
    ref = render(scene({"type": "direct"}, shapes, lights))
    img = render(scene({"type": "whitted"}, shapes, lights))
    assert ref[..., :3].mean() > 0
    np.testing.assert_allclose(img, ref, rtol=1e-6, atol=1e-7)


def test_whitted_equals_direct_spectral():
    import mi_local

    mi_local.register("llvm_ad_spectral")
    shapes = floor_and_ball()
    ref = render(scene({"type": "direct"}, shapes, SPOT, res=16))
    img = render(scene({"type": "whitted", "ambient": rgb(0.0)}, shapes, SPOT, res=16))
    assert ref[..., :3].mean() > 0
    np.testing.assert_allclose(img, ref, rtol=1e-6, atol=1e-7)


def test_shadows_switch():
    shapes = floor_and_ball()
    lit = render(scene({"type": "whitted", "shadows": False}, shapes, POINT))
    shadowed = render(scene({"type": "whitted"}, shapes, POINT))
    assert np.all(lit >= shadowed - 1e-7)
    assert (lit - shadowed).max() > 0.01  # the ball's shadow on the floor


# ------------------------------------------------------------------ ambient


@pytest.mark.parametrize("bsdf", [
    {"type": "diffuse", "reflectance": rgb([0.7, 0.3, 0.2])},
    {"type": "lambert", "reflectance": rgb([0.7, 0.3, 0.2])},
    {"type": "phong", "diffuse_reflectance": rgb([0.7, 0.3, 0.2]), "specular_reflectance": 0.2},
])
def test_ambient_only_image_is_ka_La(bsdf):
    ambient = [0.5, 0.8, 0.25]
    s = scene({"type": "whitted", "ambient": rgb(ambient)}, floor_and_ball(bsdf, bsdf))
    img = render(s)
    covered = img[..., 3] == 1
    assert covered.mean() > 0.5
    expected = np.array([0.7, 0.3, 0.2]) * np.array(ambient)
    np.testing.assert_allclose(img[covered][:, :3], np.broadcast_to(expected, (covered.sum(), 3)),
                               rtol=1e-6)
    assert np.all(img[img[..., 3] == 0][:, :3] == 0)


def test_ambient_is_traversable():
    s = scene({"type": "whitted", "ambient": rgb(0.5)}, floor_and_ball())
    base = render(s)
    params = mi.traverse(s)
    key = [k for k in params.keys() if k.startswith("integrator.ambient")][0]
    params[key] = 0.25
    params.update()
    np.testing.assert_allclose(render(s)[..., :3], base[..., :3] / 2, rtol=1e-6)


def test_ambient_matches_path_with_constant_environment():
    """A lone convex diffuse object under a constant environment: the physical
    answer is exactly k_d L_a, the ambient term."""
    ball = {"ball": {"type": "sphere", "bsdf": {"type": "diffuse",
                                                "reflectance": rgb([0.7, 0.3, 0.2])}}}
    La = 0.6
    ref = render(scene({"type": "path", "max_depth": 4, "hide_emitters": True}, ball,
                       {"env": {"type": "constant", "radiance": rgb(La)}}, spp=64))
    img = render(scene({"type": "whitted", "ambient": rgb(La)}, ball, spp=4))
    covered = (img[..., 3] == 1) & (ref[..., 3] == 1)
    np.testing.assert_allclose(img[covered][:, :3].mean(0), [0.42, 0.18, 0.12], rtol=1e-5)
    np.testing.assert_allclose(ref[covered][:, :3].mean(0), [0.42, 0.18, 0.12], rtol=0.02)


# ----------------------------------------------------------- delta recursion


def test_mirror_and_glass_recursion():
    shapes = floor_and_ball()
    shapes["mirror"] = {"type": "sphere", "center": [1.4, -0.4, 0.6], "radius": 0.5,
                        "bsdf": {"type": "conductor"}}
    shapes["glass"] = {"type": "sphere", "center": [-1.4, -0.4, 0.6], "radius": 0.5,
                       "bsdf": {"type": "dielectric"}}
    one = render(scene({"type": "whitted", "max_depth": 1}, shapes, POINT))
    two = render(scene({"type": "whitted", "max_depth": 2}, shapes, POINT))
    deep = render(scene({"type": "whitted", "max_depth": 8}, shapes, POINT))
    unlimited = render(scene({"type": "whitted", "max_depth": -1}, shapes, POINT))
    assert one[..., :3].max() == 0  # only emitters: a point light is invisible
    np.testing.assert_allclose(two, render(scene({"type": "direct"}, shapes, POINT)),
                               rtol=1e-6, atol=1e-7)
    for img in (deep, unlimited):
        assert np.all(np.isfinite(img))
        # the mirror and the glass now show the lit floor and ball
        assert img[..., :3].sum() > two[..., :3].sum() * 1.02
    assert abs(unlimited.mean() - deep.mean()) < 0.02 * deep.mean()


def test_emission_on_hit():
    lamp = {"lamp": {"type": "rectangle", "to_world": T().translate([0, 2.5, 0]).rotate(
        [1, 0, 0], 90), "emitter": {"type": "area", "radiance": rgb(3.0)}}}
    shapes = {**floor_and_ball(), **lamp}
    s = scene({"type": "whitted"}, shapes, spp=16, origin=(0, 0.5, 5), fov=70)
    img = render(s)
    ref = render(scene({"type": "direct"}, shapes, spp=16, origin=(0, 0.5, 5), fov=70))
    assert np.any(np.isclose(img[..., 0], 3.0))  # the lamp seen directly
    # one emitter sample per pixel sample vs direct's MIS: equal within noise
    assert abs(img[..., :3].mean() - ref[..., :3].mean()) < 0.03 * ref[..., :3].mean()
    hidden = render(scene({"type": "whitted", "hide_emitters": True}, shapes, spp=16,
                          origin=(0, 0.5, 5), fov=70))
    assert not np.any(np.isclose(hidden[..., 0], 3.0))


# --------------------------------------------------------- shading on a quad


QUAD_P = np.array([[-1, -1, 0], [1, -1, 0], [1, 1, 0], [-1, 1, 0]], dtype=np.float64)
QUAD_F = np.array([[0, 1, 2], [0, 2, 3]])
QUAD_N = np.array([[-0.4, -0.3, 1], [0.4, -0.3, 1], [0.4, 0.3, 1], [-0.4, 0.3, 1]])
QUAD_N /= np.linalg.norm(QUAD_N, axis=1, keepdims=True)
LIGHT_P, INTENSITY, KD, LA = np.array([0.3, -0.2, 0.8]), 2.0, 0.6, 0.1
EYE = np.array([0.1, 0.2, 3.0])


def lambert_lit(p, n):
    """k_a L_a + k_d / pi * I * max(0, n.l) / d^2 for (N, 3) points and unit normals."""
    to_light = LIGHT_P - p
    d2 = (to_light**2).sum(-1)
    cos = np.maximum((n * to_light).sum(-1) / np.sqrt(d2), 0)
    return KD * LA + KD / np.pi * INTENSITY * cos / d2


def quad_samples(shading: str, normals=QUAD_N, n: int = 400):
    """whitted's sample() on rays from EYE through random points of the quad."""
    quad = mesh("quad", QUAD_P, QUAD_F, normals,
                bsdf=mi.load_dict({"type": "diffuse", "reflectance": KD}))
    s = mi.load_dict({
        "type": "scene", "quad": quad,
        "integrator": {"type": "whitted", "shading": shading, "ambient": rgb(LA)},
        "light": {"type": "d3dpoint", "position": LIGHT_P.tolist(), "intensity": INTENSITY},
    })
    rng = np.random.default_rng(3)
    xy = rng.uniform(-0.97, 0.97, (n, 2))
    target = np.column_stack([xy, np.zeros(n)])
    d = target - EYE
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    ray = mi.RayDifferential3f(mi.Point3f(np.tile(EYE, (n, 1)).T.astype(np.float32)),
                               mi.Vector3f(d.T.astype(np.float32)))
    sampler = mi.load_dict({"type": "independent"})
    sampler.seed(0, n)
    value, valid, _ = s.integrator().sample(s, sampler, ray, None, mi.Bool(True))
    dr.eval(value)
    assert np.all(np.array(valid))
    return target, np.array(value)[0]


def barycentric(p):
    """(face index, barycentrics (N, 3)) of points on the quad."""
    face = np.where(p[:, 0] >= p[:, 1], 0, 1)
    b = np.zeros((len(p), 3))
    for i, (a, bb, c) in enumerate(QUAD_F[face]):
        m = np.column_stack([QUAD_P[bb, :2] - QUAD_P[a, :2], QUAD_P[c, :2] - QUAD_P[a, :2]])
        b1, b2 = np.linalg.solve(m, p[i, :2] - QUAD_P[a, :2])
        b[i] = [1 - b1 - b2, b1, b2]
    return face, b


def test_quad_gouraud_is_linear_interpolation_of_vertex_values():
    p, value = quad_samples("gouraud")
    face, b = barycentric(p)
    vertex_values = lambert_lit(QUAD_P, QUAD_N)
    expected = (b * vertex_values[QUAD_F[face]]).sum(1)
    np.testing.assert_allclose(value, expected, rtol=2e-5)


def test_quad_phong_is_per_pixel_with_interpolated_normal():
    p, value = quad_samples("phong")
    face, b = barycentric(p)
    n = (b[:, :, None] * QUAD_N[QUAD_F[face]]).sum(1)
    n /= np.linalg.norm(n, axis=1, keepdims=True)
    np.testing.assert_allclose(value, lambert_lit(p, n), rtol=2e-5)


def test_quad_flat_is_constant_per_triangle():
    p, value = quad_samples("flat")
    face, _ = barycentric(p)
    centroids = QUAD_P[QUAD_F].mean(1)
    expected = lambert_lit(centroids, np.array([[0, 0, 1.0]] * 2))[face]
    np.testing.assert_allclose(value, expected, rtol=2e-5)


def test_the_three_modes_differ_on_the_quad():
    values = [quad_samples(m)[1] for m in ("phong", "gouraud", "flat")]
    assert np.abs(values[0] - values[1]).max() > 1e-3
    assert np.abs(values[1] - values[2]).max() > 1e-3


def test_gouraud_without_vertex_normals_averages_the_faces():
    """A mesh without vertex normals: gouraud uses the averaged face normals."""
    p, f = icosphere(1)[0], icosphere(1)[2]
    n = face_averaged_normals(p, f)

    def run(normals):
        s = mi.load_dict({
            "type": "scene", "sensor": sensor(res=24, spp=2, origin=(0, 0, 4)),
            "ball": mesh("ball", p, f, normals, bsdf=mi.load_dict({"type": "diffuse"})),
            "integrator": {"type": "whitted", "shading": "gouraud", "ambient": rgb(0.05)},
            **POINT,
        })
        return render(s)

    implicit, explicit = run(None), run(n)
    assert implicit[..., :3].mean() > 0
    np.testing.assert_allclose(implicit, explicit, rtol=1e-5, atol=1e-6)
    # the planar quad: every averaged normal is the face normal
    q, gouraud = quad_samples("gouraud", normals=None)
    face, b = barycentric(q)
    vertex_values = lambert_lit(QUAD_P, np.array([[0, 0, 1.0]] * 4))
    np.testing.assert_allclose(gouraud, (b * vertex_values[QUAD_F[face]]).sum(1), rtol=2e-5)


# ------------------------------------------------ shading on icospheres


def sphere_image(level: int, shading: str) -> np.ndarray:
    p, n, f = icosphere(level)
    s = mi.load_dict({
        "type": "scene",
        "integrator": {"type": "whitted", "shading": shading, "ambient": rgb(0.05)},
        "sensor": sensor(res=64, spp=4, origin=(0, 0, 5), fov=30),
        "ball": mesh("ball", p, f, n, bsdf=mi.load_dict({"type": "diffuse"})),
        "light": {"type": "d3dpoint", "position": [3, 3, 4], "intensity": rgb(30)},
    })
    return render(s)


@pytest.fixture(scope="module")
def sphere_errors():
    import mi_local

    mi_local.register("llvm_ad_rgb")
    ref = sphere_image(6, "phong")
    errors = {}
    for level in (1, 2, 3):
        for shading in ("flat", "gouraud", "phong"):
            img = sphere_image(level, shading)
            covered = (img[..., 3] == 1) & (ref[..., 3] == 1)
            errors[level, shading] = float(
                np.sqrt(np.mean((img[covered][:, :3] - ref[covered][:, :3]) ** 2)))
    return errors


@pytest.mark.parametrize("level", [1, 2])
def test_error_ordering_flat_gouraud_phong(sphere_errors, level):
    e = sphere_errors
    assert e[level, "flat"] > 1.3 * e[level, "gouraud"] > 1.3 * e[level, "phong"], e


@pytest.mark.parametrize("shading", ["flat", "gouraud", "phong"])
def test_error_drops_with_tessellation(sphere_errors, shading):
    e = [sphere_errors[level, shading] for level in (1, 2, 3)]
    assert e[0] > 1.5 * e[1] > 1.5 * e[2] or shading == "phong" and e[0] > e[1] > 0.5 * e[2], e


def test_non_mesh_shapes_warn_once():
    s = scene({"type": "whitted", "shading": "gouraud"}, floor_and_ball(), POINT)
    with pytest.warns(MiLocalWarning, match="lit per pixel"):
        render(s)
    with warnings.catch_warnings():
        warnings.simplefilter("error", MiLocalWarning)
        img = render(s)
    # the sphere is lit per pixel: the same pixels as phong there
    phong = render(scene({"type": "whitted"}, floor_and_ball(), POINT))
    assert np.all(np.isfinite(img)) and np.abs(img - phong).max() > 0  # the floor differs


def test_phong_mode_does_not_warn():
    s = scene({"type": "whitted"}, floor_and_ball(), POINT)
    with warnings.catch_warnings():
        warnings.simplefilter("error", MiLocalWarning)
        render(s)


# --------------------------------------------------------- scenes, bad input


SCENE_FILES = ["d3dpoint", "d3dspot", "spot_ref", "whitted", "whitted_path",
               "shading_lowpoly", "shading_highpoly", "shading_reference"]


@pytest.mark.parametrize("name", SCENE_FILES)
def test_scene_renders_finite(name):
    s = mi.load_file(str(SCENES / f"{name}.xml"), res=32, spp=2)
    img = render(s)
    assert np.all(np.isfinite(img)) and img[..., :3].mean() > 0


@pytest.mark.parametrize("shading", ["gouraud", "flat"])
def test_shading_scenes_in_every_mode(shading):
    for name in ("shading_lowpoly", "shading_highpoly"):
        img = render(mi.load_file(str(SCENES / f"{name}.xml"), res=32, spp=2, shading=shading))
        assert np.all(np.isfinite(img)) and img[..., :3].mean() > 0


@pytest.mark.parametrize("props, name", [
    ({"shading": "smooth"}, "shading"),
    ({"max_depth": -2}, "max_depth"),
    ({"rr_depth": 0}, "rr_depth"),
])
def test_bad_integrator_input(props, name):
    with pytest.raises(Exception, match=f"whitted: parameter '{name}'"):
        mi.load_dict({"type": "whitted", **props})
