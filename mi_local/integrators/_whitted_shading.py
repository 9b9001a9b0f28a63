"""The scene's triangle meshes as ``whitted``'s flat and Gouraud shading read them:
one concatenated buffer for all meshes, so that a hit costs the same gathers
whatever the number of meshes.

* ``faces``: 3 global vertex indices per triangle, all meshes one after the
  other (a mesh's indices shifted by the vertices of the meshes before it);
* ``positions``, ``normals`` (unit, negated on a mesh with flipped normals;
  face-averaged where the mesh has none), ``texcoords`` (0 where the mesh has
  none): one entry per vertex of the concatenation;
* ``offsets``: indexed by a shape's registry id (``si.shape`` reinterpreted as
  ``UInt32``), the index of its first triangle in ``faces``, or ``NOT_MESH``.
  A hit reads its triangle as ``faces[offsets[id] + si.prim_index]``: one
  gather, not a compare per mesh.

Then :func:`elements` gives the points the per-vertex (Gouraud) or per-face
(flat) pass lights: position, shading normal, uv, BSDF and shape of every
vertex, or of every triangle's centroid with its face normal.

Scalar variants hold numpy arrays and a list of (mesh, first triangle) instead;
they are not traced, so a Python search there costs no kernel size.
"""

from __future__ import annotations

from typing import NamedTuple

import drjit as dr
import mitsuba as mi
import numpy as np

NOT_MESH = 0xFFFFFFFF  # offsets[id] of a shape that is no mesh (and of id 0: no shape)


