"""What ``phong`` and ``blinnphong`` share: parameters, lobe bookkeeping and the
diffuse + glossy mixture. Each model supplies only its glossy lobe.

Not a plugin itself (the leading underscore keeps the registry from scanning it).

The mixture: with probability ``P_s`` the specular lobe is importance-sampled
(``_sample_lobe``), otherwise the cosine-weighted hemisphere; ``pdf`` returns
the mixture density ``(1 - P_s) cos_o / pi + P_s pdf_lobe`` and the sample
weight is ``eval / pdf``. ``P_s`` is the glossy share of the two lobes'
expected albedos at the shading point.

Absent lobes are decided once, at load time: a reflectance that is the
constant 0 removes its component, its flag and every line of its code from the
traced kernel.
"""

from __future__ import annotations

import drjit as dr
import mitsuba as mi
import numpy as np

from mi_local import lobes
from mi_local.descriptor import Param, Twin
from mi_local.params import float_at, is_constant_zero, max_of_sum, warn
from mi_local.plugin import BSDFPlugin

NORMALIZATIONS = ("energy", "classic")
INF_HINT = ("the p -> inf limit (a perfect mirror) is refused; "
            "use the built-in `conductor` with material='none' for a mirror")
SAMPLINGS = ("lobe", "cosine")
_DIFF = ("differentiable",)


def glossy_params(normalizations: tuple[str, ...], normalization_doc: str) -> tuple[Param, ...]:
    """The parameters of a diffuse + cos^p-lobe model (``normalization``'s choices its own)."""
    return (
        Param("diffuse_reflectance", "texture", 0.5, "k_d; the constant 0 removes the diffuse "
              "lobe (and its cost)", range=(0.0, None), flags=_DIFF, recheck=True, attr="m_kd"),
        Param("specular_reflectance", "texture", 0.2, "k_s; the constant 0 removes the glossy "
              "lobe (and its cost)", range=(0.0, None), flags=_DIFF, recheck=True, attr="m_ks"),
        # as roughplastic's and roughconductor's alpha: a lobe width
        Param("exponent", "float", 30.0, "p, the glossiness. Finite: p = inf (a mirror) is "
              "refused with a clear error; use ``conductor``. A number is an opaque ``mi.Float`` "
              "in ``traverse`` (Differentiable | Discontinuous, as roughplastic's alpha); a "
              "texture (as Mitsuba 0.6's phong: for example a one-channel ``bitmap`` with "
              "``raw=true``) gives p per surface point through ``eval_1`` (an RGB texture: its "
              "luminance), every texel checked at load time (>= 0, finite)", range=(0.0, None),
              flags=("differentiable", "discontinuous"), opaque=True, recheck=True,
              textured=True, inf_hint=INF_HINT),
        Param("normalization", "string", "energy", normalization_doc, choices=normalizations),
        Param("sampling", "string", "lobe", "``lobe``: importance-sample the cos^p lobe; "
              "``cosine``: cosine-weighted hemisphere only (to measure what lobe sampling buys)",
              choices=SAMPLINGS),
    )


