"""The lights and the local-illumination integrator as Mitsuba dicts, for the
plugin benchmark: ``d3dpoint`` vs ``point`` and ``d3dspot`` vs ``spot`` (same
scene, same integrator, the same image for d3dpoint), ``whitted`` vs ``direct``
(the same image for a single point light on diffuse surfaces), and whitted's
three shading modes against ``direct`` on the scene made of meshes only (where
flat and Gouraud shading apply everywhere), and on 64 icospheres as 64 meshes
and merged into one (Mitsuba's ``merge`` shape): the same geometry, so the two
ratios to ``direct`` differ only by what the mesh count costs.

``bench_cases(res)`` gives the pairs for benchmarks/bench_plugins.py.
"""

from __future__ import annotations

from mi_local.study.resources import folder


def _integrator(integrator: str, shading: str | None) -> dict:
    integ = {"type": integrator}
    if integrator in ("path", "volpath", "ptracer"):
        integ["max_depth"] = 4
    if shading is not None:
        integ["shading"] = shading
    return integ


def _sensor(res: int, spp: int, origin: list) -> dict:
    import mitsuba as mi

    return {
        "type": "perspective", "fov": 40.0,
        "to_world": mi.ScalarTransform4f().look_at(origin=origin, target=[0, 0, 0],
                                                   up=[0, 1, 0]),
        "sampler": {"type": "independent", "sample_count": spp},
        "film": {"type": "hdrfilm", "width": res, "height": res, "rfilter": {"type": "box"},
                 "pixel_format": "rgb"},
    }


def mesh_scene(light: dict, integrator: str, res: int = 256, shading: str | None = None
               ) -> dict:
    """light_scene's floor, sphere and cube as triangle meshes: a flattened cube, the
    1280-triangle icosphere (scenes/meshes/icosphere_3.ply) and the cube."""
    import mitsuba as mi

    T = mi.ScalarTransform4f
    scene = light_scene(light, integrator, res, shading=shading)
    scene["floor"] = {"type": "cube",
                      "to_world": T().translate([0, -1.001, 0]).scale([4, 0.001, 4]),
                      "bsdf": scene["floor"]["bsdf"]}
    scene["ball"] = {"type": "ply", "filename": str(folder("scenes") / "meshes" / "icosphere_3.ply"),
                     "to_world": T().translate([-0.8, 0, 0]), "bsdf": scene["ball"]["bsdf"]}
    return scene


def sphere_grid_scene(light: dict, integrator: str, merged: bool, res: int = 256,
                      shading: str | None = None) -> dict:
    """64 icospheres (320 triangles each), diffuse: 64 meshes, each with a BSDF of its
    own (their red differs by 1e-3 from one to the next: identical ones would be
    deduplicated and the meshes merged by the loader), or the same merged into one
    mesh (``merge``, with one shared BSDF)."""
    import mitsuba as mi

    T = mi.ScalarTransform4f
    ply = str(folder("scenes") / "meshes" / "icosphere_2.ply")
    material = {"type": "diffuse", "reflectance": {"type": "rgb", "value": [0.7, 0.3, 0.2]}}
    spheres = {f"s{k}": {"type": "ply", "filename": ply,
                         "to_world": T().translate([(k % 8 - 3.5) * 0.6, (k // 8 - 3.5) * 0.6, 0])
                         .scale(0.25),
                         "bsdf": {"type": "ref", "id": "material"} if merged else {
                             "type": "diffuse", "reflectance": {
                                 "type": "rgb", "value": [0.7 - 1e-3 * k, 0.3, 0.2]}}}
               for k in range(64)}
    scene = {"type": "scene", "integrator": _integrator(integrator, shading),
             "sensor": _sensor(res, 16, [0, 0, 7]),
             "light": light}
    if merged:
        scene["material"] = material
        scene["spheres"] = {"type": "merge", **spheres}
    else:
        scene.update(spheres)
    return scene


def light_scene(light: dict, integrator: str = "path", res: int = 256, spp: int = 16,
                shading: str | None = None) -> dict:
    """A diffuse floor, sphere and cube (a triangle mesh) under one light."""
    import mitsuba as mi

    T = mi.ScalarTransform4f
    return {
        "type": "scene",
        "integrator": _integrator(integrator, shading),
        "sensor": _sensor(res, spp, [0, 2, 6]),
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
    ] + [
        {"label": f"whitted shading={mode} vs direct (meshes only)",
         "ours": mesh_scene({"type": "point", **point}, "whitted", res, shading=mode),
         "builtin": mesh_scene({"type": "point", **point}, "direct", res),
         "ours_name": f"whitted/{mode}", "builtin_name": "direct",
         "goal": 1.0 if mode == "gouraud" else None}
        for mode in ("flat", "gouraud", "phong")
    ] + [
        {"label": f"whitted shading=gouraud vs direct (64 icospheres, {how})",
         "ours": sphere_grid_scene({"type": "point", "position": [1, 2, 6],
                                    "intensity": {"type": "rgb", "value": 40}}, "whitted",
                                   merged, res, shading="gouraud"),
         "builtin": sphere_grid_scene({"type": "point", "position": [1, 2, 6],
                                       "intensity": {"type": "rgb", "value": 40}}, "direct",
                                      merged, res),
         "ours_name": "whitted/gouraud", "builtin_name": "direct", "goal": None}
        for merged, how in ((True, "1 mesh"), (False, "64 meshes"))
    ]
