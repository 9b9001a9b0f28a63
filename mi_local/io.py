"""Files: float EXR with metadata (OpenEXR), tone-mapped sRGB PNG previews, JSON.

Every write goes to a temporary file in the destination folder and is then
renamed over the target, so an interrupted program never leaves a half file.
"""

from __future__ import annotations

import contextlib
import json
import math
import os
import tempfile
from collections.abc import Iterator, Mapping
from pathlib import Path

import numpy as np


@contextlib.contextmanager
def atomic_path(target: str | os.PathLike, suffix: str | None = None) -> Iterator[Path]:
    """Yield a temporary path beside ``target``; rename it onto ``target`` on success."""
    target = Path(target)
    target.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(
        prefix=f".{target.name}.", suffix=suffix or target.suffix or ".tmp", dir=target.parent
    )
    os.close(fd)
    umask = os.umask(0)
    os.umask(umask)
    os.chmod(tmp, 0o666 & ~umask)  # mkstemp makes 0600; give the file ordinary permissions
    tmp_path = Path(tmp)
    try:
        yield tmp_path
        os.replace(tmp_path, target)
    finally:
        if tmp_path.exists():
            tmp_path.unlink()


def write_text(target: str | os.PathLike, text: str) -> None:
    with atomic_path(target) as tmp:
        tmp.write_text(text, encoding="utf-8")


def write_bytes(target: str | os.PathLike, data: bytes) -> None:
    with atomic_path(target) as tmp:
        tmp.write_bytes(data)


def json_safe(value):
    """``value`` with non-finite floats as None and numpy scalars as Python numbers
    (strict JSON has no NaN or inf)."""
    if isinstance(value, float):
        return value if math.isfinite(value) else None
    if isinstance(value, dict):
        return {str(k): json_safe(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [json_safe(v) for v in value]
    if isinstance(value, (np.floating, np.integer, np.bool_)):
        return json_safe(value.item())
    return value


def dump_json(value) -> str:
    """Strict JSON text of ``value`` (see :func:`json_safe`); every JSON file goes through it."""
    return json.dumps(json_safe(value), indent=1)


def write_json(target: str | os.PathLike, value) -> None:
    """:func:`dump_json` written atomically, with a final newline."""
    write_text(target, dump_json(value) + "\n")


def _as_rgb(image) -> np.ndarray:
    arr = np.asarray(image, dtype=np.float32)
    if arr.ndim == 2:
        arr = arr[:, :, None]
    if arr.shape[2] == 1:
        arr = np.repeat(arr, 3, axis=2)
    return np.ascontiguousarray(arr[:, :, :3])


def write_exr(target: str | os.PathLike, image, metadata: Mapping[str, object] | None = None,
              half: bool = False) -> None:
    """Write a float32 (or, ``half``, half-float) RGB EXR; ``metadata`` entries become
    string attributes."""
    import OpenEXR

    rgb = _as_rgb(image)
    if half:  # clipped to the half range: a larger value would become inf
        rgb = np.where(np.isfinite(rgb), np.clip(rgb, -65504, 65504), rgb).astype(np.float16)
    header = {"compression": OpenEXR.ZIP_COMPRESSION, "type": OpenEXR.scanlineimage}
    for key, value in (metadata or {}).items():
        header[str(key)] = str(value)
    with atomic_path(target, suffix=".exr") as tmp:
        with OpenEXR.File(header, {"RGB": rgb}) as f:
            f.write(str(tmp))


def read_exr(path: str | os.PathLike) -> tuple[np.ndarray, dict[str, object]]:
    """(H, W, 3) float32 pixels and the header of an EXR: RGB, RGBA (alpha dropped) or
    one channel (Y, or the first there is) repeated as grey."""
    import OpenEXR

    with OpenEXR.File(str(path)) as f:
        header = dict(f.header())
        channels = f.channels()
        for name in ("RGB", "RGBA"):
            if name in channels:
                rgb = np.asarray(channels[name].pixels, dtype=np.float32)[..., :3]
                break
        else:
            if all(c in channels for c in "RGB"):
                rgb = np.stack([np.asarray(channels[c].pixels, dtype=np.float32) for c in "RGB"],
                               -1)
            else:
                one = channels["Y"] if "Y" in channels else next(iter(channels.values()))
                grey = np.asarray(one.pixels, dtype=np.float32)
                rgb = np.repeat(grey.reshape(grey.shape[:2])[..., None], 3, -1)
    return rgb, header


def tonemap(image, exposure: float = 0.0) -> np.ndarray:
    """Linear radiance -> 8-bit sRGB (clipped, exposure in stops); NaN shows as magenta."""
    rgb = _as_rgb(image) * np.float32(2.0**exposure)
    bad = ~np.isfinite(rgb).all(axis=2)
    rgb = np.clip(np.nan_to_num(rgb, nan=0.0, posinf=1.0, neginf=0.0), 0.0, 1.0)
    srgb = np.where(rgb <= 0.0031308, 12.92 * rgb, 1.055 * np.power(rgb, 1 / 2.4) - 0.055)
    out = np.round(srgb * 255.0).astype(np.uint8)
    out[bad] = (255, 0, 255)
    return out


def png_bytes(pixels: np.ndarray) -> bytes:
    """An 8-bit (H, W, 3) RGB or (H, W, 4) RGBA image as PNG file bytes (zlib, no
    filter): the pixels matplotlib's ``imsave`` writes, without importing matplotlib
    (a second and more at start-up, for ``mi-local render``)."""
    import struct
    import zlib

    a = np.ascontiguousarray(pixels, dtype=np.uint8)
    h, w, c = a.shape
    if c not in (3, 4):
        raise ValueError(f"png_bytes: expected 3 or 4 channels, got {c}")

    def chunk(kind: bytes, data: bytes) -> bytes:
        return (struct.pack(">I", len(data)) + kind + data
                + struct.pack(">I", zlib.crc32(kind + data) & 0xFFFFFFFF))

    rows = np.concatenate([np.zeros((h, 1), np.uint8), a.reshape(h, w * c)], axis=1)
    return (b"\x89PNG\r\n\x1a\n"
            + chunk(b"IHDR", struct.pack(">IIBBBBB", w, h, 8, 2 if c == 3 else 6, 0, 0, 0))
            + chunk(b"IDAT", zlib.compress(rows.tobytes(), 6)) + chunk(b"IEND", b""))


def write_png(target: str | os.PathLike, image, exposure: float = 0.0) -> None:
    """A tone-mapped sRGB preview of a linear image."""
    write_bytes(target, png_bytes(tonemap(image, exposure)))
