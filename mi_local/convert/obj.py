"""The OBJ reader: triangles grouped by material, with their mtllib files.

Written here (not trimesh) because the conversion needs the faces of each
``usemtl`` and a warning with ``FILE:LINE`` for every statement it cannot use;
trimesh merges the groups into one mesh by default and reports no lines.

Reads ``v`` (extra components, e.g. vertex colours, are ignored with a
warning), ``vt``, ``vn``, ``f`` with ``v``, ``v/vt``, ``v//vn`` and
``v/vt/vn`` corners, negative (relative) indices, polygons fanned into
triangles, ``usemtl``, ``mtllib`` (several names per statement), ``s`` (smooth
shading where the file has no normals), ``g`` and ``o`` (kept as names only).
Lines, points, free-form geometry and the like are warned about and skipped.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from mi_local.convert.text import Statement, Warn, numbers, statements
from mi_local.meshgen import write_ply as write_ply_arrays

DEFAULT_MATERIAL = "(no usemtl)"
#: statements of the OBJ format that describe no triangle geometry and are skipped
SKIPPED = {"l": "lines", "p": "points", "vp": "free-form parameter vertices",
           "cstype": "free-form geometry", "curv": "curves", "curv2": "curves",
           "surf": "surfaces", "parm": "free-form geometry", "trim": "free-form geometry",
           "hole": "free-form geometry", "scrv": "free-form geometry", "sp": "free-form geometry",
           "end": "free-form geometry", "deg": "free-form geometry", "bmat": "free-form geometry",
           "step": "free-form geometry", "con": "free-form geometry", "mg": "merging groups",
           "lod": "level of detail", "usemap": "texture maps", "maplib": "texture maps",
           "shadow_obj": "shadow objects", "trace_obj": "ray tracing objects",
           "ctech": "curve approximation", "stech": "surface approximation", "bevel": "bevel",
           "c_interp": "colour interpolation", "d_interp": "dissolve interpolation"}


@dataclass
class Group:
    """The triangles of one material: corner indices into positions / texcoords / normals
    (-1 where the corner has none)."""

    material: str
    first: Statement | None  # the usemtl that opened it
    corners: list[tuple[int, int, int]] = field(default_factory=list)  # 3 per triangle
    smooth: bool = False


@dataclass
class ObjScene:
    path: Path
    positions: np.ndarray
    texcoords: np.ndarray
    normals: np.ndarray
    groups: dict[str, Group]
    mtllibs: list[tuple[Path, Statement]]

    def bbox(self) -> tuple[np.ndarray, np.ndarray]:
        used = sorted({c[0] for g in self.groups.values() for c in g.corners})
        if not used:
            return np.zeros(3), np.zeros(3)
        p = self.positions[used]
        return p.min(axis=0), p.max(axis=0)


def _index(token: str, count: int) -> int | None:
    """A 1-based (or negative, relative) OBJ index as 0-based; None if out of range."""
    i = int(token)
    i = i - 1 if i > 0 else count + i
    return i if 0 <= i < count else None


def read_obj(path: Path, warn: Warn) -> ObjScene:
    """Raises OSError when the file cannot be read."""
    pos: list[list[float]] = []
    uv: list[list[float]] = []
    nrm: list[list[float]] = []
    groups: dict[str, Group] = {}
    mtllibs: list[tuple[Path, Statement]] = []
    current = None
    smooth = False
    skipped: set[str] = set()
    extra_warned = False
    for stmt in statements(path, warn):
        k = stmt.keyword
        if k == "v":
            values = numbers(stmt, (3, 7), warn, minimum=None)
            if values is not None and len(values) > 4 and not extra_warned:
                warn(f"{stmt.at}: vertex colours (v x y z r g b) are not converted; ignored")
                extra_warned = True
            pos.append(values[:3] if values is not None else [0.0, 0.0, 0.0])
        elif k == "vt":
            values = numbers(stmt, (1, 3), warn, minimum=None)
            uv.append((values + [0.0])[:2] if values is not None else [0.0, 0.0])
        elif k == "vn":
            values = numbers(stmt, 3, warn, minimum=None)
            nrm.append(values if values is not None else [0.0, 0.0, 1.0])
        elif k == "f":
            corners = []
            for token in stmt.args:
                parts = (token.split("/") + ["", ""])[:3]
                try:
                    c = (_index(parts[0], len(pos)),
                         _index(parts[1], len(uv)) if parts[1] else -1,
                         _index(parts[2], len(nrm)) if parts[2] else -1)
                except ValueError:
                    c = (None,)
                if None in c:
                    corners = None
                    break
                corners.append(c)
            if corners is None or len(corners) < 3:
                warn(f"{stmt.at}: malformed or out-of-range face {stmt.text!r}; face skipped")
                continue
            if current is None:
                current = groups.setdefault(DEFAULT_MATERIAL, Group(DEFAULT_MATERIAL, None))
            for i in range(1, len(corners) - 1):  # a fan: convex polygons, as OBJ requires
                current.corners += [corners[0], corners[i], corners[i + 1]]
            current.smooth |= smooth
        elif k == "usemtl":
            name = " ".join(stmt.args) or DEFAULT_MATERIAL
            current = groups.setdefault(name, Group(name, stmt))
        elif k == "mtllib":
            # names may hold spaces; several names per statement are allowed too
            joined = " ".join(stmt.args)
            names = [joined] if (path.parent / joined).is_file() else list(stmt.args)
            for name in names:
                mtllibs.append((path.parent / name.replace("\\", "/"), stmt))
        elif k == "s":
            smooth = bool(stmt.args) and stmt.args[0].lower() not in ("off", "0")
        elif k in ("g", "o"):
            pass  # names only: the meshes are split by material
        elif k in SKIPPED:
            if k not in skipped:
                warn(f"{stmt.at}: {k!r} ({SKIPPED[k]}) is not converted; skipped")
                skipped.add(k)
        elif k not in skipped:
            warn(f"{stmt.at}: unknown statement {k!r}; skipped")
            skipped.add(k)
    groups = {name: g for name, g in groups.items() if g.corners}
    return ObjScene(path, np.array(pos, dtype=float).reshape(-1, 3),
                    np.array(uv, dtype=float).reshape(-1, 2),
                    np.array(nrm, dtype=float).reshape(-1, 3), groups, mtllibs)


def group_mesh(scene: ObjScene, group: Group) -> dict[str, np.ndarray | None]:
    """A material's triangles as an indexed mesh: unique (v, vt, vn) corners.

    ``texcoords`` have v flipped (1 - v) to Mitsuba's convention, as Mitsuba's own
    ``obj`` loader does; ``normals`` is None where a corner lacks one (then Mitsuba
    computes them: flat, or smooth where the group had ``s`` on)."""
    corners = np.array(group.corners, dtype=np.int64).reshape(-1, 3)
    keys, inverse = np.unique(corners, axis=0, return_inverse=True)
    out: dict[str, np.ndarray | None] = {
        "positions": scene.positions[keys[:, 0]], "faces": inverse.reshape(-1, 3),
        "texcoords": None, "normals": None}
    if (keys[:, 1] >= 0).all() and len(scene.texcoords):
        t = scene.texcoords[keys[:, 1]]
        out["texcoords"] = np.stack([t[:, 0], 1.0 - t[:, 1]], axis=1)
    if (keys[:, 2] >= 0).all() and len(scene.normals):
        n = scene.normals[keys[:, 2]]
        length = np.linalg.norm(n, axis=1, keepdims=True)
        out["normals"] = n / np.where(length > 0, length, 1.0)
    return out


def write_ply(path: Path, mesh: dict) -> None:
    """One material's mesh as a PLY (:func:`mi_local.meshgen.write_ply`)."""
    write_ply_arrays(path, mesh["positions"], mesh["faces"], mesh["normals"], mesh["texcoords"])
