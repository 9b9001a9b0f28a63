"""Write ``exponent_alpha.json``: the report's exponent-to-alpha fit as a small table.

``python -m mi_local.convert.fit_table [OUT.json]`` runs the study's BRDF-space fit
(:func:`mi_local.study.brdf.fit_mapping`: the energy-normalized ``blinnphong`` lobe
against the F = 1 ``roughconductor``, Beckmann and GGX) at the exponents
:data:`EXPONENTS` and writes the fitted alphas beside this module, where
:mod:`mi_local.convert.mapping` reads them (log-log interpolation). Rerun it when
the fit changes; ``tests/test_convert.py`` checks the table against a re-fit.
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

from mi_local.io import write_json

TABLE = Path(__file__).with_name("exponent_alpha.json")
EXPONENTS = tuple(float(p) for p in np.geomspace(1, 1e4, 17))
MODEL = "blinnphong"
DISTRIBUTIONS = ("beckmann", "ggx")
GRID = (48, 16, 16)  # the quick report's fit grid
N_ALPHA = 96


def fit_table(ps=EXPONENTS, grid=GRID, n_alpha: int = N_ALPHA) -> dict:
    """The table's content: {"p": [...], "alpha": {"beckmann": [...], "ggx": [...]}, ...}."""
    import mi_local
    from mi_local.study import brdf

    mi_local.register("llvm_ad_rgb")
    fit = brdf.fit_mapping([MODEL], DISTRIBUTIONS, list(ps), grid=grid, n_alpha=n_alpha)
    return {"generated_by": "python -m mi_local.convert.fit_table",
            "fit": "mi_local.study.brdf.fit_mapping", "model": f"{MODEL} (energy)",
            "grid": list(grid), "n_alpha": n_alpha, "p": fit["p"],
            "alpha": {d: fit["fits"][f"{MODEL}/{d}"]["alpha"] for d in DISTRIBUTIONS},
            "residual": {d: fit["fits"][f"{MODEL}/{d}"]["residual"] for d in DISTRIBUTIONS}}


def main(argv: list[str]) -> int:
    out = Path(argv[0]) if argv else TABLE
    write_json(out, fit_table())
    print(out)
    return 0


if __name__ == "__main__":
    raise SystemExit(main(sys.argv[1:]))
