"""MTL texture statements as Mitsuba ``bitmap`` textures.

* ``-s u v`` and ``-o u v`` become the bitmap's ``to_uv`` (MTL scales, then
  offsets, in its v-up space; the meshes' v is flipped as Mitsuba's ``obj``
  loader does, so the v offset becomes 1 - s_v - o_v);
* ``-clamp on`` becomes ``wrap_mode="clamp"``;
* ``-bm`` is the caller's (``bumpmap``'s ``scale``);
* every other option (``-t``, ``-mm``, ``-blendu``, ``-blendv``, ``-boost``,
  ``-cc``, ``-texres``, ``-type``, a 3rd component of ``-s``/``-o``) is listed in
  ``unmapped``.

Every texture file is opened once (:func:`open_image`): one that Mitsuba cannot
read (a Git LFS pointer saved as ``.png``, a ``.dds``) is a ``FILE:LINE``
warning and the constant is used, whether or not it would be baked.

A texture that the material multiplies by a constant (``Kd 0.5`` with
``map_Kd``), a scalar texture (``map_Ns``, ``map_d``, ``map_Pr``, bump: one
channel, ``-imfchan`` r, g or b, m the alpha (matte), else the luminance;
``map_d`` reads the alpha channel where the image has one, as Blender's
importer does, and warns where it falls back to the luminance), or one turned
into another quantity (``map_Ns`` into a roughness) is *baked*: computed from
the raw values (colour maps decoded from sRGB) and written as a float EXR into
the output's ``textures/``. Other textures are referenced as they are and
copied by the writer.
"""

from __future__ import annotations

import hashlib
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from mi_local.convert.mtl import TextureRef
from mi_local.io import atomic_path
from mi_local.study.scenes import Transform

READABLE = {".png", ".jpg", ".jpeg", ".exr", ".hdr", ".rgbe", ".pfm", ".ppm", ".bmp", ".tga"}
SUPPORTED_OPTIONS = {"-s", "-o", "-clamp", "-bm", "-imfchan"}


def to_uv(options: dict) -> Transform | None:
    """The bitmap's ``to_uv`` for MTL's ``-s`` and ``-o`` (v and w default to 1 and 0)."""
    s = [float(x) for x in options.get("-s", ())]
    o = [float(x) for x in options.get("-o", ())]
    su, sv = (s + [1.0, 1.0])[0], (s[1:] + [1.0])[0]
    ou, ov = (o + [0.0, 0.0])[0], (o[1:] + [0.0])[0]
    if (su, sv, ou, ov) == (1.0, 1.0, 0.0, 0.0) or not np.isfinite([su, sv, ou, ov]).all():
        return None  # the identity (a NaN or inf scale or offset too: nothing to place)
    return Transform([("scale", (su, sv, 1.0)), ("translate", (ou, 1.0 - sv - ov, 0.0))])


#: -imfchan's channels (the spec's r, g, b, m: matte, l: luminance, z: depth)
CHANNELS = ("r", "g", "b", "m", "l", "z")
LUMINANCE = np.array([0.2126, 0.7152, 0.0722])


@dataclass(frozen=True)
class Image:
    """What opening a texture file once tells (its pixels are not kept: a scene's
    textures would not fit in memory as floats), or why it cannot be read."""

    error: str | None = None
    srgb: bool = False  # its colours are sRGB-encoded (8-bit images)
    normal_map: bool = False  # it looks like a tangent-space normal map


def looks_like_normal_map(rgb: np.ndarray) -> bool:
    """A tangent-space normal map (raw values): mean RGB near (0.5, 0.5, 1) and blue
    (z >= 0) nowhere much below 0.5; a grey height map fails (its r = g = b)."""
    mean = rgb.reshape(-1, 3).mean(axis=0)
    return bool(abs(mean[0] - 0.5) < 0.15 and abs(mean[1] - 0.5) < 0.15 and mean[2] > 0.7
                and np.percentile(rgb[..., 2], 1) >= 0.4)


def pixels(path: Path) -> tuple[np.ndarray, np.ndarray | None, bool]:
    """(raw RGB, alpha or None, whether the colours are sRGB-encoded) of an image that
    ``mi.Bitmap`` reads; raises what it raises."""
    import mitsuba as mi

    bmp = mi.Bitmap(str(path))
    srgb = bool(bmp.srgb_gamma())
    bmp.set_srgb_gamma(False)  # raw values: scalar maps hold values, not colours
    has_alpha = bmp.has_alpha()
    fmt = mi.Bitmap.PixelFormat.RGBA if has_alpha else mi.Bitmap.PixelFormat.RGB
    img = np.array(bmp.convert(fmt, mi.Struct.Type.Float32, False), dtype=np.float32)
    if img.ndim == 2:
        img = img[..., None]
    if img.shape[-1] == 1:
        img = np.repeat(img, 3, axis=-1)
    return img[..., :3], (img[..., 3] if has_alpha else None), srgb


def open_image(path: Path) -> Image:
    """``path`` through ``mi.Bitmap``, its message (one line) when it cannot be read."""
    if path.suffix.lower() not in READABLE:
        return Image(error=f"Mitsuba's bitmap cannot read {path.suffix!r} files")
    try:
        rgb, _, srgb = pixels(path)
    except Exception as exc:  # noqa: BLE001 - any unreadable file (a Git LFS pointer, ...)
        lines = str(exc).strip().splitlines() or [type(exc).__name__]
        return Image(error=lines[-1][:160])
    return Image(None, srgb, looks_like_normal_map(rgb))


