"""The variant matrix: every plugin, parameter path and scene in scalar_rgb,
llvm_ad_rgb and llvm_ad_spectral.

* Every plugin loads with its defaults and with each non-default string option,
  and its Mitsuba methods give finite values (not all zero) in every variant.
* The scalar code path computes what the vectorised one computes: the methods'
  outputs agree between scalar_rgb and llvm_ad_rgb input by input (and, for
  grey parameters, llvm_ad_spectral too, channel by channel).
* Every scene in scenes/ (and the material preview with each BSDF, the lights
  under ptracer) renders finite in every variant at 8x8, 1 spp.
* scalar_rgb and llvm_ad_rgb renders of the same scene have the same mean
  within noise (their random sequences differ, so pixels are not compared):
  see :func:`test_scalar_and_llvm_render_means_agree` for the bound.
"""

from __future__ import annotations

import re
from pathlib import Path

import drjit as dr
import mitsuba as mi
import numpy as np
import pytest

import mi_local
from mi_local.cli import load_scene
from mi_local.descriptor import param
from mi_local.registry import plugin_classes

VARIANTS = ["scalar_rgb", "llvm_ad_rgb", "llvm_ad_spectral"]
SCENES = sorted((Path(__file__).resolve().parent.parent / "scenes").glob("*.xml"))


@pytest.fixture
def use_variant(request):
    """Register the plugins for ``request.param``; llvm_ad_rgb again afterwards."""
    mi_local.register(request.param)
    yield request.param
    mi_local.register("llvm_ad_rgb")


def in_variants(ids=VARIANTS):
    return pytest.mark.parametrize("use_variant", ids, indirect=True)


# --------------------------------------------------------------------------
# The plugin configurations: defaults and every non-default string option
# --------------------------------------------------------------------------


def rgb(*v):
    return {"type": "rgb", "value": list(v)}


def _generated() -> tuple[dict, dict]:
    """Every registered BSDF and emitter at its :meth:`example` (its defaults) and at
    each non-default choice of each string parameter, named by the plugin's NAME."""
    bsdfs, emitters = {}, {}
    for cls in plugin_classes():
        if cls.KIND not in ("bsdf", "emitter"):
            continue
        base = cls.example()
        cases = {cls.NAME: base}
        for desc in cls.variations():
            changed = "-".join(f"{k}={v}" for k, v in desc.items() if base.get(k) != v)
            cases[f"{cls.NAME}-{changed}"] = desc
        if cls.KIND == "bsdf":  # defaults are uniform values: grey
            bsdfs.update({k: (d, True) for k, d in cases.items()})
        else:
            emitters.update(cases)
    return bsdfs, emitters


_GENERATED_BSDFS, _GENERATED_EMITTERS = _generated()

#: (plugin dict, grey): the generated configurations and the model-specific ones below;
#: grey configurations have wavelength-independent values, so a spectral variant must
#: give the RGB result in every channel
BSDFS = {**_GENERATED_BSDFS, **{
    "lambert-rgb": ({"type": "lambert", "reflectance": rgb(0.2, 0.4, 0.7)}, False),
    "phong-cosine": ({"type": "phong", "sampling": "cosine", "exponent": 200.0}, True),
    "phong-no-specular": ({"type": "phong", "specular_reflectance": 0.0}, True),
    "phong-no-diffuse": ({"type": "phong", "diffuse_reflectance": 0.0, "exponent": 5.0}, True),
    "phong-rgb": ({"type": "phong", "diffuse_reflectance": rgb(0.4, 0.1, 0.1),
                   "specular_reflectance": rgb(0.2, 0.3, 0.4)}, False),
    "blinnphong-infinite": ({"type": "blinnphong", "viewer": "infinite",
                             "view_direction": mi.ScalarVector3f(0.2, 0.3, 1.0)}, True),
    "blinnphong-classic-cosine": ({"type": "blinnphong", "normalization": "classic",
                                   "sampling": "cosine"}, True),
    "absorbingdielectric-all": ({"type": "absorbingdielectric", "int_ior": "water",
                                 "ext_ior": 1.1, "sigma_a": 0.7, "scale": 2.0,
                                 "specular_reflectance": 0.8,
                                 "specular_transmittance": 0.6}, True),
    "absorbingdielectric-rgb": ({"type": "absorbingdielectric",
                                 "sigma_a": rgb(0.2, 0.6, 1.0)}, False),
    "absorbingdielectric-opaque": ({"type": "absorbingdielectric", "sigma_a": float("inf")}, True),
    # N-BK7 relative to air (RGB: eta = n_d = 1.51680; spectral: dispersive, not grey)
    "absorbingdielectric-glass": ({"type": "absorbingdielectric", "int_glass": "n-bk7"}, False),
    "glossydielectric-all": ({"type": "glossydielectric", "int_ior": 1.33, "exponent": 20.0,
                              "sigma_a": 0.5, "specular_reflectance": 0.9,
                              "specular_transmittance": 0.7}, True),
    "glossydielectric-rgb": ({"type": "glossydielectric",
                              "sigma_a": rgb(0.2, 0.6, 1.0)}, False),
    "glossydielectric-glass": ({"type": "glossydielectric", "int_glass": "n-sf11",
                                "ext_ior": 1.0}, False),
}}

