"""MTL texture statements as Mitsuba ``bitmap`` textures.

* ``-s u v`` and ``-o u v`` become the bitmap's ``to_uv`` (MTL scales, then
  offsets, in its v-up space; the meshes' v is flipped as Mitsuba's ``obj``
  loader does, so the v offset becomes 1 - s_v - o_v);
* ``-clamp on`` becomes ``wrap_mode="clamp"``;
* ``-bm`` is the caller's (``bumpmap``'s ``scale``);
* every other option (``-t``, ``-mm``, ``-blendu``, ``-blendv``, ``-boost``,
  ``-cc``, ``-texres``, ``-type``, a 3rd component of ``-s``/``-o``) is listed in
  ``unmapped``.

A texture that the material multiplies by a constant (``Kd 0.5`` with
``map_Kd``), a scalar texture (``map_Ns``, ``map_d``, ``map_Pr``, bump: one
channel, ``-imfchan`` r, g or b, else the luminance), or one turned into
another quantity (``map_Ns`` into a roughness) is *baked*: read with
``mi.Bitmap`` (colour maps decoded from sRGB, scalar maps raw), computed and
written as a float EXR into the output's ``textures/``. Other textures are
referenced as they are and copied by the writer.
"""

from __future__ import annotations

import hashlib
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
    if (su, sv, ou, ov) == (1.0, 1.0, 0.0, 0.0):
        return None
    return Transform([("scale", (su, sv, 1.0)), ("translate", (ou, 1.0 - sv - ov, 0.0))])


class Baker:
    """Makes texture specs; bakes into ``folder`` (the output's ``textures/``)."""

    def __init__(self, folder: Path):
        self.folder = folder

    def _read(self, path: Path, scalar: bool, channel: str | None) -> np.ndarray:
        import mitsuba as mi

        bmp = mi.Bitmap(str(path))
        if scalar:
            bmp.set_srgb_gamma(False)  # scalar maps hold values, not colours
        fmt = mi.Bitmap.PixelFormat.RGB
        img = np.array(bmp.convert(fmt, mi.Struct.Type.Float32, False), dtype=np.float64)
        if scalar:
            if channel in ("r", "g", "b"):
                return img[..., "rgb".index(channel)][..., None]
            return (img @ np.array([0.2126, 0.7152, 0.0722]))[..., None]
        return img

    def _write(self, img: np.ndarray, ref: TextureRef, tag: str) -> Path:
        import mitsuba as mi

        digest = hashlib.sha256(img.tobytes()).hexdigest()[:10]
        path = self.folder / f"{Path(ref.name).stem}_{tag}_{digest}.exr"
        if not path.is_file():
            with atomic_path(path) as tmp:
                mi.Bitmap(np.ascontiguousarray(img, dtype=np.float32)).write(str(tmp))
        return path

    def spec(self, ref: TextureRef, out, *, factor=None, scalar: bool = False,
             normal: bool = False, apply=None, quiet: bool = False) -> dict | None:
        """A ``bitmap`` spec for ``ref`` (None, recorded in ``out.unmapped``, when its file
        is missing or unreadable). ``factor``: an RGB multiplier; ``apply``: a function of
        the (scaled) values, e.g. exponent -> alpha."""
        drop = (lambda stmt, why: None) if quiet else out.drop
        if ref.path is None:
            drop(ref.stmt, f"texture file {ref.name!r} not found; the constant is used")
            return None
        if ref.path.suffix.lower() not in READABLE:
            drop(ref.stmt, f"Mitsuba's bitmap cannot read {ref.path.suffix!r} files; "
                 "the constant is used")
            return None
        for option, values in ref.options.items():
            if option not in SUPPORTED_OPTIONS:
                drop(ref.stmt, f"texture option {option} {' '.join(values)} has no Mitsuba "
                     "counterpart; ignored")
            elif option in ("-s", "-o") and len(values) > 2:
                drop(ref.stmt, f"{option}: the w component is ignored (2D textures)")
            elif option == "-bm" and ref.stmt.keyword not in ("bump", "map_bump"):
                drop(ref.stmt, "-bm applies to bump maps only; ignored")
        channel = ref.options.get("-imfchan", (None,))[0]
        if channel is not None and not scalar:
            drop(ref.stmt, "-imfchan applies to scalar textures; ignored")
        factor = None if factor is None or list(factor) == [1.0, 1.0, 1.0] else factor
        spec: dict = {"_tag": "texture", "type": "bitmap"}
        if scalar or factor is not None or apply is not None:
            try:
                img = self._read(ref.path, scalar, channel)
            except Exception as exc:  # an unreadable image: Mitsuba's error, in one line
                drop(ref.stmt, f"texture {ref.name!r} could not be read "
                     f"({str(exc).splitlines()[0][:120]}); the constant is used")
                return None
            if factor is not None:
                img = img * (np.asarray(factor)[:1] if scalar else np.asarray(factor))
            tag = ref.stmt.keyword
            if apply is not None:
                img, tag = apply(img), f"{tag}_alpha"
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
