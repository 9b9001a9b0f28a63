"""The lecture's local-illumination integrator (``whitted``): ambient + direct
light from every emitter + emission, with recursion through delta (mirror and
refraction) components only, as in classic (Whitted) ray tracing.

At every hit it computes the lecture's

    I = k_a L_a + sum over emitters of [ f(wi, wo) cos_o * (emitter sample) ]

* **ambient** ``k_a L_a``: ``L_a`` is ``ambient``, ``k_a`` the BSDF's
  ``eval_diffuse_reflectance`` (0 for a BSDF without a diffuse part);
* **direct light**: one ``sample_direction`` of *every* emitter of the scene
  (exact for delta lights such as ``point``, ``spot``, ``d3dpoint``, ``d3dspot``,
  ``directional``; one Monte Carlo sample for area and environment lights),
  multiplied by ``bsdf.eval``; ``shadows`` sends a shadow ray per emitter;
* **emission** of the surface (or environment) the ray hits;
* **recursion** through the BSDF's delta components only (``BSDFFlags.Delta``):
  a mirror or a glass continues the ray, a diffuse or glossy surface ends it.
  A BSDF with several delta lobes (a dielectric's reflection and refraction)
  follows one of them, chosen by the BSDF's own sampling, so the classic
  ray-tree is estimated over the pixel samples rather than split.

There is no indirect diffuse or glossy light: that is the empirical model's
bias. Its physical counterpart is ``path`` with a ``constant`` environment of
radiance ``L_a`` in place of the ambient term (``scenes/whitted_path.xml``).
With ``ambient`` 0, delta lights, diffuse surfaces and no interreflection,
``whitted`` equals ``direct``.

Shading modes (``shading``), for local lighting (ambient + direct, shadows
included) on triangle meshes:

* ``phong`` (default): per pixel with the interpolated vertex normal, which is
  what Mitsuba does with vertex normals;
* ``gouraud``: evaluated at the hit triangle's three vertices, with their
  vertex normals, each seen from the ray's origin (the camera), then
  interpolated with the hit's barycentric coordinates. A mesh without vertex
  normals (``face_normals=true``) gets the average of the adjacent unit face
  normals;
* ``flat``: evaluated once per triangle, at its centroid with the face normal.

Non-mesh shapes are lit per pixel in every mode (a warning says so, once).
Emission and the delta recursion always use the hit itself.

.. list-table::
   :header-rows: 1

   * - Parameter
     - Type
     - Default
     - Meaning
   * - ``ambient``
     - spectrum
     - 0
     - L_a, the ambient radiance. Exposed (``ambient.value``).
   * - ``shadows``
     - boolean
     - true
     - send shadow rays toward the emitters
   * - ``shading``
     - string
     - ``phong``
     - ``phong``, ``gouraud`` or ``flat`` (see above)
   * - ``max_depth``
     - integer >= -1
     - 8
     - longest path, counted as in ``path``: 1 shows only emitters, 2 adds the
       local lighting at the first hit, each delta bounce adds one; -1 is no
       limit (Russian roulette ends the paths)
   * - ``rr_depth``
     - integer >= 1
     - 5
     - the depth from which Russian roulette may end a delta path
   * - ``hide_emitters``
     - boolean
     - false
     - hide directly visible emitters (as in ``path``)

Unpolarized variants (RGB, mono, spectral).

.. code-block:: xml

    <integrator type="whitted">
        <rgb name="ambient" value="0.1"/>
        <string name="shading" value="gouraud"/>
    </integrator>
"""

from __future__ import annotations

import drjit as dr
import mitsuba as mi
import numpy as np

from mi_local.params import ParameterError, check_texture, get_choice, is_constant_zero, warn
from mi_local.plugin import IntegratorPlugin

SHADINGS = ("phong", "gouraud", "flat")
_UNLIMITED = 2**31 - 1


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


def _get_int(props, name: str, default: int, minimum: int) -> int:
    raw = props.get(name, default)
    try:
        value = int(raw)
    except (TypeError, ValueError):
        raise ParameterError("whitted", name, f"must be an integer (got {raw!r})") from None
    if value < minimum:
        raise ParameterError("whitted", name, f"must be >= {minimum} (got {value})")
    return value


