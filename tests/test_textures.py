"""Any texture in any texture parameter: Mitsuba's own (bitmap, checkerboard,
mesh_attribute, volume) and a Python texture load in every plugin and render.

The load-time checks (``params.check_texture`` and friends) may only call what
every texture implements; they evaluate a texture where its value depends on
nothing but uv and wavelength and skip it elsewhere. The energy warning of
phong / blinnphong sums k_d and k_s at one wavelength (channel) and one uv.
"""

from __future__ import annotations

import re
import warnings
from pathlib import Path

import drjit as dr
import mitsuba as mi
import numpy as np
import pytest

import mi_local
from mi_local import meshgen
from mi_local.descriptor import params_of
from mi_local.params import MiLocalWarning, is_constant_zero, texture_range
from mi_local.registry import plugin_classes

VARIANTS = ["llvm_ad_rgb", "llvm_ad_spectral", "scalar_rgb"]

#: every texture parameter of every registered BSDF (its descriptor's), by NAME
BSDF_PARAMS = {cls.NAME: [p.name for p in params_of(cls) if p.kind == "texture"]
               for cls in plugin_classes() if cls.KIND == "bsdf"}
#: the constant colour the tests give a parameter (a parameter named nowhere here: grey-ish)
COLOURS = {
    "reflectance": (0.5, 0.3, 0.2),
    "diffuse_reflectance": (0.4, 0.25, 0.2),
    "specular_reflectance": (0.3, 0.3, 0.35),
    "specular_transmittance": (0.9, 0.8, 0.7),
    "sigma_a": (0.3, 0.6, 0.9),
}
COLOURS.update({p: (0.35, 0.3, 0.25) for params in BSDF_PARAMS.values() for p in params
                if p not in COLOURS})
KINDS = ["checkerboard", "bitmap", "mesh_attribute", "volume", "python"]
EXTRA = {"glossydielectric": {"exponent": 200.0}, "phong": {"exponent": 20.0},
         "blinnphong": {"exponent": 20.0}}


@pytest.fixture(params=VARIANTS)
def any_variant(request):
    mi_local.register(request.param)
    register_python_texture()
    yield request.param
    mi_local.register("llvm_ad_rgb")


def register_python_texture() -> None:
    """``pytexture``: a Python subclass of mi.Texture that returns its nested ``value``
    (registered for the active variant, as every Python plugin must be)."""

    class PyTexture(mi.Texture):
        def __init__(self, props):
            mi.Texture.__init__(self, props)
            self.m_value = props.get_unbounded_texture("value", 0.5)

        def eval(self, si, active=True):
            return self.m_value.eval(si, active)

        def traverse(self, callback):
            callback.put("value", self.m_value, mi.ParamFlags.Differentiable)

        def to_string(self):
            return f"PyTexture[{self.m_value}]"

    mi.register_texture("pytexture", lambda props: PyTexture(props))


def rgb(c) -> dict:
    return {"type": "rgb", "value": list(c)}


def constant_texture(kind: str, param: str) -> dict:
    """A texture of ``kind`` whose value is COLOURS[param] everywhere on the test meshes."""
    c = COLOURS[param]
    if kind == "checkerboard":
        return {"type": "checkerboard", "color0": rgb(c), "color1": rgb(c)}
    if kind == "bitmap":
        return {"type": "bitmap", "bitmap": mi.Bitmap(np.tile(np.float32(c), (4, 4, 1)))}
    if kind == "mesh_attribute":  # "color" in the name: upsampled in spectral variants
        return {"type": "mesh_attribute", "name": f"vertex_color_{param}"}
    if kind == "volume":
        return {"type": "volume", "volume": {"type": "constvolume", "value": rgb(c)}}
    if kind == "python":
        return {"type": "pytexture", "value": rgb(c)}
    raise ValueError(kind)


