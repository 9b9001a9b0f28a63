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


# --------------------------------------------------------------------------
# Texture values at load time
# --------------------------------------------------------------------------
#
# A load-time check may only call what every texture implements: ``eval``,
# ``is_spatially_varying``, ``class_name`` and ``traverse`` (``max()`` and
# ``mean()`` raise "not implemented" for checkerboard, mesh_attribute and
# Python textures, and for bitmap in Mitsuba 3.9). So a texture is *evaluated*,
# on one set of (uv, wavelength) points shared by all textures of a check (so
# that k_d + k_s is summed where both are taken), and only where its value
# depends on nothing but uv and wavelength. Everything else (mesh_attribute and
# volume read the shape or the position; a Python texture may read anything)
# is not checked at all: a check never reports a bound it did not establish.

#: wavelengths (nm) of a spectral check: Mitsuba's sampled range at steps under 1 nm
#: (a multiple of 4, the wavelengths a spectral ``SurfaceInteraction3f`` carries)
WAVELENGTH_COUNT = 472
#: uv grid (cell centres over [0, 1]^2) at which every uv-texture is evaluated
UV_GRID = 16
#: bitmap texel centres per axis that are evaluated (all of them up to this size;
#: a scalar variant evaluates one point per call: 0.12 s for 64 x 64 in scalar_rgb)
TEXEL_LIMIT = 64
#: the same in scalar spectral variants, where every point costs WAVELENGTH_COUNT / 4 calls
SCALAR_SPECTRAL_UV_GRID, SCALAR_SPECTRAL_TEXEL_LIMIT = 8, 16

#: built-in spectra: uniform over the surface, evaluable at a zeroed interaction
_UNIFORM_CLASSES = frozenset({
    "UniformSpectrum", "SRGBReflectanceSpectrum", "RegularSpectrum", "IrregularSpectrum",
    "BlackBodySpectrum", "D65Spectrum", "RawConstantTexture",
})
#: spectra whose eval() Mitsuba implements in spectral variants only (RGB ones raise)
_SPECTRAL_ONLY_CLASSES = frozenset({"RegularSpectrum", "IrregularSpectrum", "BlackBodySpectrum"})


def _is_builtin(texture: mi.Texture) -> bool:
    """A C++ texture (a Python subclass of mi.Texture has a type of its own)."""
    return type(texture) is mi.Texture


def _children(obj: mi.Object) -> list[mi.Object]:
    """The objects ``obj`` traverses directly (checkerboard's color0 and color1, ...)."""

    class Children(mi.TraversalCallback):
        def __init__(self):
            mi.TraversalCallback.__init__(self)
            self.found: list[mi.Object] = []

        def put(self, name, value, flags, cpptype=None):
            if isinstance(value, mi.Object):
                self.found.append(value)

    callback = Children()
    obj.traverse(callback)
    return callback.found


def _kind(texture: mi.Texture) -> str:
    """'uniform' (a spectrum), 'uv' (a function of uv and wavelength), 'unknown'
    (not evaluable outside a render) or 'unsupported' (this variant cannot evaluate it)."""
    if not _is_builtin(texture):
        return "unknown"
    name = texture.class_name()
    if _unsupported_here(texture):
        return "unsupported"
    if name in _UNIFORM_CLASSES:
        return "uniform"
    if name.startswith("BitmapTexture") or name == "Checkerboard":
        nested = {_kind(c) for c in _children(texture) if isinstance(c, mi.Texture)}
        for worst in ("unsupported", "unknown"):
            if worst in nested:
                return worst
        return "uv"
    return "unknown"


def _unsupported_here(texture: mi.Texture) -> str | None:
    """Why the active variant cannot ``eval`` this (built-in) texture, or None."""
    name = texture.class_name()
    if name in _SPECTRAL_ONLY_CLASSES and not mi.is_spectral:
        return (f"is a {name}, which Mitsuba evaluates in spectral variants only (not in "
                f"{mi.variant()}): give an <rgb> or a float, or use a spectral variant")
    # Mitsuba prints the flag in to_string() only; its eval() raises on a spectrum query
    if name.startswith("BitmapTexture") and mi.is_spectral and "raw = 1" in str(texture):
        return (f"is a bitmap with raw=true, which {mi.variant()} cannot evaluate as a "
                "spectrum: leave raw at false")
    return None