class Whitted(IntegratorPlugin):
    NAME = "whitted"

    def __init__(self, props: mi.Properties):
        try:
            self.m_ambient = props.get_emissive_texture("ambient", 0.0)
        except RuntimeError:
            # spectral variants: an illuminant scaled by 0 has no mass to sample; a zero
            # ambient needs none
            self.m_ambient = props.get_unbounded_texture("ambient", 0.0)
            if not is_constant_zero(self.m_ambient):
                raise
        if self.m_ambient.is_spatially_varying():
            raise ParameterError(self.NAME, "ambient", "must be a spectrum, not a spatial texture")
        # NaN / inf refused naming the parameter (stability table: "ambient=nan refused")
        check_texture(self.NAME, "ambient", self.m_ambient)
        self.m_shadows = bool(props.get("shadows", True))
        self.m_shading = get_choice(props, self.NAME, "shading", "phong", SHADINGS)
        self.m_max_depth = _get_int(props, "max_depth", 8, -1)
        self.m_rr_depth = _get_int(props, "rr_depth", 5, 1)
        self.m_warned = False

    # ----------------------------------------------------------- parameters

    def traverse(self, callback):
        callback.put("ambient", self.m_ambient, mi.ParamFlags.Differentiable)

    def parameters_changed(self, keys):
        pass

    def aov_names(self):
        return []

    def to_string(self) -> str:
        return (
            f"Whitted[ambient={self.m_ambient}, shadows={self.m_shadows}, "
            f"shading={self.m_shading!r}, max_depth={self.m_max_depth}, "
            f"rr_depth={self.m_rr_depth}]"
        )

    # ---------------------------------------------------------- preparation

    def _prepare(self, scene):
        """Per-trace set-up: the non-mesh warning and face-averaged vertex normals."""
        shapes = scene.shapes()
        meshes = [s for s in shapes if s.is_mesh()]
        if self.m_shading != "phong" and len(meshes) < len(shapes) and not self.m_warned:
            self.m_warned = True
            warn(
                f"whitted: shading={self.m_shading!r} applies to triangle meshes only; "
                "the other shapes of the scene are lit per pixel"
            )
        self._avg = None
        if self.m_shading != "gouraud":
            return bool(meshes)
        chunks, table, offset = [], [], 0
        for mesh in meshes:
            if mesh.has_vertex_normals():
                continue
            params = mi.traverse(mesh)
            n = face_averaged_normals(
                np.array(params["vertex_positions"]), np.array(params["faces"])
            )
            chunks.append(n.ravel())
            table.append((mesh, offset))
            offset += n.shape[0]
        if chunks:
            self._avg = (mi.Float(np.concatenate(chunks)), table)
        return bool(meshes)

    # ------------------------------------------------------- local lighting

    def _light_at(self, scene, sampler, bsdf, si, active):
        """k_a L_a + direct light from every emitter at ``si`` (with ``si.wi``)."""
        ctx = mi.BSDFContext()
        result = self.m_ambient.eval(si, active) * bsdf.eval_diffuse_reflectance(si, active)
        for emitter in scene.emitters():
            ds, weight = emitter.sample_direction(si, sampler.next_2d(active), active)
            lit = active & (ds.pdf != 0) & dr.any(weight != 0)
            if self.m_shadows:
                lit &= ~scene.ray_test(si.spawn_ray_to(ds.p), lit)
            f = bsdf.eval(ctx, si, si.to_local(ds.d), lit)
            result += dr.select(lit, f * weight, 0.0)
        return dr.select(active, result, 0.0)

    def _vertex_si(self, si, ray, p, n_geo, n_shading, uv, use):
        """``si`` moved to point ``p`` with normals n_geo / n_shading, seen from ray.o."""
        s = mi.SurfaceInteraction3f(si)
        s.p = dr.select(use, p, si.p)
        s.n = dr.select(use, n_geo, si.n)
        frame = mi.Frame3f(n_shading)
        s.sh_frame = mi.Frame3f(
            dr.select(use, frame.s, si.sh_frame.s),
            dr.select(use, frame.t, si.sh_frame.t),
            dr.select(use, frame.n, si.sh_frame.n),
        )
        s.uv = dr.select(use, uv, si.uv)
        wi_world = dr.normalize(ray.o - s.p)
        s.wi = dr.select(use, s.to_local(wi_world), si.wi)
        return s

    def _local(self, scene, sampler, ray, si, bsdf, active, has_meshes):
        if self.m_shading == "phong" or not has_meshes:
            return self._light_at(scene, sampler, bsdf, si, active)

        is_mesh = active & si.shape.is_mesh()
        mesh = mi.MeshPtr(si.shape)
        face = mesh.face_indices(si.prim_index, is_mesh)
        p = [mesh.vertex_position(face[j], is_mesh) for j in range(3)]
        flip = mesh.has_flipped_normals()
        sign = dr.select(flip, -1.0, 1.0)
        n_face = mi.Normal3f(sign * dr.normalize(dr.cross(p[1] - p[0], p[2] - p[0])))
        has_uv = is_mesh & mesh.has_vertex_texcoords()
        uv_vertex = [mi.Point2f(0, 0), mi.Point2f(1, 0), mi.Point2f(0, 1)]
        uv = [
            dr.select(has_uv, mesh.vertex_texcoord(face[j], has_uv), uv_vertex[j])
            for j in range(3)
        ]

        if self.m_shading == "flat":
            centroid = (p[0] + p[1] + p[2]) * (1.0 / 3.0)
            s = self._vertex_si(
                si, ray, centroid, n_face, n_face, (uv[0] + uv[1] + uv[2]) * (1.0 / 3.0), is_mesh
            )
            return self._light_at(scene, sampler, bsdf, s, active)

        # gouraud: the lighting at the three vertices, interpolated
        has_vn = is_mesh & mesh.has_vertex_normals()
        normals = []
        for j in range(3):
            n = mesh.vertex_normal(face[j], has_vn)
            if self._avg is not None:
                buffer, table = self._avg
                offset = mi.UInt32(0)
                for shape, first in table:
                    offset = dr.select(si.shape == mi.ShapePtr(shape), first, offset)
                avg = dr.gather(mi.Vector3f, buffer, offset + face[j], is_mesh & ~has_vn)
                n = dr.select(has_vn, n, avg)
            normals.append(mi.Normal3f(sign * dr.normalize(n)))

        e1, e2, v = p[1] - p[0], p[2] - p[0], si.p - p[0]
        d11, d12, d22 = dr.dot(e1, e1), dr.dot(e1, e2), dr.dot(e2, e2)
        v1, v2 = dr.dot(v, e1), dr.dot(v, e2)
        denom = d11 * d22 - d12 * d12
        inv = dr.select(denom > 0, dr.rcp(denom), 0.0)
        b1 = (d22 * v1 - d12 * v2) * inv
        b2 = (d11 * v2 - d12 * v1) * inv
        weights = [
            dr.select(is_mesh, 1.0 - b1 - b2, 1.0),
            dr.select(is_mesh, b1, 0.0),
            dr.select(is_mesh, b2, 0.0),
        ]
        result = mi.Spectrum(0.0)
        for j in range(3):
            s = self._vertex_si(si, ray, p[j], n_face, normals[j], uv[j], is_mesh)
            use = active if j == 0 else is_mesh
            result += weights[j] * self._light_at(scene, sampler, bsdf, s, use)
        return dr.select(active, result, 0.0)

    # ----------------------------------------------------------- the kernel

    def sample(self, scene, sampler, ray, medium=None, active=True):
        has_meshes = self._prepare(scene)
        max_depth = _UNLIMITED if self.m_max_depth < 0 else self.m_max_depth
        rr_depth = self.m_rr_depth
        hide = bool(self.hide_emitters)
        delta_ctx = mi.BSDFContext()
        delta_ctx.type_mask = mi.BSDFFlags.Delta

        def body(sampler, ray, beta, result, depth, valid, active):
            si = scene.ray_intersect(ray, mi.RayFlags.All, depth == 0, active)
            valid |= active & (depth == 0) & si.is_valid()
            visible = active & ~(hide & (depth == 0))
            emitted = si.emitter(scene, visible).eval(si, visible)
            result += dr.select(visible, beta * emitted, 0.0)

            shade = active & si.is_valid() & (depth + 1 < max_depth)
            bsdf = si.bsdf(ray)
            result += beta * self._local(scene, sampler, ray, si, bsdf, shade, has_meshes)

            bs, weight = bsdf.sample(
                delta_ctx, si, sampler.next_1d(shade), sampler.next_2d(shade), shade
            )
            beta *= dr.select(shade, weight, 0.0)
            go_on = (
                shade
                & mi.has_flag(bs.sampled_type, mi.BSDFFlags.Delta)
                & (dr.max(mi.unpolarized_spectrum(beta)) > 0)
            )
            # Russian roulette on long delta paths
            q = dr.minimum(dr.max(mi.unpolarized_spectrum(beta)), 0.95)
            roulette = go_on & (depth + 1 >= rr_depth)
            survive = sampler.next_1d(roulette) < q
            beta = dr.select(roulette, beta / dr.select(q > 0, q, 1.0), beta)
            go_on &= ~roulette | survive

            ray = si.spawn_ray(si.to_world(bs.wo))
            return sampler, ray, beta, result, depth + 1, valid, go_on

        active = mi.Bool(active)
        if max_depth == 0:
            return mi.Spectrum(0.0), dr.zeros(mi.Bool, dr.width(ray)) & active, []
        state = (
            sampler,
            mi.Ray3f(ray),
            mi.Spectrum(1.0),
            mi.Spectrum(0.0),
            mi.UInt32(0),
            mi.Bool(False),
            active,
        )
        state = dr.while_loop(
            state,
            lambda sampler, ray, beta, result, depth, valid, active: active,
            body,
            labels=("sampler", "ray", "beta", "result", "depth", "valid", "active"),
            label="whitted",
        )
        return state[3], state[5], []