def sphere(center, bsdf: mi.BSDF) -> mi.Mesh:
    """An icosphere with uvs and a ``vertex_color_<param>`` attribute per colour."""
    p, n, f = meshgen.icosphere(2)
    props = mi.Properties()
    props["bsdf"] = bsdf
    mesh = mi.Mesh("sphere", len(p), len(f), props=props, has_vertex_normals=True,
                   has_vertex_texcoords=True)
    params = mi.traverse(mesh)
    uv = np.column_stack([0.5 + np.arctan2(p[:, 1], p[:, 0]) / (2 * np.pi),
                          np.arccos(np.clip(p[:, 2], -1, 1)) / np.pi])
    for key, value in [("vertex_positions", 0.45 * p + np.asarray(center)),
                       ("vertex_normals", n), ("faces", f), ("vertex_texcoords", uv)]:
        buffer = type(params[key])  # flat buffers, in scalar variants as well
        params[key] = buffer(np.ravel(value).astype(np.uint32 if key == "faces" else np.float32))
    params.update()
    for param, c in COLOURS.items():
        mesh.add_attribute(f"vertex_color_{param}", 3, np.tile(np.float32(c), len(p)))
    return mesh


def scene(bsdfs: dict[str, dict]) -> mi.Scene:
    """The plugins side by side (over x in [-2, 2]), lit by a point light and a constant sky."""
    step = 4.0 / max(len(bsdfs) - 1, 1)
    shapes = {name: sphere([i * step - 2.0, 0.0, 0.0], mi.load_dict(d))
              for i, (name, d) in enumerate(bsdfs.items())}
    return mi.load_dict({
        "type": "scene",
        "integrator": {"type": "path", "max_depth": 6},
        "sensor": {
            "type": "perspective", "fov": 60,
            "to_world": mi.ScalarTransform4f().look_at([0, 0, 4.5], [0, 0, 0], [0, 1, 0]),
            "film": {"type": "hdrfilm", "width": 32, "height": 8, "rfilter": {"type": "box"}},
            "sampler": {"type": "independent", "sample_count": 4},
        },
        "sky": {"type": "constant", "radiance": 0.5},
        "light": {"type": "point", "position": [0, 3, 3], "intensity": 20.0},
        **shapes,
    })


def assignment(shift: int) -> dict[str, dict]:
    """Plugin dicts where parameter i of every plugin gets KINDS[(i + shift) % 5]:
    over shifts 0..4 each (plugin, parameter, kind) occurs once."""
    out = {}
    for name, params in BSDF_PARAMS.items():
        d = {"type": name, **EXTRA.get(name, {})}
        for i, param in enumerate(params):
            d[param] = constant_texture(KINDS[(i + shift) % len(KINDS)], param)
        out[name] = d
    return out


def reference() -> dict[str, dict]:
    return {name: {"type": name, **EXTRA.get(name, {}), **{p: rgb(COLOURS[p]) for p in params}}
            for name, params in BSDF_PARAMS.items()}


def render(bsdfs: dict[str, dict]) -> np.ndarray:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", MiLocalWarning)  # sigma_a on a surface: warned, fine
        sc = scene(bsdfs)
    return np.array(mi.render(sc, seed=3))


def test_every_texture_in_every_parameter_renders_as_its_constant(any_variant):
    """Each kind of texture, holding the constant colour c, renders the same image as
    the plain colour c in every parameter of every BSDF (so none is refused, none
    is mistaken for an absent lobe, and every value reaches the kernel)."""
    ref = render(reference())
    assert np.isfinite(ref).all() and ref.mean() > 0.01
    for shift in range(len(KINDS)):
        img = render(assignment(shift))
        assert np.isfinite(img).all(), shift
        assert np.abs(img - ref).mean() <= 2e-3 * ref.mean(), (
            shift, {n: d for n, d in assignment(shift).items()}, np.abs(img - ref).max())


# ----------------------------------------------------------------------------
# Textures that vary: loaded, checked where they can be evaluated, rendered
# ----------------------------------------------------------------------------


def varying_textures(param: str) -> dict[str, dict]:
    c = np.float32(COLOURS[param])
    ramp = np.linspace(0.2, 1.0, 8, dtype=np.float32)[:, None, None] * c  # 8 x 1 x 3
    inner = {"type": "bitmap", "bitmap": mi.Bitmap(np.tile(ramp, (1, 8, 1)))}
    return {
        "checkerboard": {"type": "checkerboard", "color0": rgb(c), "color1": rgb(0.5 * c),
                         "to_uv": mi.ScalarTransform4f().scale([6, 6, 1])},
        "bitmap": {"type": "bitmap", "bitmap": mi.Bitmap(np.tile(ramp, (1, 8, 1)))},
        "nested": {"type": "checkerboard", "color0": inner, "color1": rgb(0.1 * c)},
        "mesh_attribute": {"type": "mesh_attribute", "name": f"vertex_color_{param}"},
        "volume": {"type": "volume", "volume": {"type": "constvolume", "value": rgb(c)}},
        "python": {"type": "pytexture", "value": {"type": "checkerboard"}},
    }


