"""The formulas of the Direct3D lights: the distance attenuation with its range
and the Direct3D 9 spot factor, each written once, here. The light base that
``d3dpoint`` and ``d3dspot`` share (parameters, delta-light methods) is
:mod:`mi_local.emitters._d3dlight`.

Core shared math (like :mod:`mi_local.lobes`): the emitters use it, and so does the
stability table, which checks the plugins against these formulas.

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

from mi_local import lobes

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
    return dr.select(d <= light_range, dr.minimum(dr.rcp(denom), lobes.float_max()), 0.0)


def to_light(d):
    """(unit direction, distance, squared distance, valid) of the vector ``d`` toward a light.

    At distance 0 (or a squared distance that under- or overflows float32) the
    direction is undefined: ``valid`` is False and the direction is +z, a unit
    vector, so that nothing downstream sees NaN (stability table: "light at
    distance 0 from the point").
    """
    d = mi.Vector3f(d)
    dist2 = dr.squared_norm(d)
    valid = (dist2 >= lobes.float_min_normal()) & dr.isfinite(dist2)
    safe2 = dr.select(valid, dist2, 1.0)
    unit = dr.select(valid, d * dr.rsqrt(safe2), mi.Vector3f(0, 0, 1))
    return unit, dr.select(valid, dr.sqrt(safe2), 0.0), safe2, valid


def finite_value(value, valid):
    """``value`` where ``valid``, else 0; clamped to the largest finite float."""
    return dr.select(valid, dr.minimum(value, lobes.float_max()), 0.0)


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
    powered = dr.power(dr.maximum(base, lobes.float_min_normal()), falloff)
    between = dr.select(falloff == 0, 1.0, powered)
    between = dr.select(base == 1.0, 1.0, between)
    return dr.select(inside, 1.0, dr.select(outside, 0.0, between))


def cone_cosines(theta_deg: float, phi_deg: float) -> tuple[float, float]:
    """(cos(theta/2), cos(phi/2)) for full cone angles in degrees, in double precision.

    The plugins store exactly these values (rounded once to float32), so a test
    that feeds ``rho = float32(cos(theta/2))`` hits the cone edge exactly.
    """
    return math.cos(math.radians(theta_deg) / 2.0), math.cos(math.radians(phi_deg) / 2.0)
