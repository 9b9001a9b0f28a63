"""The output folder: ``scene.xml``, ``meshes/*.ply``, ``textures/``.

One PLY per material (:func:`mi_local.convert.obj.write_ply`), referenced by a
``ply`` shape with its material (and its ``area`` emitter where the material
has Ke). OBJ has no camera: the scene gets a perspective sensor that frames the
bounding box from a little above, on the side of the box (+z, -z, +x, -x) with
the least geometry in its face (a room open on one side is looked into; +z where
all are alike), a ``path`` integrator, and, where no material emits, a light so
that it is not black: a point light above and beside the camera (about 1.3
bounding radii from the centre) and a dim constant environment.
``spp``, ``res`` and ``max_depth`` are ``<default>`` parameters (``-D spp=256``).
"""

from __future__ import annotations

import math
import re
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np

from mi_local.convert import obj
from mi_local.io import atomic_path, write_text
from mi_local.study.scenes import plugin_element

FOV = 40.0


def safe_name(name: str, taken: set[str]) -> str:
    """A file and id name for a material: [A-Za-z0-9_-] only, unique."""
    base = re.sub(r"[^A-Za-z0-9_-]+", "_", name).strip("_") or "material"
    out, k = base, 1
    while out in taken:
        k += 1
        out = f"{base}_{k}"
    taken.add(out)
    return out


def localize_textures(spec, out_dir: Path, copied: dict[str, str]):
    """``spec`` with every bitmap filename copied into ``out_dir/textures`` and made
    relative (``copied``: source path -> relative name, shared across materials)."""
    if isinstance(spec, dict):
        spec = {k: localize_textures(v, out_dir, copied) for k, v in spec.items()}
        if spec.get("type") == "bitmap" and "filename" in spec:
            src = Path(spec["filename"])
            if str(src) not in copied:
                folder = out_dir / "textures"
                if src.parent.resolve() == folder.resolve():
                    rel = f"textures/{src.name}"
                else:
                    taken = set(copied.values())
                    stem, k, rel = src.stem, 1, f"textures/{src.name}"
                    data = src.read_bytes()
                    # a file of another content already there (a rerun keeps its own copy)
                    while rel in taken or ((out_dir / rel).is_file()
                                           and (out_dir / rel).read_bytes() != data):
                        k += 1
                        rel = f"textures/{stem}_{k}{src.suffix}"
                    with atomic_path(out_dir / rel) as tmp:
                        tmp.write_bytes(data)
                copied[str(src)] = rel
            spec["filename"] = copied[str(src)]
    return spec


def _add_default(root: ET.Element, name: str, value) -> None:
    ET.SubElement(root, "default", name=name, value=str(value))


SIDES = ((2, 1.0), (2, -1.0), (0, 1.0), (0, -1.0))  # +z, -z, +x, -x: (axis, sign)


