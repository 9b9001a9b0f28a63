"""Image error metrics, each defined once: relMSE (pbrt), MSE, MAPE, SMAPE, FLIP,
and the mean per-channel difference with its standard error.

All functions take linear-radiance arrays of shape (H, W, C) (or anything that
broadcasts the same way) and return Python floats, so that the numbers can go
straight into ``results.json``. Non-finite pixels are not silently dropped:
:func:`nonfinite_count` reports them and the other metrics then return NaN.
"""

from __future__ import annotations

import math

import numpy as np

#: pbrt's regulariser in relMSE: keeps black reference pixels from dominating.
RELMSE_EPS = 0.01


def _pair(x, ref) -> tuple[np.ndarray, np.ndarray]:
    x = np.asarray(x, dtype=np.float64)
    ref = np.asarray(ref, dtype=np.float64)
    if x.shape != ref.shape:
        raise ValueError(f"image shapes differ: {x.shape} vs {ref.shape}")
    return x, ref


def relmse_map(x, ref, eps: float = RELMSE_EPS) -> np.ndarray:
    """Per-pixel relMSE, (x - r)^2 / (r + eps)^2 averaged over channels."""
    x, ref = _pair(x, ref)
    err = (x - ref) ** 2 / (ref + eps) ** 2
    return err.mean(axis=-1) if err.ndim == 3 else err


def relmse(x, ref, eps: float = RELMSE_EPS) -> float:
    """pbrt's relative MSE: mean of (x - r)^2 / (r + eps)^2 over pixels and channels."""
    return float(relmse_map(x, ref, eps).mean())


def mse(x, ref) -> float:
    x, ref = _pair(x, ref)
    return float(((x - ref) ** 2).mean())


def mape(x, ref, eps: float = RELMSE_EPS) -> float:
    """Mean absolute percentage error |x - r| / (|r| + eps), as a fraction."""
    x, ref = _pair(x, ref)
    return float((np.abs(x - ref) / (np.abs(ref) + eps)).mean())


def smape(x, ref, eps: float = RELMSE_EPS) -> float:
    """Symmetric MAPE 2 |x - r| / (|x| + |r| + eps), in [0, 2]."""
    x, ref = _pair(x, ref)
    return float((2.0 * np.abs(x - ref) / (np.abs(x) + np.abs(ref) + eps)).mean())


def mean_difference(x, ref) -> list[tuple[float, float]]:
    """Per channel (mean of x - r over pixels, its standard error).

    The standard error treats pixels as independent samples of the
    difference (true for Monte Carlo noise with independent pixel seeds).
    """
    x, ref = _pair(x, ref)
    d = (x - ref).reshape(-1, x.shape[-1] if x.ndim == 3 else 1)
    n = d.shape[0]
    out = []
    for c in range(d.shape[1]):
        sd = float(d[:, c].std(ddof=1)) if n > 1 else math.nan
        out.append((float(d[:, c].mean()), sd / math.sqrt(n)))
    return out


def nonfinite_count(x) -> int:
    return int((~np.isfinite(np.asarray(x))).sum())


def flip(x, ref) -> tuple[float, np.ndarray]:
    """(mean HDR-FLIP, per-pixel FLIP map) of linear images, via flip-evaluator."""
    import flip_evaluator

    x, ref = _pair(x, ref)
    if x.ndim == 2:
        x, ref = x[..., None].repeat(3, -1), ref[..., None].repeat(3, -1)
    x = np.ascontiguousarray(np.clip(np.nan_to_num(x[..., :3]), 0, None), dtype=np.float32)
    ref = np.ascontiguousarray(np.clip(np.nan_to_num(ref[..., :3]), 0, None), dtype=np.float32)
    if not ref.any() and not x.any():  # FLIP's exposure search fails on two black images
        return 0.0, np.zeros(x.shape[:2], np.float32)
    fmap, mean, _ = flip_evaluator.evaluate(ref, x, "HDR", applyMagma=False)
    return float(mean), np.asarray(fmap, dtype=np.float32).reshape(x.shape[:2])


def compare(x, ref, *, with_flip: bool = True) -> dict[str, object]:
    """Every metric of ``x`` against ``ref`` as a JSON-ready dict."""
    bad = nonfinite_count(x)
    out: dict[str, object] = {
        "relmse": relmse(x, ref),
        "mse": mse(x, ref),
        "mape": mape(x, ref),
        "smape": smape(x, ref),
        "mean_diff": [m for m, _ in mean_difference(x, ref)],
        "mean_diff_se": [s for _, s in mean_difference(x, ref)],
        "nonfinite": bad,
    }
    if with_flip:
        out["flip"] = flip(x, ref)[0] if bad == 0 else math.nan
    return out
