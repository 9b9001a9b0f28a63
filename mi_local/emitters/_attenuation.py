"""What ``d3dpoint`` and ``d3dspot`` share: the Direct3D distance attenuation with
its range, the Direct3D 9 spot factor, and the parsing and checking of their
parameters. Each formula is written once, here.

Not a plugin itself (the leading underscore keeps the registry from scanning it).

* **Attenuation** (lecture sheet): ``Atten = 1 / (k0 + k1 d + k2 d^2)`` with ``d``
  the distance from the light to the point, and ``Atten = 0`` beyond ``range``
  (``d > range``; a point exactly at ``range`` is still lit). ``k = (0, 0, 1)``
  is the physical inverse-square law; the ``d^2`` term uses the squared
  distance itself, so that with the defaults the value is bit for bit
  ``1 / |p - x|^2``, as in the built-in ``point``.
* **Spot factor** (Direct3D 9): with ``rho`` the cosine of the angle between the
  spot axis and the direction from the light to the point,
  ``Spot = 1`` if ``rho > cos(theta/2)``, ``0`` if ``rho <= cos(phi/2)``, otherwise
  ``((rho - cos(phi/2)) / (cos(theta/2) - cos(phi/2)))^falloff``.
  Inside the outer cone the base is in (0, 1], so the power is well defined;
  ``falloff = 0`` gives exactly 1 there (never the ``0^0`` of ``dr.power``), and
  ``theta == phi`` (an empty transition band) gives a hard edge without
  dividing by zero.

Both functions are branch-free drjit code that works in every variant.
"""

from __future__ import annotations

import math

import drjit as dr
import mitsuba as mi

from mi_local.params import ParameterError, check_float, get_float, get_floats, opaque, scalar
from mi_local.plugin import EmitterPlugin

DEFAULT_ATTENUATION = "0, 0, 1"

#: the largest finite float32: a light's value is clamped to it, never inf
FLOAT_MAX = 3.4028234663852886e38
#: the smallest normal float32: a squared distance below it counts as distance 0
FLOAT_MIN = 1.1754943508222875e-38


# --------------------------------------------------------------------------
# The formulas
# --------------------------------------------------------------------------


def attenuation(dist2, k, light_range):
    """1 / (k0 + k1 d + k2 d^2) for the squared distance ``dist2``; 0 beyond the range.

    ``k`` is a 3-vector (k0, k1, k2) and ``light_range`` a float (``inf``: no range).
    The denominator is > 0 for every d > 0 because the coefficients are >= 0 and
    not all zero; d = 0 with k0 = 0 (and any overflow) gives the largest finite
    float, not inf. The lights give 0 at d = 0 anyway (see :func:`to_light`).
    """
    d = dr.sqrt(dist2)
    denom = dr.fma(k[2], dist2, dr.fma(k[1], d, k[0]))
    # 1/0 and overflow are clamped: inf would turn into NaN at the first "* 0"
    # (stability table: "light at distance 0", "attenuation k2=1e-30 only")
    return dr.select(d <= light_range, dr.minimum(dr.rcp(denom), FLOAT_MAX), 0.0)


def to_light(d):
    """(unit direction, distance, squared distance, valid) of the vector ``d`` toward a light.

    At distance 0 (or a squared distance that under- or overflows float32) the
    direction is undefined: ``valid`` is False and the direction is +z, a unit
    vector, so that nothing downstream sees NaN (stability table: "light at
    distance 0 from the point").
    """
    d = mi.Vector3f(d)
    dist2 = dr.squared_norm(d)
    valid = (dist2 >= FLOAT_MIN) & dr.isfinite(dist2)
    safe2 = dr.select(valid, dist2, 1.0)
    unit = dr.select(valid, d * dr.rsqrt(safe2), mi.Vector3f(0, 0, 1))
    return unit, dr.select(valid, dr.sqrt(safe2), 0.0), safe2, valid


def finite_value(value, valid):
    """``value`` where ``valid``, else 0; clamped to the largest finite float."""
    return dr.select(valid, dr.minimum(value, FLOAT_MAX), 0.0)


def spot_factor(rho, cos_inner, cos_outer, falloff):
    """The Direct3D 9 spot factor for ``rho`` (cosine to the axis).

    ``cos_inner = cos(theta/2)``, ``cos_outer = cos(phi/2)`` (``cos_inner >= cos_outer``),
    ``falloff >= 0``.
    """
    band = cos_inner - cos_outer
    inside = rho > cos_inner
    outside = rho <= cos_outer
    base = dr.clip((rho - cos_outer) / dr.select(band > 0, band, 1.0), 0.0, 1.0)
    # base > 0 wherever it is used (rho > cos_outer), so log2(base) is finite
    between = dr.select(falloff == 0, 1.0, dr.power(dr.maximum(base, 1.1754944e-38), falloff))
    between = dr.select(base == 1.0, 1.0, between)
    return dr.select(inside, 1.0, dr.select(outside, 0.0, between))