@pytest.mark.filterwarnings("ignore::mi_local.params.MiLocalWarning")
def test_varying_textures_render_finite(any_variant):
    for kind in varying_textures("reflectance"):
        bsdfs = {}
        for name, params in BSDF_PARAMS.items():
            d = {"type": name, **EXTRA.get(name, {})}
            d.update({p: varying_textures(p)[kind] for p in params})
            bsdfs[name] = d
        img = render(bsdfs)
        assert np.isfinite(img).all() and img.mean() > 0.001, kind


@pytest.mark.filterwarnings("ignore::mi_local.params.MiLocalWarning")
@pytest.mark.parametrize("name", list(BSDF_PARAMS))
def test_bad_values_in_a_varying_texture_are_refused_naming_the_parameter(any_variant, name):
    """The checks evaluate a checkerboard / bitmap (they used to call Texture.max(),
    which neither implements) and refuse NaN or negative values where they lie."""
    for param in BSDF_PARAMS[name]:
        nan = np.full((4, 4, 3), 0.3, np.float32)
        nan[2, 1, 0] = np.nan
        bad = {
            "must be non-negative": {
                "type": "checkerboard", "color0": 0.3,
                "color1": {"type": "checkerboard", "color0": 0.2, "color1": -0.25}},
        }
        if not mi.is_spectral:  # spectral upsampling turns a NaN texel into a finite spectrum
            bad["contains NaN"] = {"type": "bitmap", "bitmap": mi.Bitmap(nan), "raw": True}
        for message, tex in bad.items():
            with pytest.raises(RuntimeError, match=f"{name}: parameter '{param}' {message}"):
                mi.load_dict({"type": name, param: tex})


# ----------------------------------------------------------------------------
# Constant-zero detection
# ----------------------------------------------------------------------------


def test_only_a_constant_zero_spectrum_counts_as_absent(any_variant):
    zero = {"type": "uniform", "value": 0.0}
    assert is_constant_zero(mi.load_dict(zero))
    assert is_constant_zero(mi.load_dict({"type": "srgb", "color": [0, 0, 0]}))
    # a mesh attribute evaluates to 0 without its mesh, and claims to be uniform
    for tex in [{"type": "mesh_attribute", "name": "vertex_color"},
                {"type": "checkerboard", "color0": 0.0, "color1": 0.0},
                {"type": "pytexture", "value": zero},
                {"type": "srgb", "color": [0, 0, 1e-3]}]:
        assert not is_constant_zero(mi.load_dict(tex)), tex
    if mi.is_spectral:  # non-zero between the sampled wavelengths only
        spike = {"type": "regular", "wavelength_min": 500.1, "wavelength_max": 500.3,
                 "values": "0.5, 0.5"}
        assert not is_constant_zero(mi.load_dict(spike))


def test_mesh_attribute_diffuse_is_not_traced_away(any_variant):
    bsdf = mi.load_dict({"type": "phong", "specular_reflectance": 0.2,
                         "diffuse_reflectance": {"type": "mesh_attribute", "name": "vertex_color"}})
    flags = [int(c) for c in bsdf.m_components] if hasattr(bsdf, "m_components") else None
    assert bsdf.component_count() == 2, flags


def test_texture_range_of_varying_textures(any_variant):
    checker = mi.load_dict({"type": "checkerboard", "color0": 0.1, "color1": 0.7,
                            "to_uv": mi.ScalarTransform4f().scale([40, 40, 1])})
    lo, hi = texture_range(checker)
    assert (lo, hi) == pytest.approx((0.1, 0.7), abs=1e-6)
    data = np.full((64, 48, 1), 0.2, np.float32)
    data[37, 11] = 0.9  # one texel: the checks look at every texel centre
    bitmap = {"type": "bitmap", "raw": not mi.is_spectral, "bitmap": mi.Bitmap(data)}
    lo, hi = texture_range(mi.load_dict(bitmap))
    assert (lo, hi) == pytest.approx((0.2, 0.9), abs=1e-6)
    for unknown in [{"type": "mesh_attribute", "name": "vertex_color"},
                    {"type": "pytexture", "value": 0.5},
                    {"type": "checkerboard", "color1": {"type": "mesh_attribute", "name": "vertex_color"}}]:
        assert texture_range(mi.load_dict(unknown)) is None, unknown


