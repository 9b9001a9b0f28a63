"""Small triangle meshes for the shading-mode scenes and tests: icospheres with
exact vertex normals, written as binary PLY files that Mitsuba loads.

``python -m mi_local.meshgen [out_dir]`` (default ``scenes/meshes``) writes
``icosphere_<level>.ply`` for the levels in :data:`LEVELS`: level 0 is the
icosahedron (20 faces), each level splits every triangle into four.

:func:`mesh` builds the same geometry as an in-memory ``mi.Mesh`` for tests.
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

#: levels written to scenes/meshes: 1 (80 faces, low-poly), 3 (1280, high-poly) and
#: 2 and 4 (5120, the reference of the scenes); the tests build finer ones in memory.
LEVELS = (1, 2, 3, 4)


def icosphere(level: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(positions (V, 3), normals (V, 3), faces (F, 3)) of a unit icosphere."""
    t = (1.0 + 5.0**0.5) / 2.0
    v = [(-1, t, 0), (1, t, 0), (-1, -t, 0), (1, -t, 0), (0, -1, t), (0, 1, t),
         (0, -1, -t), (0, 1, -t), (t, 0, -1), (t, 0, 1), (-t, 0, -1), (-t, 0, 1)]
    f = [(0, 11, 5), (0, 5, 1), (0, 1, 7), (0, 7, 10), (0, 10, 11), (1, 5, 9), (5, 11, 4),
         (11, 10, 2), (10, 7, 6), (7, 1, 8), (3, 9, 4), (3, 4, 2), (3, 2, 6), (3, 6, 8),
         (3, 8, 9), (4, 9, 5), (2, 4, 11), (6, 2, 10), (8, 6, 7), (9, 8, 1)]
    verts = [np.array(p, dtype=np.float64) / np.linalg.norm(p) for p in v]
    faces = f
    for _ in range(level):
        cache: dict[tuple[int, int], int] = {}

        def midpoint(a: int, b: int, cache: dict = cache) -> int:
            key = (min(a, b), max(a, b))
            if key not in cache:
                m = verts[a] + verts[b]
                verts.append(m / np.linalg.norm(m))
                cache[key] = len(verts) - 1
            return cache[key]

        new = []
        for a, b, c in faces:
            ab, bc, ca = midpoint(a, b), midpoint(b, c), midpoint(c, a)
            new += [(a, ab, ca), (b, bc, ab), (c, ca, bc), (ab, bc, ca)]
        faces = new
    p = np.array(verts, dtype=np.float32)
    return p, p.copy(), np.array(faces, dtype=np.uint32)


def write_ply(path: Path, positions: np.ndarray, faces: np.ndarray,
              normals: np.ndarray | None = None, texcoords: np.ndarray | None = None) -> None:
    """A binary little-endian PLY that Mitsuba's ``ply`` shape loads: x y z, optionally
    nx ny nz and u v per vertex, triangle faces; written atomically."""
    from mi_local.io import atomic_path

    p = np.asarray(positions)
    props = [("x", p[:, 0]), ("y", p[:, 1]), ("z", p[:, 2])]
    if normals is not None:
        props += [(k, normals[:, i]) for i, k in enumerate(("nx", "ny", "nz"))]
    if texcoords is not None:
        props += [("u", texcoords[:, 0]), ("v", texcoords[:, 1])]
    header = ["ply", "format binary_little_endian 1.0", f"element vertex {len(p)}"]
    header += [f"property float {name}" for name, _ in props]
    header += [f"element face {len(faces)}", "property list uchar uint vertex_indices",
               "end_header"]
    vertex = np.stack([c for _, c in props], axis=1).astype("<f4")
    face = np.zeros(len(faces), dtype=[("n", "u1"), ("i", "<u4", (3,))])
    face["n"], face["i"] = 3, faces
    with atomic_path(Path(path)) as tmp:
        tmp.write_bytes(("\n".join(header) + "\n").encode() + vertex.tobytes() + face.tobytes())


def mesh(name: str, positions, faces, normals=None, bsdf=None):
    """An in-memory ``mi.Mesh`` (active variant); ``normals=None``: no vertex normals."""
    import drjit as dr
    import mitsuba as mi

    positions = np.asarray(positions, dtype=np.float32)
    faces = np.asarray(faces, dtype=np.uint32)
    props = mi.Properties()
    if bsdf is not None:
        props["bsdf"] = bsdf
    m = mi.Mesh(name, len(positions), len(faces), props=props,
                has_vertex_normals=normals is not None)
    params = mi.traverse(m)
    params["vertex_positions"] = dr.ravel(mi.Point3f(positions.T))
    params["faces"] = dr.ravel(mi.Vector3u(faces.T))
    if normals is not None:
        params["vertex_normals"] = dr.ravel(mi.Normal3f(np.asarray(normals, np.float32).T))
    params.update()
    return m


def main(argv: list[str]) -> None:
    out = Path(argv[0]) if argv else Path(__file__).resolve().parent.parent / "scenes" / "meshes"
    out.mkdir(parents=True, exist_ok=True)
    for level in LEVELS:
        p, n, f = icosphere(level)
        write_ply(out / f"icosphere_{level}.ply", p, f, normals=n)
        print(f"{out / f'icosphere_{level}.ply'}: {len(p)} vertices, {len(f)} faces")


if __name__ == "__main__":
    main(sys.argv[1:])
