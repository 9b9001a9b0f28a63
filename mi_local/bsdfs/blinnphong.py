"""Blinn-Phong glossy reflection (``blinnphong``), diffuse + a cos^p lobe of the
half vector.

The lecture's (N.H)^P with h = normalize(wi + wo) (``viewer="local"``) or, for
Direct3D's LOCALVIEWER = FALSE, h = normalize(v_inf + wo) with a fixed view
direction v_inf (``viewer="infinite"``); cos_h = max(0, h.z).

* ``energy`` (default): f = k_d / pi + k_s (p + 8) / (8 pi) cos_h^p, the usual
  normalization of the Blinn-Phong lobe (Akenine-Moller et al.). An
  approximation: at normal incidence (k_s = 1) it reflects
  (p + 8)(2^(-p/2) + p) / ((p + 2)(p + 4)), up to 7.5 % more than it receives,
  with the peak at p = 8.8; exact only as p -> 0 or inf.
* ``exact``: f = k_d / pi + k_s (p + 2)(p + 4) / (8 pi (2^(-p/2) + p)) cos_h^p
  (Giesen 2009, :func:`mi_local.lobes.blinn_phong_exact_norm`): the
  cosine-weighted lobe reflects exactly k_s at normal incidence, for every p
  (1 / pi at p = 0; finite for huge p, where 2^(-p/2) underflows to 0).
* ``classic``: eval = f cos_o = (k_d cos_o + k_s cos_h^p) / pi.

.. list-table::
   :header-rows: 1

   * - Parameter
     - Type
     - Default
     - Meaning
   * - ``diffuse_reflectance``
     - texture or spectrum
     - 0.5
     - k_d; the constant 0 removes the diffuse lobe (and its cost)
   * - ``specular_reflectance``
     - texture or spectrum
     - 0.2
     - k_s; the constant 0 removes the glossy lobe (and its cost)
   * - ``exponent``
     - float >= 0, or texture
     - 30
     - p; finite (p = inf is refused, use ``conductor``); an opaque float in
       ``traverse``, or a texture (p per surface point), as for ``phong``
   * - ``normalization``
     - string
     - ``energy``
     - ``energy``, ``exact`` or ``classic``
   * - ``viewer``
     - string
     - ``local``
     - ``local``: h from the true wi; ``infinite``: h from ``view_direction``
   * - ``view_direction``
     - vector
     - (0, 0, 1)
     - world-space direction *toward* the viewer, used only by ``infinite``;
       normalized at load time, the zero vector is refused
   * - ``sampling``
     - string
     - ``lobe``
     - ``lobe``: sample h from cos^p(theta_h) and reflect; ``cosine``: cosine
       hemisphere only

Every normalization is exact (or nearly) at normal incidence only: at
oblique incidence the wo lobe of a fixed half-vector lobe covers the solid
angle 4 (wi.h) ~ 4 cos(theta_i) times its h lobe's and is weighted by
cos_o ~ cos(theta_i), so the albedo falls about as cos^2(theta_i) (p = 1000,
``exact``, 80 deg: 0.0321; cos^2 80 deg = 0.0302), not because the lobe
crosses the horizon. Roughness mapping (``BlinnPhong.walter_alpha``): Walter
et al. 2007's alpha = sqrt(2 / (p + 2)) itself, a half-vector lobe.

Sampling draws h from the normalized cos^p(theta_h) density and reflects the
view direction about it, pdf_wo = pdf_h / (4 |wo.h|), in a mixture with the
cosine hemisphere. The one-sided rule uses the true wi in both viewer modes.

.. code-block:: xml

    <bsdf type="blinnphong">
        <float name="exponent" value="200"/>
        <string name="viewer" value="infinite"/>
        <vector name="view_direction" x="0" y="0.3" z="1"/>
    </bsdf>
"""

from __future__ import annotations

import math

import drjit as dr
import mitsuba as mi

from mi_local import lobes
from mi_local.bsdfs._glossy import GlossyReflectionModel
from mi_local.params import ParameterError, get_choice, scalar

VIEWERS = ("local", "infinite")


class BlinnPhong(GlossyReflectionModel):
    NAME = "blinnphong"
    ENERGY_A = 8.0
    ENERGY_B = 8.0
    NORMALIZATIONS = ("energy", "exact", "classic")

    def __init__(self, props: mi.Properties):
        super().__init__(props)
        self.m_viewer = get_choice(props, self.NAME, "viewer", "local", VIEWERS)
        v = props.get("view_direction", mi.ScalarVector3f(0, 0, 1))
        v = [float(v[0]), float(v[1]), float(v[2])]
        norm = math.sqrt(sum(c * c for c in v))
        if not all(math.isfinite(c) for c in v):
            raise ParameterError(self.NAME, "view_direction", f"must be finite (got {v})")
        if norm == 0.0:
            raise ParameterError(self.NAME, "view_direction", "is the zero vector")
        self.m_view_direction = mi.Vector3f(*(c / norm for c in v))
        dr.make_opaque(self.m_view_direction)

    def _lobe_norm(self, p):
        if self.m_normalization == "exact":
            return lobes.blinn_phong_exact_norm(p)
        return super()._lobe_norm(p)

    def _view(self, si):
        if self.m_viewer == "infinite":
            return si.to_local(self.m_view_direction)
        return si.wi

    def _lobe(self, si, wo, p):
        h, ok = lobes.half_vector(self._view(si), wo)
        value = dr.select(ok, lobes.cos_pow(lobes.one_minus_cos_theta(h), p), 0.0)
        wo_dot_h = dr.dot(wo, h)
        jacobian = dr.select(ok & (wo_dot_h > 0), 0.25 / dr.select(wo_dot_h > 0, wo_dot_h, 1.0), 0.0)
        return value, lobes.cos_pow_density(value, p) * jacobian

    def _sample_lobe(self, si, sample2, p):
        h, _ = lobes.sample_cos_pow(sample2, p)
        return lobes.reflect_about(self._view(si), h)

    def traverse(self, callback):
        super().traverse(callback)
        if self.m_viewer == "infinite":
            callback.put("view_direction", self.m_view_direction, mi.ParamFlags.NonDifferentiable)

    def parameters_changed(self, keys):
        super().parameters_changed(keys)
        if self.m_viewer == "infinite":
            n = dr.norm(self.m_view_direction)
            if not scalar(n) > 0:  # NaN too
                raise ParameterError(self.NAME, "view_direction", "is the zero vector")
            # normalized in place: mi.traverse holds this very object, and writes
            # the next update into it
            unit, v = dr.normalize(self.m_view_direction), self.m_view_direction
            v.x, v.y, v.z = unit.x, unit.y, unit.z
            dr.make_opaque(v)