def open_side(triangles: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> tuple[int, float]:
    """The side of the bounding box (+z, -z, +x, -x) with the least triangle area lying
    in its face: a room or a box open on one side is looked into there (ties: +z)."""
    extent = np.maximum(hi - lo, 1e-9)
    area = 0.5 * np.linalg.norm(np.cross(triangles[:, 1] - triangles[:, 0],
                                         triangles[:, 2] - triangles[:, 0]), axis=1)
    best, best_area = SIDES[0], None
    for axis, sign in SIDES:
        plane = hi[axis] if sign > 0 else lo[axis]
        on = (np.abs(triangles[:, :, axis] - plane) <= 0.01 * extent[axis]).all(axis=1)
        a = float(area[on].sum())
        if best_area is None or a < best_area - 1e-9 * float(area.sum()):
            best, best_area = (axis, sign), a
    return best


def camera(lo: np.ndarray, hi: np.ndarray, side: tuple[int, float] = (2, 1.0)
           ) -> tuple[list[float], list[float], float]:
    """(origin, target, bounding radius): the box seen from ``side`` and a little above."""
    center = (lo + hi) / 2
    radius = max(float(np.linalg.norm(hi - lo)) / 2, 1e-3)
    direction = np.zeros(3)
    direction[side[0]], direction[1] = side[1], 0.25
    direction /= np.linalg.norm(direction)
    dist = radius / math.sin(math.radians(FOV / 2)) * 1.05
    return (center + direction * dist).tolist(), center.tolist(), radius


def scene_element(meshes: list[tuple[str, dict, dict | None]], lo, hi, *, spp: int = 64,
                  res: int = 256, add_light: bool = True, side=(2, 1.0)) -> ET.Element:
    """The scene: ``meshes`` are (relative PLY path, BSDF spec, emitter spec or None)."""
    root = ET.Element("scene", version="3.0.0")
    _add_default(root, "spp", spp)
    _add_default(root, "res", res)
    _add_default(root, "max_depth", 8)
    integrator = ET.SubElement(root, "integrator", type="path")
    ET.SubElement(integrator, "integer", name="max_depth", value="$max_depth")
    origin, target, radius = camera(np.asarray(lo), np.asarray(hi), side)
    sensor = ET.SubElement(root, "sensor", type="perspective")
    ET.SubElement(sensor, "float", name="fov", value=repr(FOV))
    transform = ET.SubElement(sensor, "transform", name="to_world")
    ET.SubElement(transform, "lookat", origin=", ".join(f"{v:.6g}" for v in origin),
                  target=", ".join(f"{v:.6g}" for v in target), up="0, 1, 0")
    sampler = ET.SubElement(sensor, "sampler", type="independent")
    ET.SubElement(sampler, "integer", name="sample_count", value="$spp")
    film = ET.SubElement(sensor, "film", type="hdrfilm")
    for name in ("width", "height"):
        ET.SubElement(film, "integer", name=name, value="$res")
    for i, (path, bsdf, emitter, smooth) in enumerate(meshes):
        shape = ET.SubElement(root, "shape", type="ply", id=f"shape_{i}")
        ET.SubElement(shape, "string", name="filename", value=path)
        if not smooth:
            ET.SubElement(shape, "boolean", name="face_normals", value="true")
        shape.append(plugin_element(bsdf, tag="bsdf"))
        if emitter is not None:
            shape.append(plugin_element(emitter, tag="emitter"))
    if add_light:
        light = ET.SubElement(root, "emitter", type="point")
        toward = (np.asarray(origin) - np.asarray(target)) / np.linalg.norm(
            np.asarray(origin) - np.asarray(target))
        pos = np.asarray(target) + (toward + np.array([0.0, 0.8, 0.0]) + 0.4 * np.cross(
            toward, [0.0, 1.0, 0.0])) * radius
        ET.SubElement(light, "point", name="position", x=f"{pos[0]:.6g}", y=f"{pos[1]:.6g}",
                      z=f"{pos[2]:.6g}")
        ET.SubElement(light, "rgb", name="intensity", value=f"{(2 * radius) ** 2 * 3:.6g}")
        env = ET.SubElement(root, "emitter", type="constant")
        ET.SubElement(env, "rgb", name="radiance", value="0.05")
    return root


def write_scene(out_dir: Path, scene: obj.ObjScene, targets: dict[str, tuple[dict, dict | None]],
                names: dict[str, str], *, spp: int = 64, res: int = 256
                ) -> tuple[Path, bool, dict]:
    """Write the meshes and scene.xml; ``targets``: material -> (BSDF spec, emitter spec).
    Returns (scene.xml, whether a light was added, the targets as written: texture
    paths relative to ``out_dir``)."""
    copied: dict[str, str] = {}
    meshes, triangles, written = [], [], {}
    for material, group in scene.groups.items():
        mesh = obj.group_mesh(scene, group)
        triangles.append(mesh["positions"][mesh["faces"]])
        rel = f"meshes/{names[material]}.ply"
        obj.write_ply(out_dir / rel, mesh)
        bsdf, emitter = targets[material]
        written[material] = (localize_textures(bsdf, out_dir, copied),
                             localize_textures(emitter, out_dir, copied) if emitter else None)
        meshes.append((rel, *written[material], mesh["normals"] is not None or group.smooth))
    add_light = not any(m[2] for m in meshes)
    lo, hi = scene.bbox()
    side = open_side(np.concatenate(triangles), lo, hi)
    root = scene_element(meshes, lo, hi, spp=spp, res=res, add_light=add_light, side=side)
    ET.indent(root)
    path = out_dir / "scene.xml"
    write_text(path, ET.tostring(root, encoding="unicode") + "\n")
    return path, add_light, written