# ----------------------------------------------------------------------------
# The energy warning: k_d + k_s at one wavelength and one uv
# ----------------------------------------------------------------------------


def energy_warnings(bsdf: dict) -> list[str]:
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        mi.load_dict(bsdf)
    return [str(w.message) for w in caught
            if issubclass(w.category, MiLocalWarning) and "reflects more" in str(w.message)]


@pytest.mark.parametrize("model", ["phong", "blinnphong"])
def test_energy_warning_sums_at_the_same_channel_and_uv(any_variant, model):
    # complementary colours: each channel sums to 0.6; the maxima sum to 1.2
    assert not energy_warnings({"type": model, "diffuse_reflectance": rgb([0.6, 0.0, 0.0]),
                                "specular_reflectance": rgb([0.0, 0.0, 0.6])})
    # complementary checkerboards: 0.8 everywhere, maxima 1.6
    assert not energy_warnings({
        "type": model,
        "diffuse_reflectance": {"type": "checkerboard", "color0": 0.8, "color1": 0.0},
        "specular_reflectance": {"type": "checkerboard", "color0": 0.0, "color1": 0.8}})
    # the same checkerboards in phase: 1.6 on half the surface
    found = energy_warnings({
        "type": model,
        "diffuse_reflectance": {"type": "checkerboard", "color0": 0.8, "color1": 0.0},
        "specular_reflectance": {"type": "checkerboard", "color0": 0.8, "color1": 0.0}})
    assert len(found) == 1 and "= 1.6 > 1" in found[0] and "at uv (" in found[0], found
    # a one-channel overshoot is found, in that channel
    found = energy_warnings({"type": model, "diffuse_reflectance": rgb([0.1, 0.7, 0.1]),
                             "specular_reflectance": rgb([0.1, 0.4, 0.1])})
    assert len(found) == 1, found
    if mi.is_rgb and not mi.is_spectral:
        assert "= 1.1 > 1 in the G channel" in found[0], found


def test_energy_warning_sums_at_the_same_wavelength():
    mi_local.register("llvm_ad_spectral")
    try:
        rising = {"type": "regular", "wavelength_min": 360, "wavelength_max": 830,
                  "values": "0.0, 0.7"}
        falling = {"type": "regular", "wavelength_min": 360, "wavelength_max": 830,
                   "values": "0.7, 0.0"}
        # 0.7 at every wavelength, though each peaks at 0.7 (the old check: 1.4)
        assert not energy_warnings({"type": "phong", "diffuse_reflectance": rising,
                                    "specular_reflectance": falling})
        found = energy_warnings({"type": "phong", "diffuse_reflectance": rising,
                                 "specular_reflectance": 0.5})
        assert len(found) == 1 and "= 1.2 > 1 at 830 nm" in found[0], found
    finally:
        mi_local.register("llvm_ad_rgb")


def test_energy_warning_of_the_phong_scene_is_true_where_it_is_given():
    """scenes/phong.xml: k_d = <rgb> (0.45, 0.12, 0.1), k_s = 0.4. In RGB no channel
    exceeds 1. In spectral variants Mitsuba upsamples that red to a spectrum that
    rises to 0.99 at 830 nm, so k_d + k_s exceeds 1 there, at one wavelength: the
    warning says where, and its number is that sum."""
    path = str(Path(__file__).resolve().parent.parent / "scenes" / "phong.xml")
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        mi.load_file(path, res=8, spp=1)
    assert not [w for w in caught if "reflects more" in str(w.message)]

    mi_local.register("llvm_ad_spectral")
    try:
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            mi.load_file(path, res=8, spp=1)
        found = [str(w.message) for w in caught if "reflects more" in str(w.message)]
        kd = mi.load_dict({"type": "srgb", "color": [0.45, 0.12, 0.1]})
        si = dr.zeros(mi.SurfaceInteraction3f)
        si.wavelengths = mi.Spectrum(830.0, 700.0, 600.0, 500.0)
        expected = float(np.array(kd.eval(si)).ravel()[0]) + 0.4
        assert len(found) == 1, found
        number = float(re.search(r"= ([0-9.]+) > 1 at 830 nm", found[0]).group(1))
        assert number == pytest.approx(expected, abs=1e-3)
    finally:
        mi_local.register("llvm_ad_rgb")