class Baker:
    """Makes texture specs; bakes into ``folder`` (the output's ``textures/``). Every
    texture is opened once (``images``); a problem is warned once per statement."""

    def __init__(self, folder: Path, warn=None):
        self.folder = folder
        self.images: dict[Path, Image] = {}
        self._warn = warn or (lambda message: None)
        self._warned: set[str] = set()

    def warn(self, message: str) -> None:
        if message not in self._warned:
            self._warned.add(message)
            self._warn(message)

    def image(self, path: Path) -> Image:
        if path not in self.images:
            self.images[path] = open_image(path)
        return self.images[path]

    def _read(self, ref: TextureRef, scalar: bool, channel: str | None,
              srgb: bool) -> np.ndarray:
        rgb, alpha, encoded = pixels(ref.path)  # readable: opened before
        rgb = rgb.astype(np.float64)
        if not scalar:
            return _srgb_to_linear(rgb) if srgb and encoded else rgb
        if channel in ("r", "g", "b"):
            return rgb[..., "rgb".index(channel)][..., None]
        wants_alpha = channel == "m" or (channel is None and ref.stmt.keyword.lower() == "map_d")
        if wants_alpha and alpha is not None:
            return alpha.astype(np.float64)[..., None]
        if wants_alpha or channel == "z":
            self.warn(f"{ref.stmt.at}: {ref.name!r} has no alpha channel"
                      f"{'' if channel != 'z' else ' (-imfchan z: depth)'}; its luminance "
                      "is read as the value")
        return (rgb @ LUMINANCE)[..., None]

    def _write(self, img: np.ndarray, ref: TextureRef, tag: str) -> Path:
        import mitsuba as mi

        digest = hashlib.sha256(img.tobytes()).hexdigest()[:10]
        path = self.folder / f"{Path(ref.name).stem}_{tag}_{digest}.exr"
        if not path.is_file():
            with atomic_path(path) as tmp:
                mi.Bitmap(np.ascontiguousarray(img, dtype=np.float32)).write(str(tmp))
        return path

    def readable(self, ref: TextureRef, out, quiet: bool = False) -> bool:
        """Whether ``ref``'s file exists and opens; if not, recorded (and warned) once."""
        drop = (lambda stmt, why: None) if quiet else out.drop
        if ref.path is None:
            drop(ref.stmt, f"texture file {ref.name!r} not found; the constant is used")
            return False
        error = self.image(ref.path).error
        if error is not None:
            why = f"texture {ref.name!r} cannot be read ({error}); the constant is used"
            self.warn(f"{ref.stmt.at}: {why}")
            drop(ref.stmt, why)
            return False
        return True

    def spec(self, ref: TextureRef, out, *, factor=None, scalar: bool = False,
             normal: bool = False, apply=None, quiet: bool = False,
             clip: tuple[float, float] | None = None) -> dict | None:
        """A ``bitmap`` spec for ``ref`` (None, recorded in ``out.unmapped``, when its file
        is missing or unreadable). ``factor``: an RGB multiplier; ``apply``: a function of
        the (scaled) values, e.g. exponent -> alpha; ``clip``: the range the target
        accepts (a baked texture is clipped to it)."""
        drop = (lambda stmt, why: None) if quiet else out.drop
        if not self.readable(ref, out, quiet):
            return None
        for option, values in ref.options.items():
            if option not in SUPPORTED_OPTIONS:
                drop(ref.stmt, f"texture option {option} {' '.join(values)} has no Mitsuba "
                     "counterpart; ignored")
            elif option in ("-s", "-o") and not np.isfinite([float(x) for x in values]).all():
                self.warn(f"{ref.stmt.at}: {option} {' '.join(values)}: not finite; the "
                          "texture is not scaled or offset")
                drop(ref.stmt, f"{option} {' '.join(values)}: not finite; ignored")
            elif option in ("-s", "-o") and len(values) > 2:
                drop(ref.stmt, f"{option}: the w component is ignored (2D textures)")
            elif option == "-bm" and ref.stmt.keyword.lower() not in ("bump", "map_bump"):
                drop(ref.stmt, "-bm applies to bump maps only; ignored")
        channel = ref.options.get("-imfchan", (None,))[0]
        if channel is not None:
            channel = channel.lower()
            if channel not in CHANNELS:
                drop(ref.stmt, f"-imfchan {channel}: not a channel (r, g, b, m, l, z); "
                     "the luminance is used")
                channel = None
            elif not scalar:
                drop(ref.stmt, "-imfchan applies to scalar textures; ignored")
        factor = None if factor is None or list(factor) == [1.0, 1.0, 1.0] else factor
        spec: dict = {"_tag": "texture", "type": "bitmap"}
        if scalar or factor is not None or apply is not None:
            img = self._read(ref, scalar, channel, srgb=not scalar and not normal)
            if factor is not None:
                img = img * (np.asarray(factor)[:1] if scalar else np.asarray(factor))
            tag = ref.stmt.keyword
            if apply is not None:
                img, tag = apply(img), f"{tag}_alpha"
            if clip is not None:
                img = np.clip(img, *clip)
            spec.update(filename=str(self._write(img, ref, tag)), raw=True)
        else:
            spec["filename"] = str(ref.path)
            if normal:
                spec["raw"] = True
        if "-clamp" in ref.options and ref.options["-clamp"][0].lower() == "on":
            spec["wrap_mode"] = "clamp"
        transform = to_uv(ref.options)
        if transform is not None:
            spec["to_uv"] = transform
        return spec


def _srgb_to_linear(v: np.ndarray) -> np.ndarray:
    """An 8-bit colour map's values as Mitsuba's bitmap decodes them (sRGB -> linear)."""
    return np.where(v <= 0.04045, v / 12.92, ((v + 0.055) / 1.055) ** 2.4)