_T = mi.ScalarTransform4f
EMITTERS = {**_GENERATED_EMITTERS, **{
    "d3dpoint-position": {"type": "d3dpoint", "position": [0.0, 0.0, 3.0]},
    "d3dpoint-to_world": {"type": "d3dpoint", "to_world": _T().translate([0.5, 0.0, 3.0])},
    "d3dpoint-attenuated": {"type": "d3dpoint", "position": [0.0, 0.0, 3.0],
                            "attenuation": "1, 0.5, 0.25", "range": 3.5,
                            "intensity": rgb(5.0, 4.0, 3.0)},
    "d3dspot-hard": {"type": "d3dspot", "theta": 50.0, "phi": 50.0, "falloff": 0.0,
                     "to_world": _T().look_at([0, 0, 3], [0, 0, 0], [0, 1, 0])},
    "d3dspot-attenuated": {"type": "d3dspot", "theta": 20.0, "phi": 70.0, "falloff": 2.0,
                           "attenuation": "0.5, 0.5, 0", "range": 3.5,
                           "intensity": rgb(5.0, 4.0, 3.0),
                           "to_world": _T().look_at([0.3, 0, 3], [0, 0, 0], [0, 1, 0])},
}}


def test_every_plugin_and_string_option_is_covered():
    """Every registered BSDF and emitter, and every choice of its string parameters, has a
    configuration named by its NAME; the hand-written ones name registered plugins."""
    classes = {cls.NAME: cls for cls in plugin_classes()}
    cases = {**{k: d for k, (d, _) in BSDFS.items()}, **EMITTERS}
    for name, cls in classes.items():
        if cls.KIND == "integrator":  # rendered through the scenes below
            continue
        assert cases[name]["type"] == name
        for p in cls.PARAMS:
            if p.kind == "string" and not p.custom:
                used = {d.get(p.name, p.default) for d in cases.values() if d["type"] == name}
                assert used == set(p.choices), (name, p.name)
    assert {d["type"] for d in cases.values()} <= set(classes)
    shadings = {extra.get("shading", "phong") for _, path, extra in SCENE_CASES
                if _uses_whitted(path)}
    assert shadings == set(param(classes["whitted"], "shading").choices)


# --------------------------------------------------------------------------
# Calling a plugin's methods alike in scalar and vectorised variants
# --------------------------------------------------------------------------