def _unsupported(texture: mi.Texture) -> str | None:
    """Why the active variant cannot evaluate ``texture`` or one inside it, or None."""
    if not _is_builtin(texture):
        return None
    if reason := _unsupported_here(texture):
        return reason
    for child in _children(texture):
        if isinstance(child, mi.Texture) and (reason := _unsupported(child)):
            return reason
    return None


def check_supported(plugin: str, name: str, texture: mi.Texture) -> None:
    """Refuse a texture that the active variant cannot evaluate (it would fail in
    the first kernel): a ``regular``, ``irregular`` or ``blackbody`` spectrum in an
    RGB or mono variant, where Mitsuba implements no ``eval``, or a raw bitmap in
    a spectral one."""
    reason = _unsupported(texture)
    if reason is not None:
        raise ParameterError(plugin, name, reason)


def varies_over_surface(texture: mi.Texture) -> bool:
    """True where the value depends on the surface point: spatially varying
    textures and mesh attributes (whose ``is_spatially_varying()`` is False)."""
    if texture.is_spatially_varying():
        return True
    return _is_builtin(texture) and texture.class_name() == "MeshAttribute"


def _centres(n: int, limit: int) -> np.ndarray:
    """Texel centres in [0, 1] of an axis of n texels (at most ``limit``, spread evenly)."""
    index = np.arange(n) if n <= limit else np.floor(np.linspace(0, n - 1, limit))
    return (index + 0.5) / n


def _to_surface_uv(points: np.ndarray, to_uv) -> np.ndarray:
    """Surface uvs that a texture's ``to_uv`` maps onto ``points`` (its own uv space)."""
    m = np.array(to_uv.matrix, dtype=np.float64)
    if not np.isfinite(m).all() or abs(np.linalg.det(m)) < 1e-12:
        return np.zeros((0, 2))
    h = np.column_stack([points, np.ones(len(points))]) @ np.linalg.inv(m).T
    return h[:, :2] / h[:, 2:3]


def _uv_points(texture: mi.Texture, texel_limit: int) -> list[np.ndarray]:
    """Points where a uv-texture (and the textures inside it) takes each of its values."""
    name = texture.class_name()
    own = None
    if name.startswith("BitmapTexture"):
        height, width = mi.traverse(texture)["data"].shape[:2]
        u, v = np.meshgrid(_centres(width, texel_limit), _centres(height, texel_limit))
        own = np.column_stack([u.ravel(), v.ravel()])
    elif name == "Checkerboard":  # one point in each quarter of a period
        own = np.array([[0.25, 0.25], [0.75, 0.25], [0.25, 0.75], [0.75, 0.75]])
    points = [] if own is None else [_to_surface_uv(own, mi.traverse(texture)["to_uv"])]
    for child in _children(texture):
        if isinstance(child, mi.Texture) and child.is_spatially_varying():
            points += _uv_points(child, texel_limit)
    return points


def _wavelengths() -> np.ndarray:
    return np.linspace(float(mi.MI_CIE_MIN), float(mi.MI_CIE_MAX), WAVELENGTH_COUNT)


def _evaluate(texture: mi.Texture, uv: np.ndarray) -> np.ndarray:
    """Values (points, channels): channels are the wavelengths in spectral variants."""
    with dr.suspend_grad():  # a check, not part of any differentiated computation
        return _evaluate_at(texture, uv)


def _evaluate_at(texture: mi.Texture, uv: np.ndarray) -> np.ndarray:
    groups = WAVELENGTH_COUNT // 4 if mi.is_spectral else 1
    lam = _wavelengths().reshape(groups, 4) if mi.is_spectral else None
    if not dr.is_jit_v(mi.Float):  # scalar: one interaction per call
        rows = []
        for u, v in uv:
            row = []
            for g in range(groups):
                si = dr.zeros(mi.SurfaceInteraction3f)
                si.uv = mi.Point2f(float(u), float(v))
                if lam is not None:
                    si.wavelengths = type(si.wavelengths)(*(float(w) for w in lam[g]))
                row.append(np.ravel(np.asarray(texture.eval(si), dtype=np.float64)))
            rows.append(np.concatenate(row))
        return np.array(rows)
    n = len(uv)
    si = dr.zeros(mi.SurfaceInteraction3f, n * groups)
    si.uv = mi.Point2f(*(mi.Float(np.repeat(uv[:, k], groups).astype(np.float32)) for k in (0, 1)))
    if lam is not None:
        lanes = np.tile(lam, (n, 1)).astype(np.float32)
        si.wavelengths = type(si.wavelengths)(*(mi.Float(lanes[:, k]) for k in range(4)))
    out = np.asarray(texture.eval(si), dtype=np.float64)
    out = out.reshape(out.shape[0] if out.ndim > 1 else 1, -1)
    out = np.broadcast_to(out, (out.shape[0], n * groups))  # a literal result has width 1
    return out.reshape(-1, n, groups).transpose(1, 2, 0).reshape(n, -1)


