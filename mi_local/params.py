"""Reading and checking plugin parameters (``mi.Properties``) at load time.

Every check raises :class:`ParameterError` whose message names the plugin and
the parameter, so that a bad scene file is answered with one clear line.
Values that an experiment sweeps are stored as *opaque* ``mi.Float`` so that a
new value does not recompile the kernel.
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Sequence

import drjit as dr
import mitsuba as mi
import numpy as np


class ParameterError(ValueError):
    """A plugin parameter has a value the plugin refuses."""

    def __init__(self, plugin: str, name: str, message: str):
        self.plugin, self.name = plugin, name
        super().__init__(f"{plugin}: parameter '{name}' {message}")


class MiLocalWarning(UserWarning):
    """A legal but suspicious setting (for example k_d + k_s > 1)."""


def warn(message: str) -> None:
    warnings.warn(message, MiLocalWarning, stacklevel=3)


def check_float(
    plugin: str,
    name: str,
    value: float,
    *,
    minimum: float | None = None,
    strict: bool = False,
    maximum: float | None = None,
    allow_inf: bool = False,
) -> float:
    """Refuse NaN, inf (unless ``allow_inf``) and values outside [minimum, maximum]."""
    value = float(value)
    if math.isnan(value):
        raise ParameterError(plugin, name, "is NaN")
    if math.isinf(value) and not allow_inf:
        raise ParameterError(plugin, name, f"must be finite (got {value})")
    if minimum is not None and (value < minimum or (strict and value == minimum)):
        op = ">" if strict else ">="
        raise ParameterError(plugin, name, f"must be {op} {minimum} (got {value})")
    if maximum is not None and value > maximum:
        raise ParameterError(plugin, name, f"must be <= {maximum} (got {value})")
    return value


def get_float(props: mi.Properties, plugin: str, name: str, default: float, **checks) -> float:
    value = props.get(name, default)
    try:
        value = float(value)
    except (TypeError, ValueError):
        raise ParameterError(plugin, name, f"must be a number (got {value!r})") from None
    return check_float(plugin, name, value, **checks)


def get_choice(props: mi.Properties, plugin: str, name: str, default: str, choices: Sequence[str]) -> str:
    value = str(props.get(name, default))
    if value not in choices:
        raise ParameterError(
            plugin, name, f"must be one of {', '.join(repr(c) for c in choices)} (got {value!r})"
        )
    return value


def get_floats(props: mi.Properties, plugin: str, name: str, default: str, count: int) -> list[float]:
    """A list of ``count`` floats written "a, b, c" (or space separated)."""
    raw = str(props.get(name, default))
    parts = [p for p in raw.replace(",", " ").split() if p]
    try:
        values = [float(p) for p in parts]
    except ValueError:
        raise ParameterError(plugin, name, f"must be {count} numbers (got {raw!r})") from None
    if len(values) != count:
        raise ParameterError(plugin, name, f"must be {count} numbers (got {raw!r})")
    return values


def opaque(value: float) -> mi.Float:
    """A scalar ``mi.Float`` that the JIT treats as a variable, not a literal."""
    v = mi.Float(value)
    dr.make_opaque(v)
    return v


def scalar(value) -> float:
    """The Python float inside a one-element drjit array (or a float)."""
    if isinstance(value, (int, float)):
        return float(value)
    return float(dr.ravel(value)[0]) if dr.width(value) else float("nan")


def texture_range(texture: mi.Texture) -> tuple[float, float, bool]:
    """(min, max, spatially_varying) of a texture's values, for load-time checks.

    A uniform texture is evaluated (at a sweep of wavelengths in spectral
    variants, where its parameters are upsampling coefficients, not values); a
    bitmap reports its max (Mitsuba exposes no min, so 0 is assumed).
    """
    if texture.is_spatially_varying():
        return 0.0, float(texture.max()), True
    values = []
    if mi.is_spectral:
        lo, hi = mi.MI_CIE_MIN, mi.MI_CIE_MAX
        grid = np.linspace(lo, hi, 16 * 4).reshape(16, 4)
        for wavelengths in grid:
            si = dr.zeros(mi.SurfaceInteraction3f)
            si.wavelengths = type(si.wavelengths)(*(float(w) for w in wavelengths))
            values.append(np.ravel(np.array(texture.eval(si))))
    else:
        values.append(np.ravel(np.array(texture.eval(dr.zeros(mi.SurfaceInteraction3f)))))
    flat = np.concatenate(values).astype(np.float64)
    return float(flat.min()), float(flat.max()), False


def is_constant_zero(texture: mi.Texture) -> bool:
    """True for a uniform texture whose value is exactly 0 (the lobe is absent)."""
    if texture.is_spatially_varying():
        return False
    lo, hi, _ = texture_range(texture)
    return lo == 0.0 and hi == 0.0


def check_texture(plugin: str, name: str, texture: mi.Texture, *, maximum: float | None = None) -> None:
    lo, hi, _ = texture_range(texture)
    if math.isnan(lo) or math.isnan(hi):
        raise ParameterError(plugin, name, "contains NaN")
    if math.isinf(lo) or math.isinf(hi):
        raise ParameterError(plugin, name, "must be finite")
    if lo < 0:
        raise ParameterError(plugin, name, f"must be non-negative (got {lo})")
    if maximum is not None and hi > maximum:
        raise ParameterError(plugin, name, f"must be <= {maximum} (got {hi})")