def face_averaged_normals(positions: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """Vertex normals as the normalized average of the adjacent unit face normals."""
    p = positions.reshape(-1, 3).astype(np.float64)
    f = faces.reshape(-1, 3).astype(np.int64)
    fn = np.cross(p[f[:, 1]] - p[f[:, 0]], p[f[:, 2]] - p[f[:, 0]])
    length = np.linalg.norm(fn, axis=1, keepdims=True)
    fn = np.divide(fn, length, out=np.zeros_like(fn), where=length > 0)
    n = np.zeros_like(p)
    for j in range(3):
        np.add.at(n, f[:, j], fn)
    length = np.linalg.norm(n, axis=1, keepdims=True)
    return np.divide(n, length, out=np.zeros_like(n), where=length > 0).astype(np.float32)


def is_scalar() -> bool:
    """True in scalar variants, where a "lane" is one Python value and may be skipped."""
    return not dr.is_jit_v(mi.Float)


def registry_id(obj) -> int:
    """The registry id that ``si.shape`` (or a BSDF pointer) holds for ``obj``."""
    ptr = mi.ShapePtr(obj) if isinstance(obj, mi.Shape) else mi.BSDFPtr(obj)
    return int(dr.reinterpret_array(mi.UInt32, ptr)[0])


def buffers_key(scene, meshes: list) -> tuple | None:
    """What identifies the meshes' current buffers without reading them back: the JIT
    and AD variable indices of each buffer (``params.update()`` makes new ones); None
    in scalar variants (no indices: their table is built again, untraced, each time).
    Whoever keeps a table under this key keeps ``buffers(meshes)`` alive with it, so
    that no index is reused while the key is held."""
    if is_scalar():
        return None
    return (id(scene),) + tuple((b.index, b.index_ad) for b in buffers(meshes))


def buffers(meshes: list) -> list:
    """The buffers a table is built from (positions, faces, normals of each mesh)."""
    out = []
    for mesh in meshes:
        out += [mesh.vertex_positions_buffer(), mesh.faces_buffer()]
        if mesh.has_vertex_normals():
            out.append(mesh.vertex_normals_buffer())
    return out


class MeshTable(NamedTuple):
    """Every triangle mesh of a scene, concatenated (see the module's docstring)."""

    faces: object
    positions: object
    normals: object
    texcoords: object
    #: per triangle: -1 on a mesh with flipped normals, else 1
    face_sign: object
    #: per vertex and per triangle: the registry ids of the BSDF and the shape
    vertex_bsdf: object
    vertex_shape: object
    face_bsdf: object
    face_shape: object
    #: vectorised: UInt32 by registry id; scalar: [(mesh, first triangle, first vertex), ...]
    offsets: object
    vertex_count: int
    face_count: int


def _jit(cls, values: np.ndarray):
    """A drjit array of its own memory: one made from numpy may alias the numpy
    buffer, whose alignment drjit writes into the kernel (a new compile each render)."""
    return dr.copy(cls(np.ascontiguousarray(values).ravel()))


def _unit_rows(n: np.ndarray) -> np.ndarray:
    length = np.linalg.norm(n, axis=1, keepdims=True)
    return np.divide(n, length, out=np.zeros_like(n), where=length > 0)


def build(meshes: list, shapes: list) -> MeshTable:
    """The concatenation of ``meshes``' buffers; ``offsets`` covers every one of
    ``shapes`` (the scene's: a hit on any of them indexes it). Vectorised variants
    keep the positions as the meshes' own arrays (``dr.concat``), so AD through
    them works."""
    scalar = is_scalar()
    faces, positions, normals, uvs, offsets, signs = [], [], [], [], [], []
    vertex_bsdf, vertex_shape, face_bsdf, face_shape = [], [], [], []
    first_vertex = first_face = 0
    for mesh in meshes:
        nv, nf = int(mesh.vertex_count()), int(mesh.face_count())
        f = np.array(mesh.faces_buffer(), dtype=np.int64).reshape(-1, 3)
        p = mesh.vertex_positions_buffer()
        if mesh.has_vertex_normals():
            n = np.array(mesh.vertex_normals_buffer(), dtype=np.float64).reshape(-1, 3)
        else:
            n = face_averaged_normals(np.array(p), f)
        n = _unit_rows(n.astype(np.float64)) * (-1.0 if mesh.has_flipped_normals() else 1.0)
        uv = (np.array(mesh.vertex_texcoords_buffer()).reshape(-1, 2)
              if mesh.has_vertex_texcoords() else np.zeros((nv, 2)))
        faces.append(f + first_vertex)
        signs.append(np.full(nf, -1.0 if mesh.has_flipped_normals() else 1.0, np.float32))
        positions.append(np.array(p, dtype=np.float32).reshape(-1, 3) if scalar else p)
        normals.append(n.astype(np.float32))
        uvs.append(uv.astype(np.float32))
        if scalar:
            offsets.append((mesh, first_face, first_vertex))
        else:
            shape_id, bsdf_id = registry_id(mesh), registry_id(mesh.bsdf())
            offsets.append((shape_id, first_face))
            vertex_bsdf.append(np.full(nv, bsdf_id, np.uint32))
            vertex_shape.append(np.full(nv, shape_id, np.uint32))
            face_bsdf.append(np.full(nf, bsdf_id, np.uint32))
            face_shape.append(np.full(nf, shape_id, np.uint32))
        first_vertex += nv
        first_face += nf
    faces_np = np.concatenate(faces).astype(np.uint32)
    normals_np, uvs_np = np.concatenate(normals), np.concatenate(uvs)
    if scalar:
        return MeshTable(faces_np, np.concatenate(positions), normals_np, uvs_np,
                         np.concatenate(signs), None, None, None, None, offsets, first_vertex,
                         first_face)
    table = np.full(max(registry_id(shape) for shape in shapes) + 1, NOT_MESH, np.uint32)
    for shape_id, first in offsets:
        table[shape_id] = first
    return MeshTable(
        _jit(mi.UInt32, faces_np), dr.concat(positions) if len(positions) > 1 else positions[0],
        _jit(mi.Float, normals_np), _jit(mi.Float, uvs_np), _jit(mi.Float, np.concatenate(signs)),
        _jit(mi.UInt32, np.concatenate(vertex_bsdf)), _jit(mi.UInt32, np.concatenate(vertex_shape)),
        _jit(mi.UInt32, np.concatenate(face_bsdf)), _jit(mi.UInt32, np.concatenate(face_shape)),
        _jit(mi.UInt32, table), first_vertex, first_face)


class Elements(NamedTuple):
    """What the vectorised pass lights: one entry per vertex or per triangle."""

    p: mi.Point3f
    n: mi.Normal3f
    uv: mi.Point2f
    bsdf: object  # mi.BSDFPtr
    shape: object  # mi.ShapePtr


def elements(table: MeshTable, per_face: bool, repeat: int = 1) -> Elements:
    """The vertices (``per_face`` False) or the triangles' centroids with their
    face normals (True), each ``repeat`` times in a row (for several samples)."""
    count = table.face_count if per_face else table.vertex_count
    index = dr.arange(mi.UInt32, count * repeat) // repeat
    if per_face:
        face = dr.gather(mi.Vector3u, table.faces, index)
        p = [dr.gather(mi.Point3f, table.positions, face[j]) for j in range(3)]
        n = mi.Normal3f(dr.normalize(dr.cross(p[1] - p[0], p[2] - p[0])))
        n = n * dr.gather(mi.Float, table.face_sign, index)
        uv = sum(dr.gather(mi.Point2f, table.texcoords, face[j]) for j in range(3)) * (1 / 3)
        return Elements((p[0] + p[1] + p[2]) * (1.0 / 3.0), n, uv,
                        dr.reinterpret_array(mi.BSDFPtr, dr.gather(mi.UInt32, table.face_bsdf,
                                                                   index)),
                        dr.reinterpret_array(mi.ShapePtr, dr.gather(mi.UInt32, table.face_shape,
                                                                    index)))
    return Elements(dr.gather(mi.Point3f, table.positions, index),
                    dr.gather(mi.Normal3f, table.normals, index),
                    dr.gather(mi.Point2f, table.texcoords, index),
                    dr.reinterpret_array(mi.BSDFPtr, dr.gather(mi.UInt32, table.vertex_bsdf,
                                                               index)),
                    dr.reinterpret_array(mi.ShapePtr, dr.gather(mi.UInt32, table.vertex_shape,
                                                                index)))