# ----------------------------------------------------------------------------
# Variants that cannot evaluate a spectrum, and lights
# ----------------------------------------------------------------------------


@pytest.mark.filterwarnings("ignore::mi_local.params.MiLocalWarning")
def test_a_texture_the_variant_cannot_evaluate_is_refused_at_load():
    """Mitsuba's own eval() raises for these (so they would fail in the first kernel)."""
    spectrum = {"type": "regular", "wavelength_min": 400, "wavelength_max": 700,
                "values": "0.2, 0.6"}
    raw = {"type": "bitmap", "raw": True, "bitmap": mi.Bitmap(np.full((2, 2, 3), 0.5, np.float32))}
    cases = [("llvm_ad_rgb", spectrum, "is a RegularSpectrum, which Mitsuba evaluates in spectral"),
             ("llvm_ad_rgb", {"type": "checkerboard", "color1": spectrum}, "is a RegularSpectrum"),
             ("llvm_ad_spectral", raw, "is a bitmap with raw=true")]
    try:
        for variant, tex, message in cases:
            mi_local.register(variant)
            for name, params in BSDF_PARAMS.items():
                for param in params:
                    with pytest.raises(RuntimeError, match=f"{name}: parameter '{param}' {message}"):
                        mi.load_dict({"type": name, param: tex})
    finally:
        mi_local.register("llvm_ad_rgb")


@pytest.mark.parametrize("light", [c.NAME for c in plugin_classes() if c.KIND == "emitter"
                                   and "intensity" in {p.name for p in params_of(c)}])
def test_light_intensity_refuses_surface_textures_and_takes_a_python_one(any_variant, light):
    """A point light has no surface point to look a texture up at: every texture
    that varies over a surface is refused (a mesh_attribute claims not to vary, and
    evaluated without a mesh gives 0 in LLVM variants and a crash in scalar ones);
    a uniform Python texture is taken and lights as the colour it returns."""
    to_world = mi.ScalarTransform4f().look_at([0, 0, 3], [0, 0, 0], [0, 1, 0])
    for kind in ["checkerboard", "bitmap", "mesh_attribute", "volume"]:
        tex = constant_texture(kind, "specular_transmittance")
        with pytest.raises(RuntimeError, match=f"{light}: parameter 'intensity' cannot be spatially"):
            mi.load_dict({"type": light, "intensity": tex, "to_world": to_world})

    def image(intensity) -> np.ndarray:
        sc = mi.load_dict({
            "type": "scene", "integrator": {"type": "direct"},
            "sensor": {"type": "perspective",
                       "to_world": mi.ScalarTransform4f().look_at([0, 0, 4], [0, 0, 0], [0, 1, 0]),
                       "film": {"type": "hdrfilm", "width": 16, "height": 16}},
            "s": {"type": "sphere", "bsdf": {"type": "lambert"}},
            "l": {"type": light, "intensity": intensity, "to_world": to_world}})
        return np.array(mi.render(sc, spp=2, seed=1))

    # the same spectrum both ways (an <rgb> intensity is an illuminant: D65 times the colour)
    colour = {"type": "srgb", "color": [3.0, 2.0, 1.0], "unbounded": True}
    ref = image(colour)
    img = image({"type": "pytexture", "value": colour})
    assert np.isfinite(img).all() and ref.mean() > 0.01
    assert np.abs(img - ref).max() <= 1e-3 * ref.max()


def test_whitted_ambient_refuses_a_mesh_attribute(any_variant):
    with pytest.raises(RuntimeError, match="whitted: parameter 'ambient' must be a spectrum"):
        mi.load_dict({"type": "whitted", "ambient": {"type": "mesh_attribute", "name": "vertex_color"}})
