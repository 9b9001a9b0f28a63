"""A check's outputs: float32 limits, tolerances, statistics and the row it returns."""

from __future__ import annotations

from collections.abc import Sequence

import drjit as dr
import numpy as np

from mi_local.stability.cases import Case

#: float32 limits: the precision the plugins compute in (llvm_ad_rgb)
F32_MAX = dr.largest(dr.scalar.ArrayXf)
F32_TINY = dr.smallest(dr.scalar.ArrayXf)

#: |w| - 1 of a valid sampled direction (float32 arithmetic)
TOL_UNIT = 1e-5


def count_nonfinite(*arrays: np.ndarray) -> tuple[int, int]:
    """(NaN and inf values, all values) over the arrays."""
    bad = sum(int(np.count_nonzero(~np.isfinite(a))) for a in arrays)
    total = sum(int(np.size(a)) for a in arrays)
    return bad, total


def worst_finite(*arrays: np.ndarray) -> float:
    """The largest finite magnitude over the arrays (0 if there is none)."""
    # |a| where finite, else 0: the same maximum (0 when nothing is finite), no copies
    with np.errstate(invalid="ignore"):
        return max((float(np.max(np.abs(a), where=np.isfinite(a), initial=0.0))
                    for a in arrays if np.size(a)), default=0.0)


def rel(a: np.ndarray, b: np.ndarray, floor: float = 1e-30) -> np.ndarray:
    """|a - b| / max(|a|, |b|, floor), elementwise."""
    a, b = np.asarray(a, np.float64), np.asarray(b, np.float64)
    return np.abs(a - b) / np.maximum(np.maximum(np.abs(a), np.abs(b)), floor)


def row(case: Case, *, worst: float, nonfinite: tuple[int, int], consistency: str,
        albedo: str, failures: list[str], notes: Sequence[str] = ()) -> dict:
    """One row of the table: passed when there are no failures."""
    return {
        "case": case.name,
        "plugin": case.plugin,
        "group": case.group,
        "worst_finite": worst,
        "nonfinite": nonfinite[0],
        "n": nonfinite[1],
        "consistency": consistency,
        "albedo": albedo,
        "passed": not failures,
        "reason": "; ".join(failures) if failures else "; ".join(["ok", *notes]),
    }


def finite_failures(bad: tuple[int, int]) -> list[str]:
    """The failure a NaN / inf output count gives (none when there is none)."""
    return [f"{bad[0]} NaN/inf"] if bad[0] else []
