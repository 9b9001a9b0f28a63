"""The comparison viewer's data: each pair's float images as a ``<script>`` file.

A report opened from ``file://`` cannot ``fetch`` its own files (Chromium refuses)
nor read back a canvas that drew a ``file://`` image (it is tainted), so the true
float pixels reach the page as ``data/KEY.js``, a script that registers them on
``window.MI_VIEWER_DATA``. Each image is IEEE half floats (enough for display and
a readout to 3 significant digits), its two bytes split into two planes (high
bytes together compress far better) and deflated (zlib), then base64: the page
inflates them with the browser's ``DecompressionStream``. FLIP, which the page
does not compute, comes precomputed per pixel from :func:`mi_local.metrics.flip`.

``assets/viewer.js`` reads this format; :func:`decode` is its Python twin (tests).
"""

from __future__ import annotations

import base64
import json
import re
import zlib
from pathlib import Path

import numpy as np

from mi_local import io, metrics

#: the global the data scripts fill in, one entry per viewer key
GLOBAL = "MI_VIEWER_DATA"
HALF_MAX = 65504.0


def key_of(*names: str) -> str:
    """A viewer's key (its ``data-viewer`` value and data file stem) from its names."""
    return re.sub(r"[^A-Za-z0-9_.-]+", "_", ".".join(names)).strip("_")


def encode(image: np.ndarray) -> dict:
    """One float image (H, W) or (H, W, C) as ``{"shape", "data"}`` (see module doc)."""
    a = np.asarray(image, dtype=np.float32)
    a = np.where(np.isfinite(a), np.clip(a, -HALF_MAX, HALF_MAX), a)  # no overflow to inf
    half = np.ascontiguousarray(a.astype("<f2"))
    planes = half.view(np.uint8).reshape(-1, 2).T.copy()  # row 0: low bytes, row 1: high
    packed = base64.b64encode(zlib.compress(planes.tobytes(), 9)).decode("ascii")
    return {"shape": list(half.shape), "data": packed}


def decode(entry: dict) -> np.ndarray:
    """:func:`encode` undone: the half floats as float32."""
    raw = np.frombuffer(zlib.decompress(base64.b64decode(entry["data"])), np.uint8)
    half = raw.reshape(2, -1).T.copy().view("<f2")
    return half.reshape(entry["shape"]).astype(np.float32)


def image_set(emp: np.ndarray, ref: np.ndarray) -> dict:
    """An (empirical, physical) pair as the viewer shows it: both images and FLIP."""
    emp, ref = np.asarray(emp, np.float32), np.asarray(ref, np.float32)
    _, fmap = metrics.flip(emp, ref)
    return {"emp": encode(emp), "ref": encode(ref), "flip": encode(fmap)}


def write_data(out_dir: Path, key: str, sets: dict[str, tuple[np.ndarray, np.ndarray]],
               labels: dict[str, str]) -> str:
    """Write ``data/KEY.js`` holding each named (empirical, physical) set (``converged``,
    ``equal_time``); returns its path relative to ``out_dir``."""
    entry = {"labels": labels, "sets": {name: image_set(e, r) for name, (e, r) in sets.items()}}
    rel = f"data/{key}.js"
    io.write_text(Path(out_dir) / rel, script_text(key, entry))
    return rel


def script_text(key: str, entry: dict) -> str:
    return (f"(window.{GLOBAL} = window.{GLOBAL} || {{}})[{json.dumps(key)}] = "
            f"{json.dumps(entry, separators=(',', ':'))};\n")


def read_data(path: Path) -> dict:
    """The entry a ``data/KEY.js`` registers (for tests and tools)."""
    text = Path(path).read_text()
    return json.loads(text[text.index("] = ") + 4:].rstrip().rstrip(";"))


def colormaps_js() -> str:
    """The viewer's colour maps from matplotlib (the error PNGs' own), as 256 RGB bytes
    each: ``inferno`` (relMSE, |difference|, FLIP) and ``RdBu_r`` (signed difference)."""
    import matplotlib

    maps = {}
    for name in ("inferno", "RdBu_r"):
        lut = (matplotlib.colormaps[name](np.linspace(0, 1, 256))[:, :3] * 255).round()
        maps[name] = base64.b64encode(lut.astype(np.uint8).tobytes()).decode("ascii")
    return f"window.MI_COLORMAPS = {json.dumps(maps)};\n"