class TextureSamples:
    """Values of several textures on one set of points (uv, channel).

    ``values[i]`` has shape (points, channels), or (1, channels) for a texture
    uniform over the surface, or is None where the texture cannot be evaluated
    outside a render.
    """

    def __init__(self, textures: Sequence[mi.Texture]):
        kinds = [_kind(t) for t in textures]
        grid, limit = UV_GRID, TEXEL_LIMIT
        if mi.is_spectral and not dr.is_jit_v(mi.Float):
            grid, limit = SCALAR_SPECTRAL_UV_GRID, SCALAR_SPECTRAL_TEXEL_LIMIT
        points = []
        if "uv" in kinds:
            c = (np.arange(grid) + 0.5) / grid
            u, v = np.meshgrid(c, c)
            points.append(np.column_stack([u.ravel(), v.ravel()]))
            for t, k in zip(textures, kinds):
                if k == "uv":
                    points += _uv_points(t, limit)
        self.uv = np.concatenate(points) if points else np.full((1, 2), 0.5)
        centre = np.full((1, 2), 0.5)
        self.values: list[np.ndarray | None] = [
            None if k in ("unknown", "unsupported")
            else _evaluate(t, self.uv if k == "uv" else centre)
            for t, k in zip(textures, kinds)
        ]

    def where(self, point: int, channel: int, spatial: bool) -> str:
        """The place of sample (point, channel), in words."""
        if mi.is_spectral:
            at = f"at {_wavelengths()[channel]:.0f} nm"
        elif mi.is_rgb:
            at = f"in the {'RGB'[channel % 3]} channel"
        else:
            at = ""
        if spatial:
            u, v = self.uv[point]
            at += f" at uv ({u:.3g}, {v:.3g})"
        return at.strip()


def texture_range(texture: mi.Texture) -> tuple[float, float] | None:
    """(min, max) of a texture's values at the sampled points, or None where it
    cannot be evaluated at load time (then nothing about its range is known).

    A uniform spectrum is evaluated at ``WAVELENGTH_COUNT`` wavelengths (in
    spectral variants its parameters are upsampling coefficients, not values);
    a bitmap at its texel centres, a checkerboard in each quarter of its period,
    both also on a uv grid. NaN anywhere makes both NaN.
    """
    values = TextureSamples([texture]).values[0]
    if values is None:
        return None
    if np.isnan(values).any():
        return math.nan, math.nan
    return float(values.min()), float(values.max())


def is_constant_zero(texture: mi.Texture) -> bool:
    """True only for a built-in spectrum that is exactly 0 (the lobe is absent).

    Anything else keeps its lobe: a surface texture, a mesh attribute, a Python
    texture (whatever its values at the sampled points).
    """
    if _kind(texture) != "uniform":
        return False
    values = TextureSamples([texture]).values[0]
    if not (values == 0).all():
        return False
    if texture.class_name() in ("RegularSpectrum", "IrregularSpectrum"):
        # knots between the sampled wavelengths count too
        return bool((np.asarray(mi.traverse(texture)["values"]) == 0).all())
    return True


def max_of_sum(textures: Sequence[mi.Texture]) -> tuple[float, str] | None:
    """The largest sum of the textures' values at one point and one wavelength
    (colour channel), and where it is, or None if a texture cannot be evaluated."""
    samples = TextureSamples(textures)
    if not textures or any(v is None for v in samples.values):
        return None
    total = sum(samples.values)
    if np.isnan(total).all():
        return None
    point, channel = np.unravel_index(np.nanargmax(total), total.shape)
    spatial = total.shape[0] > 1
    return float(total[point, channel]), samples.where(point, channel, spatial)