N = 12
_rng = np.random.default_rng(7)
_WI = _rng.normal(size=(N, 3))
_WI[: N // 2, 2] = np.abs(_WI[: N // 2, 2]) + 0.1  # half from the front, half from the back
_WI[N // 2:, 2] = -np.abs(_WI[N // 2:, 2]) - 0.1
_WI /= np.linalg.norm(_WI, axis=1, keepdims=True)
_WO = _rng.normal(size=(N, 3))
_WO[:, 2] = np.abs(_WO[:, 2]) * np.sign(_rng.random(N) - 0.3)
_WO /= np.linalg.norm(_WO, axis=1, keepdims=True)
_U = _rng.uniform(0.02, 0.98, size=(N, 3))  # away from 0 and 1, where sampling clamps
_T_DIST = _rng.uniform(0.1, 2.0, size=N)
_POINTS = np.c_[_rng.uniform(-1.5, 1.5, size=(N, 2)), np.zeros(N)]
_POINTS[0] = (0.0, 0.0, 3.0)  # exactly at the light: value 0, no NaN
_WAVELENGTHS = (450.0, 520.0, 600.0, 680.0)


def _f(column, i):
    """A Float of the i-th entry (scalar) or of every entry (vectorised)."""
    return mi.Float(np.float32(column[i])) if i is not None else mi.Float(column.astype(np.float32))


def _v(rows, i, cls=None):
    cls = cls or mi.Vector3f  # the active variant's, looked up at call time
    return cls(*(_f(rows[:, j], i) for j in range(rows.shape[1])))


def _rows(value, n):
    """(n, channels) float64 array of a drjit value of width n (or of a scalar value)."""
    a = np.array(value, dtype=np.float64)
    if not dr.is_jit_v(mi.Float):
        return a.reshape(1, -1)
    a = a.reshape(1, -1) if a.ndim == 1 else a  # (channels, width)
    return np.repeat(a, n, axis=1).T if a.shape[1] == 1 else a.T  # a literal: broadcast


def batched(query):
    """``query(i)`` (a list of outputs) for every input: one vectorised call with
    i = None in JIT variants, a loop over i in scalar ones; (N, channels) arrays."""
    if dr.is_jit_v(mi.Float):
        return [_rows(x, N) for x in query(None)]
    per_input = [[_rows(x, 1) for x in query(i)] for i in range(N)]
    return [np.concatenate(col) for col in zip(*per_input, strict=True)]


def _si(i):
    si = dr.zeros(mi.SurfaceInteraction3f, N) if i is None else dr.zeros(mi.SurfaceInteraction3f)
    si.wi = _v(_WI, i)
    si.sh_frame = mi.Frame3f(mi.Vector3f(0, 0, 1))
    si.n = mi.Normal3f(0, 0, 1)
    si.t = _f(_T_DIST, i)
    si.uv = mi.Point2f(0.5, 0.5)
    if mi.is_spectral:
        si.wavelengths = type(si.wavelengths)(*_WAVELENGTHS)
    return si


def bsdf_outputs(bsdf) -> dict[str, np.ndarray]:
    """Every BSDF method on the fixed inputs, both transport modes."""
    out: dict[str, np.ndarray] = {}
    for mode in (mi.TransportMode.Radiance, mi.TransportMode.Importance):
        ctx = mi.BSDFContext(mode)

        def query(i, ctx=ctx):
            si, wo = _si(i), _v(_WO, i)
            bs, weight = bsdf.sample(ctx, si, _f(_U[:, 0], i), _v(_U[:, 1:], i, mi.Point2f))
            value, pdf = bsdf.eval_pdf(ctx, si, wo)
            return [bs.wo, bs.pdf, bs.eta, mi.Float(bs.sampled_component), weight,
                    bsdf.eval(ctx, si, wo), bsdf.pdf(ctx, si, wo), value, pdf,
                    bsdf.eval_diffuse_reflectance(si)]

        names = ["wo", "sample_pdf", "eta", "component", "weight", "eval", "pdf",
                 "eval_pdf.value", "eval_pdf.pdf", "diffuse_reflectance"]
        out.update({f"{mode.name}.{k}": v for k, v in zip(names, batched(query), strict=True)})
    return out


def emitter_outputs(emitter) -> dict[str, np.ndarray]:
    """Every emitter method on the fixed inputs."""

    def query(i):
        it = _si(i)
        it.p = _v(_POINTS, i, mi.Point3f)
        ds, value = emitter.sample_direction(it, _v(_U[:, 1:], i, mi.Point2f))
        ray, ray_weight = emitter.sample_ray(_f(_U[:, 0], i) * 0, _f(_U[:, 0], i),
                                             _v(_U[:, 1:], i, mi.Point2f),
                                             _v(_U[:, :2], i, mi.Point2f))
        ps, ps_weight = emitter.sample_position(_f(_U[:, 0], i) * 0, _v(_U[:, 1:], i, mi.Point2f))
        wavelengths, wl_weight = emitter.sample_wavelengths(it, _f(_U[:, 2], i))
        return [ds.p, ds.d, ds.dist, ds.pdf, mi.Float(ds.delta), value,
                emitter.eval_direction(it, ds), emitter.pdf_direction(it, ds),
                ray.o, ray.d, ray_weight, ps.p, ps.pdf, ps_weight, emitter.pdf_position(ps),
                emitter.eval(it), wl_weight]

    names = ["ds.p", "ds.d", "ds.dist", "ds.pdf", "ds.delta", "value", "eval_direction",
             "pdf_direction", "ray.o", "ray.d", "ray_weight", "ps.p", "ps.pdf", "ps_weight",
             "pdf_position", "eval", "wavelength_weight"]
    return dict(zip(names, batched(query), strict=True))


_CACHE: dict[tuple[str, str], dict[str, np.ndarray]] = {}


def outputs(variant: str, case: str) -> dict[str, np.ndarray]:
    """The outputs of one configuration in one variant (the variant is registered)."""
    key = (variant, case)
    if key not in _CACHE:
        mi_local.register(variant)
        if case in BSDFS:
            _CACHE[key] = bsdf_outputs(mi.load_dict(BSDFS[case][0]))
        else:
            _CACHE[key] = emitter_outputs(mi.load_dict(EMITTERS[case]))
    return _CACHE[key]


# --------------------------------------------------------------------------
# Tests: plugins
# --------------------------------------------------------------------------


@in_variants()
@pytest.mark.parametrize("case", list(BSDFS) + list(EMITTERS))
def test_plugin_methods_are_finite(use_variant, case):
    out = outputs(use_variant, case)
    for name, value in out.items():
        assert np.isfinite(value).all(), f"{case} in {use_variant}: {name} = {value}"
    # not vacuous: the light reaches some points, a sample carries weight
    key = "Radiance.weight" if case in BSDFS else "value"
    if not case.endswith("-opaque"):
        assert np.abs(out[key]).max() > 0, f"{case} in {use_variant}: {key} is all 0"
    else:  # an opaque interior: every sample from inside is invalid, outside ones reflect
        inside = _WI[:, 2] < 0
        assert (out["Radiance.weight"][inside] == 0).all()
        assert (out["Radiance.sample_pdf"][inside] == 0).all()


def _compare(case: str, a: dict, b: dict, what: str) -> None:
    assert a.keys() == b.keys()
    for name in a:
        x, y = a[name], b[name]
        if x.shape[1] != y.shape[1]:  # a grey RGB value against its spectral channels
            assert np.ptp(y, axis=1).max() <= 1e-5 * (1 + np.abs(y).max()), (case, name)
            y = np.repeat(y[:, :1], x.shape[1], axis=1)
        np.testing.assert_allclose(x, y, rtol=2e-4, atol=2e-6, err_msg=f"{case} {name} ({what})")


@pytest.mark.parametrize("case", list(BSDFS) + list(EMITTERS))
def test_scalar_computes_what_llvm_computes(case):
    """Input by input, scalar_rgb's methods give llvm_ad_rgb's values (float32 rounding)."""
    try:
        _compare(case, outputs("scalar_rgb", case), outputs("llvm_ad_rgb", case),
                 "scalar_rgb vs llvm_ad_rgb")
    finally:
        mi_local.register("llvm_ad_rgb")


@pytest.mark.parametrize("case", [c for c, (_, grey) in BSDFS.items() if grey])
def test_spectral_computes_what_rgb_computes_for_grey_parameters(case):
    """With wavelength-independent parameters every spectral channel is the RGB value."""
    try:
        rgb_out = outputs("llvm_ad_rgb", case)
        spectral = outputs("llvm_ad_spectral", case)
        _compare(case, rgb_out, spectral, "llvm_ad_rgb vs llvm_ad_spectral")
    finally:
        mi_local.register("llvm_ad_rgb")


def test_the_comparison_can_fail():
    """A 1 % change of a parameter is caught by the scalar-vs-LLVM comparison."""
    try:
        a = outputs("scalar_rgb", "phong")
        mi_local.register("llvm_ad_rgb")
        b = bsdf_outputs(mi.load_dict({**BSDFS["phong"][0], "specular_reflectance": 0.202}))
        with pytest.raises(AssertionError):
            _compare("phong", a, b, "perturbed")
    finally:
        mi_local.register("llvm_ad_rgb")


def _changed(key: str, value):
    """A legal new value for a traversed parameter (a cone only narrows its inner angle)."""
    if isinstance(value, (mi.Transform4f, mi.ScalarTransform4f)):
        return mi.Transform4f(mi.ScalarTransform4f().translate([0.1, 0.0, 0.0])) @ value
    x = np.ravel(np.array(value, dtype=np.float64))
    if x.size == 1 and (x[0] == 0 or not np.isfinite(x[0])):  # a falloff of 0, an infinite range
        return type(value)(0.5 if x[0] == 0 else 10.0)
    return value * (0.95 if key.endswith("theta") else 1.05)


@in_variants()
@pytest.mark.parametrize("case", list(BSDFS) + list(EMITTERS))
def test_every_traversed_parameter_updates(use_variant, case):
    """params[k] = v; params.update() works for every parameter, in every variant.

    In scalar variants a Python plugin's float parameter is a Python float, which
    SceneParameters cannot write into by itself ("not a nanobind type"):
    plugin.py exposes it as a one-element array and writes it back. A fresh
    traversal must show the new value, so an update that is lost fails here.
    """
    desc = BSDFS[case][0] if case in BSDFS else EMITTERS[case]
    plugin = mi.load_dict(desc)
    params = mi.traverse(plugin)
    assert len(params) > 0
    wanted = {}
    for key in list(params.keys()):
        wanted[key] = _changed(key, params[key])
        params[key] = wanted[key]
        params.update()
    again = mi.traverse(plugin)
    for key, value in wanted.items():
        if isinstance(value, (mi.Transform4f, mi.ScalarTransform4f)):
            value, got = value.matrix, again[key].matrix
        else:
            got = again[key]
        got, value = (np.ravel(np.array(v, dtype=np.float64)) for v in (got, value))
        if key.endswith("view_direction"):  # the plugin normalizes it
            value = value / np.linalg.norm(value)
        np.testing.assert_allclose(got, value, rtol=1e-6,
                                   err_msg=f"{case}: {key} did not update")
    fresh = bsdf_outputs(plugin) if case in BSDFS else emitter_outputs(plugin)
    for name, value in fresh.items():
        assert np.isfinite(value).all(), (case, name)


@in_variants()
def test_view_direction_updates_twice(use_variant):
    """The normalized view direction stays the object mi.traverse holds, so a second
    update takes effect too (it was replaced by a copy, and later updates were lost)."""
    bsdf = mi.load_dict(BSDFS["blinnphong-infinite"][0])
    params = mi.traverse(bsdf)
    for v in ((0.0, 0.0, 2.0), (0.0, 3.0, 3.0)):
        params["view_direction"] = mi.Vector3f(*v)
        params.update()
    np.testing.assert_allclose(np.ravel(np.array(bsdf.m_view_direction)),
                               [0, 0.5 ** 0.5, 0.5 ** 0.5], rtol=1e-6)


# --------------------------------------------------------------------------
# Tests: scenes
# --------------------------------------------------------------------------


def overrides(path: Path, res: int, **extra: str) -> dict[str, str]:
    """Shrink a scene that declares res / spp / width / height defaults."""
    declared = set(re.findall(r'<default\s+name="(\w+)"', path.read_text()))
    wanted = {"res": str(res), "spp": "1", "width": str(res), "height": str(res), **extra}
    return {k: v for k, v in wanted.items() if k in declared}


def _uses_whitted(path: Path) -> bool:
    return 'type="whitted"' in path.read_text()


_DIR = SCENES[0].parent
#: (id, scene path, extra defines): every scene, the preview with each BSDF,
#: the lights under a light tracer (their sample_ray) and `volpath`, and
#: whitted's other shading modes
SCENE_CASES = [(p.stem, p, {}) for p in SCENES] + [
    (f"material_preview[{b}]", _DIR / "material_preview.xml", {"bsdf": b})
    for b in (cls.NAME for cls in plugin_classes() if cls.KIND == "bsdf")
] + [
    (f"{light}[{integrator}]", _DIR / f"{light}.xml", {"integrator": integrator})
    for light in ("d3dpoint", "d3dspot") for integrator in ("ptracer", "volpath")
] + [
    (f"{scene}[{shading}]", _DIR / f"{scene}.xml", {"shading": shading})
    for scene in ("whitted", "shading_lowpoly") for shading in ("gouraud", "flat")
]


def _scene_params():
    params = []
    for variant in VARIANTS:
        for case_id, path, extra in SCENE_CASES:
            params.append(pytest.param(variant, path, extra, id=f"{variant}-{case_id}"))
    return params


@pytest.mark.parametrize("use_variant, path, extra", _scene_params(), indirect=["use_variant"])
def test_scene_renders_finite(use_variant, path, extra):
    scene = load_scene(path, overrides(path, 8, **extra))
    img = np.array(mi.render(scene, spp=1, seed=3))
    assert img.shape[:2] == (8, 8)
    assert np.isfinite(img).all()
    assert img.max() > 0


#: Render settings of the mean comparison: 16x16 and K independent seeds in
#: each variant; LLVM is cheap, so it takes more samples per seed.
RES, K, SPP_SCALAR, SPP_LLVM = 16, 16, 2, 8
Z_BOUND = 5.0
#: The scenes whose means are compared: those with an mi_local plugin, less the
#: repeats of one code path (the finer meshes, the other shading modes of the
#: low-poly sphere; whitted.xml runs all three modes). Scenes of built-ins only
#: (*_ref, whitted_path) test Mitsuba, not this package.
MEAN_CASES = [
    (c, p, e) for c, p, e in SCENE_CASES
    if not (p.stem.endswith("_ref") or p.stem in ("whitted_path", "shading_highpoly",
                                                   "shading_reference")
            or (p.stem == "shading_lowpoly" and e))
]


def seed_means(variant: str, path: Path, extra: dict, spp: int, **defines: str) -> np.ndarray:
    mi_local.register(variant)
    scene = load_scene(path, {**overrides(path, RES, **extra), **defines})
    return np.array([np.array(mi.render(scene, spp=spp, seed=1000 + s)).mean() for s in range(K)])


def z_score(a: np.ndarray, b: np.ndarray) -> float:
    """|mean(a) - mean(b)| over the standard error of the difference (Welch)."""
    se = np.sqrt(a.var(ddof=1) / len(a) + b.var(ddof=1) / len(b))
    return float(abs(a.mean() - b.mean()) / se)


@pytest.mark.parametrize("path, extra", [pytest.param(p, e, id=c) for c, p, e in MEAN_CASES])
def test_scalar_and_llvm_render_means_agree(path, extra):
    """The image means of scalar_rgb and llvm_ad_rgb agree within Z_BOUND standard errors.

    Each variant renders K = 16 images with distinct seeds; each image mean
    averages 16 x 16 x spp independent paths, so the K means are close to
    normal and their spread gives the standard error. Under equal expectations
    |z| > 5 has probability ~2e-4 per scene for a t statistic with ~15 degrees
    of freedom (~0.4 % over the 20 scenes); the seeds are fixed, so the test
    is deterministic. The standard errors are 0.2 - 5 % of the means, so a
    scalar-only bias of a few percent fails; :func:`test_the_render_comparison_can_fail`
    shows that a 10 % change of the light is caught.
    """
    try:
        scalar = seed_means("scalar_rgb", path, extra, SPP_SCALAR)
        llvm = seed_means("llvm_ad_rgb", path, extra, SPP_LLVM)
        assert scalar.mean() > 0 and llvm.mean() > 0
        z = z_score(scalar, llvm)
        assert z < Z_BOUND, (f"{path.stem} {extra}: scalar {scalar.mean():.5g} vs llvm "
                             f"{llvm.mean():.5g}, z = {z:.2f}")
    finally:
        mi_local.register("llvm_ad_rgb")


def test_the_render_comparison_can_fail():
    """The d3dspot scene with 10 % more intensity in LLVM fails the bound."""
    path = SCENES[0].parent / "d3dspot.xml"
    assert "$intensity" in path.read_text() or 'name="intensity"' in path.read_text()
    try:
        scalar = seed_means("scalar_rgb", path, {}, SPP_SCALAR)
        mi_local.register("llvm_ad_rgb")
        scene = load_scene(path, overrides(path, RES))
        params = mi.traverse(scene)
        key = next(k for k in params.keys() if k.endswith("intensity.value"))
        params[key] = params[key] * 1.1
        params.update()
        llvm = np.array([np.array(mi.render(scene, spp=SPP_LLVM, seed=1000 + s)).mean()
                         for s in range(K)])
        assert z_score(scalar, llvm) > Z_BOUND
    finally:
        mi_local.register("llvm_ad_rgb")
