"""Scenes shared by tests/test_whitted_shading.py and the script that saved the
images of the shading modes as lit per hit before the per-vertex pass
(tests/data/whitted_shading_per_hit.npz, written by
``python tests/whitted_shading_scenes.py`` at commit 98471f6)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

DATA = Path(__file__).resolve().parent / "data" / "whitted_shading_per_hit.npz"
MODES = ("gouraud", "flat")


def lights() -> dict[str, dict]:
    """Deterministic lights: Mitsuba's point, spot, directional; mi_local's d3d lights."""
    import mitsuba as mi

    T = mi.ScalarTransform4f
    frame = T().look_at([0.5, 4, 1.5], [0, -0.5, 0], [0, 0, 1])
    return {
        "point": {"type": "point", "position": [1.5, 3, 2.5],
                  "intensity": {"type": "rgb", "value": [14, 12, 10]}},
        "spot": {"type": "spot", "to_world": frame, "cutoff_angle": 35, "beam_width": 20,
                 "intensity": {"type": "rgb", "value": 30}},
        "directional": {"type": "directional", "direction": [-0.4, -1, -0.6],
                        "irradiance": {"type": "rgb", "value": 2.0}},
        "d3dpoint": {"type": "d3dpoint", "position": [1.5, 3, 2.5],
                     "intensity": {"type": "rgb", "value": [14, 12, 10]}},
        "d3dspot": {"type": "d3dspot", "to_world": frame, "theta": 30, "phi": 70,
                    "falloff": 1.5, "intensity": {"type": "rgb", "value": 30}},
    }


def shading_scene(shading: str, light: dict, res: int = 32, spp: int = 4,
                  ambient: float = 0.05, shadows: bool = True):
    """A phong-shaded icosphere (level 2) on a floor (a flattened cube: a mesh too),
    which it shadows, under one light; only diffuse and glossy surfaces."""
    import mitsuba as mi

    from mi_local.meshgen import icosphere, mesh

    T = mi.ScalarTransform4f
    p, n, f = icosphere(2)
    ball = mesh("ball", p * 0.8, f, n, bsdf=mi.load_dict(
        {"type": "phong", "diffuse_reflectance": {"type": "rgb", "value": [0.6, 0.4, 0.3]},
         "specular_reflectance": 0.3, "exponent": 20}))
    return mi.load_dict({
        "type": "scene",
        "integrator": {"type": "whitted", "shading": shading, "shadows": shadows,
                       "ambient": {"type": "rgb", "value": ambient}},
        "sensor": {"type": "perspective", "fov": 40,
                   "to_world": T().look_at([0.3, 1.6, 4.5], [0, -0.3, 0], [0, 1, 0]),
                   "film": {"type": "hdrfilm", "width": res, "height": res,
                            "rfilter": {"type": "box"}, "pixel_format": "rgba"},
                   "sampler": {"type": "independent", "sample_count": spp}},
        "ball": ball,
        "floor": {"type": "cube", "to_world": T().translate([0, -0.81, 0]).scale([3, 0.01, 3]),
                  "bsdf": {"type": "diffuse", "reflectance": {"type": "rgb", "value": 0.7}}},
        "light": light,
    })


def main() -> None:
    import mitsuba as mi

    import mi_local

    mi_local.register("llvm_ad_rgb")
    images = {}
    for name, light in lights().items():
        for mode in MODES:
            for shadows in (True, False):
                key = f"{mode}-{name}" + ("" if shadows else "-noshadows")
                images[key] = np.array(mi.render(shading_scene(mode, light, shadows=shadows),
                                                 seed=1))
    DATA.parent.mkdir(exist_ok=True)
    np.savez_compressed(DATA, **images)
    print(f"{DATA}: {sorted(images)}")


if __name__ == "__main__":
    main()