def check_texture(plugin: str, name: str, texture: mi.Texture, *, maximum: float | None = None) -> None:
    """Refuse NaN, inf, negative values and values above ``maximum`` where they
    are found; a texture that cannot be evaluated at load time is not checked."""
    check_supported(plugin, name, texture)
    samples = TextureSamples([texture])
    values = samples.values[0]
    if values is None:
        return
    spatial = values.shape[0] > 1

    def where(mask: np.ndarray) -> str:
        point, channel = np.unravel_index(np.argmax(mask), mask.shape)
        place = samples.where(point, channel, spatial)
        return f" {place}" if place else ""

    if np.isnan(values).any():
        raise ParameterError(plugin, name, "contains NaN" + where(np.isnan(values)))
    if np.isinf(values).any():
        raise ParameterError(plugin, name, "must be finite" + where(np.isinf(values)))
    lo, hi = float(values.min()), float(values.max())
    if lo < 0:
        raise ParameterError(plugin, name, f"must be non-negative (got {lo:g}{where(values == lo)})")
    if maximum is not None and hi > maximum:
        raise ParameterError(plugin, name, f"must be <= {maximum} (got {hi:g}{where(values == hi)})")


# --------------------------------------------------------------------------
# A float that may be a texture (the glossiness exponent)
# --------------------------------------------------------------------------


def check_texel_values(plugin: str, name: str, texture: mi.Texture, inf_hint: str) -> None:
    """Refuse NaN, inf and negative texels of a float given as a texture, named with
    their uv; read as the plugins read them (``eval_1``: so a raw bitmap is fine in
    spectral variants too, where it has no spectrum). ``inf_hint`` completes the
    refusal of inf (which plugin to use instead)."""
    kind = _kind(texture) if _is_builtin(texture) and not _raw_bitmap(texture) else (
        "uv" if _raw_bitmap(texture) else "unknown")
    if kind in ("unknown", "unsupported"):  # not evaluable here: not checked (as check_texture)
        return
    uv = np.full((1, 2), 0.5)
    if kind == "uv":
        c = (np.arange(UV_GRID) + 0.5) / UV_GRID
        u, v = np.meshgrid(c, c)
        uv = np.concatenate([np.column_stack([u.ravel(), v.ravel()]),
                             *_uv_points(texture, TEXEL_LIMIT)])
    with dr.suspend_grad():
        values = _evaluate_1(texture, uv)
    bad = None
    if np.isnan(values).any():
        bad, what = np.isnan(values), "contains NaN"
    elif np.isinf(values).any():
        bad, what = np.isinf(values), f"must be finite ({inf_hint})"
    elif (values < 0).any():
        bad, what = values < 0, f"must be non-negative (got {values.min():g})"
    if bad is not None:
        u, v = uv[int(np.argmax(bad))]
        raise ParameterError(plugin, name, f"{what} at uv ({u:.3g}, {v:.3g})")


def _raw_bitmap(texture: mi.Texture) -> bool:
    return (_is_builtin(texture) and texture.class_name().startswith("BitmapTexture")
            and "raw = 1" in str(texture))


def _evaluate_1(texture: mi.Texture, uv: np.ndarray) -> np.ndarray:
    """``eval_1`` at the surface uvs (one value per point)."""
    if not dr.is_jit_v(mi.Float):
        out = []
        for u, v in uv:
            si = dr.zeros(mi.SurfaceInteraction3f)
            si.uv = mi.Point2f(float(u), float(v))
            out.append(float(texture.eval_1(si)))
        return np.array(out)
    si = dr.zeros(mi.SurfaceInteraction3f, len(uv))
    si.uv = mi.Point2f(mi.Float(uv[:, 0].astype(np.float32)), mi.Float(uv[:, 1].astype(np.float32)))
    out = np.asarray(texture.eval_1(si), dtype=np.float64).ravel()
    return np.broadcast_to(out, (len(uv),)) if out.size == 1 else out


def float_at(value, si, active=True):
    """A float parameter at the shading point: the opaque float itself, or a
    texture's scalar value (``eval_1``; an RGB texture gives its luminance)."""
    if isinstance(value, mi.Texture):
        return value.eval_1(si, active)
    return value
