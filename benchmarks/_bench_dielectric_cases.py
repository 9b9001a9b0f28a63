"""Coloured-glass scenes as Mitsuba dicts: ``path`` + ``absorbingdielectric``
beside the physical reference ``volpath`` + ``dielectric`` + a ``homogeneous``
interior medium (albedo 0, sigma_t = sigma_a * scale).

``bench_cases(res)`` gives the pairs for benchmarks/bench_plugins.py; the
tests (tests/test_dielectrics.py) render the same scenes to compare the two.
"""

from __future__ import annotations

SIGMA_A = (0.2, 0.6, 1.0)  # per unit length; <= 1 so that the medium accepts it
SCALE = 1.5
SHAPES = ("sphere", "slab", "cube")


def _shape(kind: str) -> dict:
    import mitsuba as mi

    T = mi.ScalarTransform4f
    if kind == "sphere":
        return {"type": "sphere", "center": [0.0, 0.0, 0.75], "radius": 0.7}
    if kind == "slab":  # a thick slab facing the camera: 1.6 x 0.8 x 1.4
        return {"type": "cube", "to_world": T().translate([0, 0, 0.75]).scale([0.8, 0.4, 0.7])}
    if kind == "cube":  # tilted: internal rays meet the faces beyond the critical angle
        return {"type": "cube", "to_world": T().translate([0, 0, 0.85]).rotate([1, 0, 0], 35)
                .rotate([0, 0, 1], 40).scale(0.5)}
    raise ValueError(f"unknown shape {kind!r}; one of {SHAPES}")


def glass_material(material: str, sigma_a=SIGMA_A, scale: float = SCALE,
                   int_ior: float | str = "bk7", exponent: float = 100.0) -> tuple[dict, dict | None]:
    """(bsdf dict, interior medium dict or None) for one of the glass materials."""
    if material == "absorbing":
        return {"type": "absorbingdielectric", "int_ior": int_ior, "scale": scale,
                "sigma_a": {"type": "rgb", "value": list(sigma_a)}}, None
    if material == "glossy":
        return {"type": "glossydielectric", "int_ior": int_ior, "scale": scale,
                "exponent": exponent, "sigma_a": {"type": "rgb", "value": list(sigma_a)}}, None
    medium = {"type": "homogeneous", "albedo": 0.0, "scale": scale,
              "sigma_t": {"type": "rgb", "value": list(sigma_a)}}
    if material == "reference":
        return {"type": "dielectric", "int_ior": int_ior}, medium
    if material == "glossy_reference":
        alpha = (2.0 / (exponent + 2.0)) ** 0.5
        return {"type": "roughdielectric", "int_ior": int_ior, "distribution": "beckmann",
                "alpha": alpha}, medium
    raise ValueError(f"unknown material {material!r}")


def glass_scene(shape: str = "sphere", material: str = "absorbing", integrator: str | None = None,
                res: int = 64, spp: int = 16, max_depth: int = 12, seed: int = 0, **kwargs) -> dict:
    """A glass object clear of (no shared surface with) a checkered floor, under a sky and a lamp."""
    import mitsuba as mi

    T = mi.ScalarTransform4f
    bsdf, medium = glass_material(material, **kwargs)
    if integrator is None:
        integrator = "volpath" if medium is not None else "path"
    obj = dict(_shape(shape), bsdf=bsdf)
    if medium is not None:
        obj["interior"] = medium
    return {
        "type": "scene",
        "integrator": {"type": integrator, "max_depth": max_depth},
        "sensor": {
            "type": "perspective", "fov": 22.0,
            "to_world": T().look_at(origin=[0.6, -4.5, 2.2], target=[0, 0, 0.6], up=[0, 0, 1]),
            "sampler": {"type": "independent", "sample_count": spp, "seed": seed},
            "film": {"type": "hdrfilm", "width": res, "height": res, "rfilter": {"type": "box"},
                     "pixel_format": "rgb"},
        },
        "sky": {"type": "constant", "radiance": {"type": "rgb", "value": [0.35, 0.4, 0.5]}},
        "lamp": {"type": "rectangle",
                 "to_world": T().translate([1.5, -1.0, 3.5]).rotate([1, 0, 0], 20).scale(0.8),
                 "emitter": {"type": "area", "radiance": {"type": "rgb", "value": [6.0, 6.0, 5.5]}},
                 "flip_normals": True},
        "floor": {"type": "rectangle", "to_world": T().scale(4.0),
                  "bsdf": {"type": "diffuse", "reflectance": {
                      "type": "checkerboard", "to_uv": T().scale(8.0),
                      "color0": {"type": "rgb", "value": [0.15, 0.15, 0.15]},
                      "color1": {"type": "rgb", "value": [0.8, 0.8, 0.8]}}}},
        "object": obj,
    }


def bench_cases(res: int = 256) -> list[dict]:
    """Pairs for the plugin benchmark: path + absorbingdielectric vs volpath + medium."""
    cases = []
    for shape in ("sphere", "cube"):
        cases.append({
            "label": f"absorbingdielectric (path) vs dielectric + medium (volpath), {shape}",
            "ours": glass_scene(shape, "absorbing", res=res),
            "builtin": glass_scene(shape, "reference", res=res),
            "ours_name": "absorbingdielectric", "builtin_name": "dielectric+homogeneous",
            "goal": None,
        })
    cases.append({
        "label": "glossydielectric p=100 (path) vs roughdielectric + medium (volpath), sphere",
        "ours": glass_scene("sphere", "glossy", res=res),
        "builtin": glass_scene("sphere", "glossy_reference", res=res),
        "ours_name": "glossydielectric", "builtin_name": "roughdielectric+homogeneous",
        "goal": None,
    })
    return cases
