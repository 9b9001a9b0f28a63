"""The lights and the local-illumination integrator as Mitsuba dicts, for the
plugin benchmark: ``d3dpoint`` vs ``point`` and ``d3dspot`` vs ``spot`` (same
scene, same integrator, the same image for d3dpoint), ``whitted`` vs ``direct``
(the same image for a single point light on diffuse surfaces).

``bench_cases(res)`` gives the pairs for benchmarks/bench_plugins.py.
"""

from __future__ import annotations


def light_scene(light: dict, integrator: str = "path", res: int = 256, spp: int = 16,
                shading: str | None = None) -> dict:
    """A diffuse floor, sphere and cube (a triangle mesh) under one light."""
    import mitsuba as mi

    T = mi.ScalarTransform4f
    integ = {"type": integrator}
    if integrator in ("path", "volpath", "ptracer"):
        integ["max_depth"] = 4
    if shading is not None:
        integ["shading"] = shading
    return {
        "type": "scene",
        "integrator": integ,
        "sensor": {
            "type": "perspective", "fov": 40.0,
            "to_world": T().look_at(origin=[0, 2, 6], target=[0, 0, 0], up=[0, 1, 0]),
            "sampler": {"type": "independent", "sample_count": spp},
            "film": {"type": "hdrfilm", "width": res, "height": res, "rfilter": {"type": "box"},
                     "pixel_format": "rgb"},
        },
        "floor": {"type": "rectangle",
                  "to_world": T().translate([0, -1, 0]).rotate([1, 0, 0], -90).scale(4),
                  "bsdf": {"type": "diffuse", "reflectance": {"type": "rgb",
                                                              "value": [0.6, 0.6, 0.6]}}},
        "ball": {"type": "sphere", "center": [-0.8, 0, 0],
                 "bsdf": {"type": "diffuse", "reflectance": {"type": "rgb",
                                                             "value": [0.7, 0.3, 0.2]}}},
        "box": {"type": "cube", "to_world": T().translate([1.2, -0.5, 0.3]).scale(0.5),
                "bsdf": {"type": "diffuse"}},
        "light": light,
    }


def bench_cases(res: int = 256) -> list[dict]:
    """Pairs for the plugin benchmark."""
    import mitsuba as mi

    T = mi.ScalarTransform4f
    point = {"position": [1, 3, 2], "intensity": {"type": "rgb", "value": [12, 11, 10]}}
    frame = T().look_at([0.5, 4, 1], [0, -1, 0], [0, 0, 1])
    spot = {"type": "spot", "to_world": frame, "cutoff_angle": 30, "beam_width": 15,
            "intensity": {"type": "rgb", "value": [30, 30, 30]}}
    d3dspot = {"type": "d3dspot", "to_world": frame, "theta": 30, "phi": 60, "falloff": 1,
               "intensity": {"type": "rgb", "value": [30, 30, 30]}}
    return [
        {"label": "d3dpoint vs point (path), the same image",
         "ours": light_scene({"type": "d3dpoint", **point}, "path", res),
         "builtin": light_scene({"type": "point", **point}, "path", res),
         "ours_name": "d3dpoint", "builtin_name": "point", "goal": None},
        {"label": "d3dspot vs spot (path), same cones",
         "ours": light_scene(d3dspot, "path", res),
         "builtin": light_scene(spot, "path", res),
         "ours_name": "d3dspot", "builtin_name": "spot", "goal": None},
        {"label": "whitted vs direct (point light, diffuse), the same image",
         "ours": light_scene({"type": "point", **point}, "whitted", res),
         "builtin": light_scene({"type": "point", **point}, "direct", res),
         "ours_name": "whitted", "builtin_name": "direct", "goal": None},
        {"label": "whitted shading=gouraud vs direct (point light, diffuse)",
         "ours": light_scene({"type": "point", **point}, "whitted", res, shading="gouraud"),
         "builtin": light_scene({"type": "point", **point}, "direct", res),
         "ours_name": "whitted/gouraud", "builtin_name": "direct", "goal": None},
    ]