class GlossyReflectionModel(BSDFPlugin):
    """Base of the diffuse + cos^p-lobe models. Subclasses define the lobe."""

    #: energy-normalization factor of the lobe: f_s = k_s * (p + A) / (B * pi) * lobe
    ENERGY_A = 2.0
    ENERGY_B = 2.0
    #: the ``normalization`` values a model accepts; all but "classic" conserve energy
    NORMALIZATIONS = NORMALIZATIONS
    #: the exponent of the half-vector lobe cos^q(theta_h) as wide (small angles, normal
    #: incidence) as this model's lobe of exponent p, per unit p: q = HALF_VECTOR_SCALE p
    HALF_VECTOR_SCALE = 1.0
    PARAMS = glossy_params(NORMALIZATIONS, "``energy`` or ``classic`` (see above)")
    SIDES = "one"
    #: with k_s = 0 the model is Lambert's, and its kernel is lambert's (a constant-zero lobe
    #: is traced away)
    TWIN = Twin("diffuse", {"diffuse_reflectance": "reflectance"},
                when={"specular_reflectance": 0.0})
    PURE_LOBE = {"diffuse_reflectance": 0.0, "specular_reflectance": 1.0,
                 "normalization": "energy"}

    @classmethod
    def half_vector_exponent(cls, p, eta=None):
        """q of the half-vector lobe cos^q(theta_h) equivalent to exponent ``p``
        (``eta``: unused by reflection models, accepted for a uniform interface)."""
        return cls.HALF_VECTOR_SCALE * np.asarray(p, dtype=float)

    @classmethod
    def walter_alpha(cls, p, eta=None):
        """This model's own Walter mapping: Beckmann alpha = sqrt(2 / (q + 2)) at
        q = :meth:`half_vector_exponent` (p)."""
        return lobes.walter_alpha(cls.half_vector_exponent(p, eta))

    def __init__(self, props: mi.Properties):
        super().__init__(props)  # k_d, k_s, the exponent (an opaque float or a texture), ...
        self.m_energy = self.m_normalization != "classic"

        self.m_has_diffuse = not is_constant_zero(self.m_kd)
        self.m_has_specular = not is_constant_zero(self.m_ks)
        if not (self.m_has_diffuse or self.m_has_specular):
            self.m_has_diffuse = True  # a black surface: keep the cheapest lobe

        components, index = [], 0
        self.m_diffuse_index = self.m_specular_index = -1
        if self.m_has_diffuse:
            components.append(mi.BSDFFlags.DiffuseReflection | mi.BSDFFlags.FrontSide)
            self.m_diffuse_index, index = index, index + 1
        if self.m_has_specular:
            components.append(mi.BSDFFlags.GlossyReflection | mi.BSDFFlags.FrontSide)
            self.m_specular_index = index
        self.m_components = components
        flags = components[0]
        for c in components[1:]:
            flags = flags | c
        self.m_flags = flags
        self._check_energy()

    # ----------------------------------------------------------------- checks

    def _check_energy(self) -> None:
        if not self.m_energy:
            return
        # summed at the same wavelength (channel) and uv; unknown where a texture
        # cannot be evaluated outside a render, and then not claimed
        present = [t for t, on in ((self.m_kd, self.m_has_diffuse), (self.m_ks, self.m_has_specular))
                   if on]
        found = max_of_sum(present)
        if found is not None and found[0] > 1.0:
            total, where = found
            warn(
                f"{self.NAME}: diffuse_reflectance + specular_reflectance = {total:.4g} > 1 "
                f"{where} under normalization='energy': the surface reflects more than it "
                "receives there (kept as given, not rescaled)"
            )

    def parameters_changed(self, keys):
        super().parameters_changed(keys)  # the declared re-checks
        self._check_energy()

    # ------------------------------------------------------- the lobe (model)

    def _lobe(self, si, wo, p):
        """(cos^p value of the lobe, pdf of ``_sample_lobe`` at wo) for the exponent p."""
        raise NotImplementedError

    def _sample_lobe(self, si, sample2, p):
        """A direction drawn from the lobe's own density."""
        raise NotImplementedError

    def _exponent(self, si, active=True):
        """p at the shading point (the opaque float itself where it is constant)."""
        return float_at(self.m_exponent, si, active)

    def _lobe_norm(self, p):
        """The factor in front of k_s * lobe: (p+A)/(B pi) [* cos_o below] or 1/pi."""
        if self.m_energy:
            return (p + self.ENERGY_A) / (self.ENERGY_B * dr.pi)
        return mi.Float(dr.inv_pi)

    def _specular_albedo(self, p):
        """Rough expected albedo of the lobe per unit k_s, for the mixture weight."""
        if self.m_energy:
            return mi.Float(1.0)
        return 2.0 / (p + 1.0)  # integral of cos^p / pi over the lobe

    # ------------------------------------------------------------ the mixture

    def _enabled(self, ctx):
        has_d = self.m_has_diffuse and ctx.is_enabled(
            mi.BSDFFlags.DiffuseReflection, self.m_diffuse_index
        )
        has_s = self.m_has_specular and ctx.is_enabled(
            mi.BSDFFlags.GlossyReflection, self.m_specular_index
        )
        return has_d, has_s

    def _specular_probability(self, si, active, has_d, has_s, p):
        if not has_d:
            return mi.Float(1.0)
        if not has_s:
            return mi.Float(0.0)
        wd = lobes.channel_mean(self.m_kd.eval(si, active))
        ws = lobes.channel_mean(self.m_ks.eval(si, active)) * self._specular_albedo(p)
        total = wd + ws
        return dr.select(total > 0, ws / dr.select(total > 0, total, 1.0), 0.5)

    def _eval_pdf_impl(self, si, wo, active, has_d, has_s):
        cos_i = mi.Frame3f.cos_theta(si.wi)
        cos_o = mi.Frame3f.cos_theta(wo)
        # non-finite directions give 0 (stability table: "NaN / inf direction at eval")
        active = (active & (cos_i > 0) & (cos_o > 0)
                  & lobes.finite_direction(si.wi) & lobes.finite_direction(wo))
        p = self._exponent(si, active) if has_s else None
        p_s = self._specular_probability(si, active, has_d, has_s, p)
        value = mi.Spectrum(0.0)
        pdf = mi.Float(0.0)
        cos_pdf = mi.warp.square_to_cosine_hemisphere_pdf(wo)
        if has_d:
            value += self.m_kd.eval(si, active) * (dr.inv_pi * cos_o)
            pdf += (1.0 - p_s) * cos_pdf
        if has_s:
            lobe, lobe_pdf = self._lobe(si, wo, p)
            factor = self._lobe_norm(p) * lobe
            if self.m_energy:
                factor = factor * cos_o
            value += self.m_ks.eval(si, active) * factor
            pdf += p_s * (cos_pdf if self.m_sampling == "cosine" else lobe_pdf)
        return dr.select(active, value, 0.0), dr.select(active, pdf, 0.0)

    # ------------------------------------------------------- Mitsuba methods

    def sample(self, ctx, si, sample1, sample2, active=True):
        bs = dr.zeros(mi.BSDFSample3f)
        has_d, has_s = self._enabled(ctx)
        if not (has_d or has_s):
            return bs, mi.Spectrum(0.0)
        active = active & (mi.Frame3f.cos_theta(si.wi) > 0) & lobes.finite_direction(si.wi)
        bs.eta = 1.0
        if not has_s:  # the diffuse lobe alone: weight = k_d, exactly as `diffuse`
            bs.wo = mi.warp.square_to_cosine_hemisphere(sample2)
            bs.pdf = mi.warp.square_to_cosine_hemisphere_pdf(bs.wo)
            bs.sampled_component = mi.UInt32(self.m_diffuse_index)
            bs.sampled_type = mi.UInt32(+mi.BSDFFlags.DiffuseReflection)
            value = self.m_kd.eval(si, active)
            return bs, dr.select(active & (bs.pdf > 0), value, 0.0)

        p = self._exponent(si, active)
        if self.m_sampling == "lobe":
            lobe_dir = self._sample_lobe(si, sample2, p)
            if has_d:
                choose_s = sample1 < self._specular_probability(si, active, has_d, has_s, p)
                wo = dr.select(choose_s, lobe_dir, mi.warp.square_to_cosine_hemisphere(sample2))
            else:
                choose_s, wo = mi.Bool(True), lobe_dir
        else:
            wo = mi.warp.square_to_cosine_hemisphere(sample2)
            choose_s = (sample1 < self._specular_probability(si, active, has_d, has_s, p)
                        if has_d else mi.Bool(True))
        value, pdf = self._eval_pdf_impl(si, wo, active, has_d, has_s)
        valid = active & (pdf > 0)
        bs.wo = wo
        bs.pdf = dr.select(valid, pdf, 0.0)
        if has_d:
            bs.sampled_component = dr.select(
                choose_s, mi.UInt32(self.m_specular_index), mi.UInt32(self.m_diffuse_index))
            bs.sampled_type = dr.select(
                choose_s, mi.UInt32(+mi.BSDFFlags.GlossyReflection),
                mi.UInt32(+mi.BSDFFlags.DiffuseReflection))
        else:
            bs.sampled_component = mi.UInt32(self.m_specular_index)
            bs.sampled_type = mi.UInt32(+mi.BSDFFlags.GlossyReflection)
        weight = value / dr.select(valid, pdf, 1.0)
        return bs, dr.select(valid, weight, 0.0)

    def eval(self, ctx, si, wo, active=True):
        has_d, has_s = self._enabled(ctx)
        if not (has_d or has_s):
            return mi.Spectrum(0.0)
        return self._eval_pdf_impl(si, wo, active, has_d, has_s)[0]

    def pdf(self, ctx, si, wo, active=True):
        has_d, has_s = self._enabled(ctx)
        if not (has_d or has_s):
            return mi.Float(0.0)
        return self._eval_pdf_impl(si, wo, active, has_d, has_s)[1]

    def eval_pdf(self, ctx, si, wo, active=True):
        has_d, has_s = self._enabled(ctx)
        if not (has_d or has_s):
            return mi.Spectrum(0.0), mi.Float(0.0)
        return self._eval_pdf_impl(si, wo, active, has_d, has_s)

    def eval_diffuse_reflectance(self, si, active=True):
        if not self.m_has_diffuse:
            return mi.Spectrum(0.0)
        return self.m_kd.eval(si, active)
