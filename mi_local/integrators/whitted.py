"""The lecture's local-illumination integrator (``whitted``): ambient + direct
light from every emitter + emission, with recursion through delta (mirror and
refraction) components only, as in classic (Whitted) ray tracing.

At every hit it computes the lecture's

    I = k_a L_a + sum over emitters of [ f(wi, wo) cos_o * (emitter sample) ]

* **ambient** ``k_a L_a``: ``L_a`` is ``ambient``; ``k_a`` is the BSDF's
  ``eval_diffuse_reflectance`` where the BSDF has a diffuse component
  (``BSDFFlags.Diffuse``) and 0 where it has none. The flag decides because
  Mitsuba's default ``eval_diffuse_reflectance`` (``eval(wo = z) * pi``, for
  BSDFs that do not override it) is no reflectance for glossy lobes: it gives
  25 for ``roughconductor`` and 1.01 for ``roughdielectric`` seen head-on;
* **direct light**, at vertices whose BSDF has a diffuse or glossy component
  (``BSDFFlags.Smooth``, as ``path`` decides where to sample emitters): one
  ``sample_direction`` of *every* emitter of the scene (exact for delta lights
  such as ``point``, ``spot``, ``d3dpoint``, ``d3dspot``, ``directional``; one
  Monte Carlo sample for area and environment lights), multiplied by
  ``bsdf.eval``; ``shadows`` sends a shadow ray per emitter. A delta-only vertex
  (a smooth mirror or glass) samples no light and traces no shadow ray: its
  ``eval`` is 0 for every sampled direction;
* **emission** of the surface (or environment) the ray hits;
* **recursion** through the BSDF's delta components only (``BSDFFlags.Delta``):
  a mirror or a glass continues the ray, a diffuse or glossy surface ends it.
  A BSDF with several delta lobes (a dielectric's reflection and refraction)
  follows one of them, chosen by the BSDF's own sampling, so the classic
  ray-tree is estimated over the pixel samples rather than split.
  Russian roulette is ``path``'s (src/integrators/path.cpp): from ``rr_depth``
  on, a path survives with probability ``min(max(beta) * eta^2, 0.95)``, where
  ``eta`` is the product of the relative indices of the refractions so far, so
  that the radiance scaling of a refraction (1/eta^2 entering glass) does not
  end paths inside glass early; survivors are divided by that probability.

Scene preparation (the warning about non-mesh shapes, the face-averaged vertex
normals of meshes without normals, the mesh buffers that flat and Gouraud
shading gather from) runs once per ``render`` call, in
``render()``, before Mitsuba's own ``SamplingIntegrator.render`` calls
``sample()`` for each pass; ``render_forward`` / ``render_backward`` go through
``render()`` too. A scene changed with ``params.update()`` is prepared again on
its next render. ``sample()`` called directly, outside a render, prepares the
scene itself on every call.

Automatic differentiation: Mitsuba's ``Integrator::render_forward`` and
``render_backward`` (integrator.cpp) differentiate this ``render()`` with loop
recording off, so forward and reverse mode work for ``ambient`` and for every
BSDF and light parameter, delta lobes included (``prb`` cannot differentiate a
delta lobe); tests/test_gradients.py checks them against finite differences.
Unlike ``prb`` there is no path replay: the AD graph of the whole render is
kept, which suits the small images of a fit.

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
     - L_a, the ambient radiance. Exposed (``ambient.value``, differentiable).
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

from typing import NamedTuple

import drjit as dr
import mitsuba as mi
import numpy as np

from mi_local.lobes import logical_not
from mi_local.params import (
    ParameterError,
    check_texture,
    get_choice,
    is_constant_zero,
    varies_over_surface,
    warn,
)
from mi_local.plugin import IntegratorPlugin

SHADINGS = ("phong", "gouraud", "flat")
_UNLIMITED = 2**31 - 1
_RR_MAX = 0.95  # path.cpp's cap on the survival probability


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


def _is_scalar() -> bool:
    """True in scalar variants, where a "lane" is one Python value and may be skipped."""
    return not dr.is_jit_v(mi.Float)


def russian_roulette(beta: mi.Spectrum, eta: mi.Float, depth: mi.UInt32, rr_depth: int,
                     sample: mi.Float, active: mi.Bool) -> tuple[mi.Spectrum, mi.Bool]:
    """``path``'s Russian roulette after a bounce: (new beta, survives).

    ``depth`` is the vertex just left (0 = the camera's first hit), so roulette
    starts when ``depth + 1 >= rr_depth``, as path.cpp counts. The survival
    probability ``min(max(beta) * eta^2, 0.95)`` uses the unitless throughput:
    ``eta^2`` cancels the radiance scaling of the refractions so far.
    """
    beta_max = dr.max(mi.unpolarized_spectrum(beta))
    q = dr.minimum(beta_max * dr.square(eta), _RR_MAX)
    roulette = active & (depth + 1 >= rr_depth)
    beta = dr.select(roulette, beta * dr.rcp(dr.select(q > 0, q, 1.0)), beta)
    return beta, active & (logical_not(roulette) | (sample < q))


class MeshData(NamedTuple):
    """One triangle mesh of the scene, as the flat and Gouraud modes read it."""

    ptr: object  # what si.shape is compared with: mi.ShapePtr of the mesh (scalar: the mesh)
    faces: object  # 3 indices per triangle
    positions: object  # 3 floats per vertex
    texcoords: object  # 2 floats per vertex, or None
    #: Gouraud: 3 floats per vertex (the mesh's, or face-averaged), numpy (n, 3) in scalar
    #: variants; None otherwise
    normals: object
    flipped: bool


class Prepared(NamedTuple):
    """What a render needs from the scene, computed on the CPU once per render."""

    scene: object
    has_meshes: bool
    #: every mesh's buffers (flat and Gouraud only). Vectorised variants gather from
    #: them directly, with no call through ``mi.MeshPtr``: such a call is traced for
    #: every shape registered in the variant, those of other scenes alive included, and
    #: failed there ("attempted to gather from an empty array")
    meshes: tuple = ()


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
        if varies_over_surface(self.m_ambient):
            raise ParameterError(self.NAME, "ambient", "must be a spectrum, not a spatial texture")
        # NaN / inf refused naming the parameter (stability table: "ambient=nan refused")
        check_texture(self.NAME, "ambient", self.m_ambient)
        self.m_shadows = bool(props.get("shadows", True))
        self.m_shading = get_choice(props, self.NAME, "shading", "phong", SHADINGS)
        self.m_max_depth = _get_int(props, "max_depth", 8, -1)
        self.m_rr_depth = _get_int(props, "rr_depth", 5, 1)
        self.m_warned = False
        self.m_prepared = None  # set by render() for the sample() calls of that render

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

    def render(self, scene: mi.Scene, sensor: int | mi.Sensor = 0, seed: int = 0, spp: int = 0,
               develop: bool = True, evaluate: bool = True) -> mi.TensorXf:
        """Prepare the scene once, then Mitsuba's ``SamplingIntegrator.render``.

        As in Mitsuba's Python integrators (``mitsuba.ad.integrators.common``),
        the per-render work happens here, not in ``sample()``, which the base
        class calls once per pass (and, in scalar variants, once per sample).
        """
        prepared = self.m_prepared
        if prepared is not None and prepared.scene is scene:
            # re-entered: the base's C++ render dispatches back here through
            # the trampoline when it was called from Python
            return super().render(scene, sensor, seed, spp, develop, evaluate)
        self.m_prepared = self._prepare(scene)
        try:
            return super().render(scene, sensor, seed, spp, develop, evaluate)
        finally:
            self.m_prepared = prepared

    def _prepare(self, scene) -> Prepared:
        """Per-render set-up: the non-mesh warning and face-averaged vertex normals."""
        shapes = scene.shapes()
        meshes = [s for s in shapes if s.is_mesh()]
        if self.m_shading != "phong" and len(meshes) < len(shapes) and not self.m_warned:
            self.m_warned = True
            warn(
                f"whitted: shading={self.m_shading!r} applies to triangle meshes only; "
                "the other shapes of the scene are lit per pixel"
            )
        if self.m_shading == "phong":
            return Prepared(scene, bool(meshes))
        return Prepared(scene, bool(meshes), tuple(self._mesh_data(mesh) for mesh in meshes))

    def _mesh_data(self, mesh) -> MeshData:
        """A mesh's buffers as they are (so AD through them keeps working), with
        face-averaged normals for a Gouraud-shaded mesh that has none."""
        positions, faces = mesh.vertex_positions_buffer(), mesh.faces_buffer()
        texcoords = mesh.vertex_texcoords_buffer() if mesh.has_vertex_texcoords() else None
        normals = None
        if self.m_shading == "gouraud":
            if mesh.has_vertex_normals():
                normals = mesh.vertex_normals_buffer()
            else:
                normals = face_averaged_normals(np.array(positions), np.array(faces))
                if not _is_scalar():
                    normals = mi.Float(normals.ravel())
        return MeshData(mesh if _is_scalar() else mi.ShapePtr(mesh), faces, positions,
                        texcoords, normals, bool(mesh.has_flipped_normals()))

    # ------------------------------------------------------- local lighting

    def _light_at(self, scene, sampler, bsdf, si, active):
        """k_a L_a + direct light from every emitter at ``si`` (with ``si.wi``)."""
        ctx = mi.BSDFContext()
        diffuse = active & mi.has_flag(bsdf.flags(), mi.BSDFFlags.Diffuse)
        k_a = bsdf.eval_diffuse_reflectance(si, diffuse)
        result = dr.select(diffuse, self.m_ambient.eval(si, diffuse) * k_a, 0.0)
        for emitter in scene.emitters():
            ds, weight = emitter.sample_direction(si, sampler.next_2d(active), active)
            lit = active & (ds.pdf != 0) & dr.any(weight != 0)
            if self.m_shadows:
                lit &= logical_not(scene.ray_test(si.spawn_ray_to(ds.p), lit))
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

    def _triangle(self, prepared: Prepared, si, active):
        """The hit triangle: (is a mesh, vertex positions, texcoords, vertex normals or
        None, normal sign), gathered from the buffer of the mesh ``si`` hit."""
        scalar = _is_scalar()
        uv_default = [mi.Point2f(0, 0), mi.Point2f(1, 0), mi.Point2f(0, 1)]
        if scalar:  # si.shape is the Mesh itself: no vectorised call to go wrong
            mesh = si.shape
            face = mesh.face_indices(si.prim_index, True)
            p = [mesh.vertex_position(face[j], True) for j in range(3)]
            uv = ([mesh.vertex_texcoord(face[j], True) for j in range(3)]
                  if mesh.has_vertex_texcoords() else uv_default)
            normals = None
            if self.m_shading == "gouraud":
                data = next(m for m in prepared.meshes if m.ptr == mesh)
                normals = [mesh.vertex_normal(face[j], True) if mesh.has_vertex_normals()
                           else mi.Vector3f(*data.normals[face[j]]) for j in range(3)]
            return True, p, uv, normals, -1.0 if mesh.has_flipped_normals() else 1.0
        is_mesh = mi.Bool(False)
        p = [mi.Point3f(0.0) for _ in range(3)]
        uv = list(uv_default)
        normals = [mi.Normal3f(0.0) for _ in range(3)] if self.m_shading == "gouraud" else None
        sign = mi.Float(1.0)
        for mesh in prepared.meshes:  # a scene's meshes are few; each costs a compare
            hit = active & (si.shape == mesh.ptr)
            is_mesh |= hit
            face = dr.gather(mi.Vector3u, mesh.faces, si.prim_index, hit)
            for j in range(3):
                p[j] = dr.select(hit, dr.gather(mi.Point3f, mesh.positions, face[j], hit), p[j])
                if mesh.texcoords is not None:
                    uv[j] = dr.select(hit, dr.gather(mi.Point2f, mesh.texcoords, face[j], hit),
                                      uv[j])
                if normals is not None:
                    normals[j] = dr.select(
                        hit, dr.gather(mi.Normal3f, mesh.normals, face[j], hit), normals[j])
            if mesh.flipped:
                sign = dr.select(hit, -1.0, sign)
        return is_mesh, p, uv, normals, sign

    def _local(self, scene, sampler, ray, si, bsdf, active, prepared: Prepared):
        scalar = _is_scalar()
        if self.m_shading == "phong" or not prepared.has_meshes or (
            scalar and not (active and si.shape.is_mesh())
        ):
            return self._light_at(scene, sampler, bsdf, si, active)

        is_mesh, p, uv, vertex_normals, sign = self._triangle(prepared, si, active)
        n_face = mi.Normal3f(sign * dr.normalize(dr.cross(p[1] - p[0], p[2] - p[0])))

        if self.m_shading == "flat":
            centroid = (p[0] + p[1] + p[2]) * (1.0 / 3.0)
            s = self._vertex_si(
                si, ray, centroid, n_face, n_face, (uv[0] + uv[1] + uv[2]) * (1.0 / 3.0), is_mesh
            )
            return self._light_at(scene, sampler, bsdf, s, active)

        # gouraud: the lighting at the three vertices, interpolated
        normals = [mi.Normal3f(sign * dr.normalize(n)) for n in vertex_normals]

        e1, e2, v = p[1] - p[0], p[2] - p[0], si.p - p[0]
        d11, d12, d22 = dr.dot(e1, e1), dr.dot(e1, e2), dr.dot(e2, e2)
        v1, v2 = dr.dot(v, e1), dr.dot(v, e2)
        denom = d11 * d22 - d12 * d12
        inv = dr.select(denom > 0, dr.rcp(dr.select(denom > 0, denom, 1.0)), 0.0)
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

    def _emitted(self, scene, si, active):
        """Emission of the surface (or environment) that ``si`` hit."""
        emitter = si.emitter(scene, active)
        if _is_scalar() and (not active or emitter is None):
            return mi.Spectrum(0.0)
        return dr.select(active, emitter.eval(si, active), 0.0)

    def _scatter(self, scene, sampler, ray, si, active, prepared: Prepared):
        """At a hit: (local light, next ray, delta sample weight, its eta, continue?)."""
        if _is_scalar() and not active:  # one lane: no BSDF to query (si may be invalid)
            return mi.Spectrum(0.0), ray, mi.Spectrum(0.0), 1.0, False
        bsdf = si.bsdf(ray)
        # light only where a diffuse or glossy component can reflect it (path.cpp)
        smooth = active & mi.has_flag(bsdf.flags(), mi.BSDFFlags.Smooth)
        local = mi.Spectrum(0.0)
        if not _is_scalar() or smooth:
            local = self._local(scene, sampler, ray, si, bsdf, smooth, prepared)

        delta_ctx = mi.BSDFContext()
        delta_ctx.type_mask = mi.BSDFFlags.Delta
        bs, weight = bsdf.sample(
            delta_ctx, si, sampler.next_1d(active), sampler.next_2d(active), active
        )
        weight = dr.select(active, weight, 0.0)
        go_on = active & mi.has_flag(bs.sampled_type, mi.BSDFFlags.Delta)
        next_ray = si.spawn_ray(si.to_world(bs.wo))
        return local, next_ray, weight, dr.select(go_on, bs.eta, 1.0), go_on

    @dr.syntax
    def sample(self, scene, sampler, ray, medium=None, active=True):
        prepared = self.m_prepared
        if dr.hint(prepared is None or prepared.scene is not scene, mode="scalar"):
            prepared = self._prepare(scene)  # called outside render()
        max_depth = _UNLIMITED if self.m_max_depth < 0 else self.m_max_depth
        hide = bool(self.hide_emitters)

        active = mi.Bool(active)
        if dr.hint(max_depth == 0, mode="scalar"):
            return mi.Spectrum(0.0), dr.zeros(mi.Bool, dr.width(ray)) & active, []

        ray = mi.Ray3f(ray)
        beta = mi.Spectrum(1.0)  # throughput
        eta = mi.Float(1.0)  # product of the relative indices refracted through
        result = mi.Spectrum(0.0)
        depth = mi.UInt32(0)
        valid = mi.Bool(False)

        while dr.hint(active, max_iterations=max_depth, label="whitted"):
            si = scene.ray_intersect(ray, mi.RayFlags.All, depth == 0, active)
            valid |= active & (depth == 0) & si.is_valid()
            visible = active & ((depth > 0) | (not hide))
            result += beta * self._emitted(scene, si, visible)

            shade = active & si.is_valid() & (depth + 1 < max_depth)
            local, ray, weight, bs_eta, go_on = self._scatter(
                scene, sampler, ray, si, shade, prepared
            )
            result += beta * local
            beta *= weight
            eta *= bs_eta
            go_on &= dr.max(mi.unpolarized_spectrum(beta)) > 0
            beta, go_on = russian_roulette(
                beta, eta, depth, self.m_rr_depth, sampler.next_1d(go_on), go_on
            )
            depth += 1
            active = go_on

        return result, valid, []