def cone_cosines(theta_deg: float, phi_deg: float) -> tuple[float, float]:
    """(cos(theta/2), cos(phi/2)) for full cone angles in degrees, in double precision.

    The plugins store exactly these values (rounded once to float32), so a test
    that feeds ``rho = float32(cos(theta/2))`` hits the cone edge exactly.
    """
    return math.cos(math.radians(theta_deg) / 2.0), math.cos(math.radians(phi_deg) / 2.0)


# --------------------------------------------------------------------------
# Parameters
# --------------------------------------------------------------------------


def check_attenuation(plugin: str, k) -> list[float]:
    k = [check_float(plugin, "attenuation", v, minimum=0.0) for v in k]
    if len(k) != 3:
        raise ParameterError(plugin, "attenuation", f"must be 3 numbers k0, k1, k2 (got {k})")
    if all(v == 0.0 for v in k):
        raise ParameterError(
            plugin, "attenuation", "must have at least one coefficient > 0 (got 0, 0, 0)"
        )
    return k


def check_range(plugin: str, value: float) -> float:
    return check_float(plugin, "range", value, minimum=0.0, strict=True, allow_inf=True)


class D3DLight(EmitterPlugin):
    """Base of the two Direct3D lights: ``attenuation`` and ``range`` (opaque and
    traversable) and the methods every delta-position light answers alike.

    Subclasses set ``m_intensity`` and ``m_position_scalar``.
    """

    def _init_attenuation(self, props: mi.Properties) -> None:
        name = self.NAME
        k = check_attenuation(name, get_floats(props, name, "attenuation", DEFAULT_ATTENUATION, 3))
        light_range = check_range(name, get_float(props, name, "range", math.inf, allow_inf=True))
        self.m_attenuation = mi.Vector3f(*k)
        self.m_range = opaque(light_range)
        dr.make_opaque(self.m_attenuation)

    def _traverse_attenuation(self, callback) -> None:
        callback.put("attenuation", self.m_attenuation, mi.ParamFlags.NonDifferentiable)
        callback.put("range", self.m_range, mi.ParamFlags.NonDifferentiable)

    def _attenuation_changed(self) -> None:
        check_attenuation(self.NAME, [scalar(c) for c in self.m_attenuation])
        check_range(self.NAME, scalar(self.m_range))
        dr.make_opaque(self.m_attenuation, self.m_range)

    def _attenuation(self, dist2):
        return attenuation(dist2, self.m_attenuation, self.m_range)

    def _attenuation_string(self) -> str:
        k = ", ".join(f"{scalar(c):g}" for c in self.m_attenuation)
        return f"attenuation=({k}), range={scalar(self.m_range):g}"

    # A delta-position light: no density over directions or positions, no
    # emission on a surface hit, and a point-sized bounding box.

    def pdf_direction(self, it, ds, active=True):
        return mi.Float(0.0)

    def pdf_position(self, ps, active=True):
        return dr.select(active, mi.Float(1.0), 0.0)

    def sample_wavelengths(self, si, sample, active=True):
        return sample_wavelengths(self.m_intensity, si, sample, active)

    def eval(self, si, active=True):
        return mi.Spectrum(0.0)

    def bbox(self):
        return mi.ScalarBoundingBox3f(mi.ScalarPoint3f(*self.m_position_scalar))


# --------------------------------------------------------------------------
# Spectral helpers shared by the lights
# --------------------------------------------------------------------------


def sample_shifted(sample):
    """Mitsuba's ``math::sample_shifted``: one stratified sample per wavelength."""
    wavelength_type = type(dr.zeros(mi.SurfaceInteraction3f).wavelengths)
    n = dr.size_v(wavelength_type)
    values = []
    for i in range(n):
        v = sample + i / n
        values.append(dr.select(v > 1.0, v - 1.0, v))
    return wavelength_type(*values) if n else wavelength_type()


def sample_wavelengths(intensity: mi.Texture, si, sample, active=True):
    """Wavelengths drawn from the light's intensity spectrum, as Mitsuba's lights do."""
    if not mi.is_spectral:
        return mi.Color0f(), intensity.eval(si, active)
    return intensity.sample_spectrum(si, sample_shifted(sample), active)


def eval_intensity(intensity: mi.Texture, it, active=True):
    """The intensity spectrum at the wavelengths of the interaction ``it``."""
    si = dr.zeros(mi.SurfaceInteraction3f)
    si.wavelengths = it.wavelengths
    si.time = it.time
    return intensity.eval(si, active)
