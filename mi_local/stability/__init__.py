"""Numerical stability on stiff and extreme cases: a table of cases, each run through
the plugin it concerns, and the checks.

The package, in the order a case travels:

* :mod:`.cases` — the table (data): :class:`Case` rows, grouped as the report shows them;
* :mod:`.reference` — float64 numpy references of the models (also used by the tests);
* :mod:`.inputs` — loading a case's plugin and its named inputs; :mod:`.outputs` —
  float32 limits, tolerances, the statistics and the row a check returns;
* :mod:`.checks_bsdf`, :mod:`.checks_dielectric`, :mod:`.checks_light`,
  :mod:`.checks_render` — the checks, by plugin family;
* :mod:`.table` — running the table and writing it; :mod:`.cli` — the command.

:func:`run_case` returns one row (a dict):

* ``case`` / ``plugin`` / ``group``;
* ``worst_finite``: the largest finite magnitude among all outputs;
* ``nonfinite`` of ``n``: NaN and inf values among all outputs;
* ``consistency``: for BSDFs the worst relative disagreement of weight vs
  eval / pdf and of the sampled pdf vs ``pdf()``, then "in ref." when every eval
  lies in the float64 reference interval (or by how much it leaves it, as a
  fraction of the row's largest value); for interfaces R + T - 1, |t| - 1 and the
  eta recomputed from Snell's law; for lights and absorption the error against
  the float64 reference; for the lobe-precision rows the error of the mean;
* ``albedo``: the mean sample weight (the directional albedo at the row's first
  wi), the transmittance, or the mean pixel of a render;
* ``passed`` and ``reason``.

References are float64 from the float32 inputs. Where the problem itself is
ill-conditioned (the critical angle, a cone edge, nearly opposite directions
of a half vector) the reference is an *interval*: its value over the inputs
perturbed by 2 float32 ulps (:func:`.reference.eval_interval`), so a row fails
only for the plugin's own error.

Policies that the table documents (each has rows):

* ``exponent = inf`` is refused at load time, naming the parameter, by
  ``phong``, ``blinnphong`` and ``glossydielectric`` (the p -> inf limits are the
  built-ins ``conductor`` and ``dielectric`` / ``absorbingdielectric``);
* NaN or inf in a parameter is refused at load time with an error that names
  it (``sigma_a = inf``, an opaque interior, and ``range = inf`` are legal);
* a NaN or inf direction at ``eval`` / ``pdf`` gives exactly 0;
* ``sigma_a = inf`` ends a path through the object with weight = pdf = 0;
  d = 0 with sigma_a = inf is no absorption (never 0 * inf);
* a light at distance 0 from the point lights nothing (the direction to it is
  undefined: value 0, pdf 0, a unit direction), and a light never returns inf
  (its value is clamped to the largest float32).

``mi-local stability [--quick] [--out DIR]`` prints the table and writes
``stability.json``, ``stability.csv`` and ``stability.md``; the exit status is 1
if a row fails. ``--quick`` skips the renders.
"""

import importlib

#: each public name -> the module of the package that defines it, imported on first use
#: (``mi-local --help`` builds the stability command without the checks and mitsuba)
_PUBLIC = {
    **dict.fromkeys(("CASES", "Case", "build_cases"), "cases"),
    **dict.fromkeys(("RENDER_RES", "RENDER_SPP", "preview_scene"), "checks_render"),
    "add_stability_command": "cli",
    **dict.fromkeys(("CHECKS", "COLUMNS", "format_csv", "format_markdown", "format_table",
                     "row_cells", "run", "run_case", "summary", "write"), "table"),
}

__all__ = sorted(_PUBLIC)


def __getattr__(name: str):
    if name in _PUBLIC:
        return getattr(importlib.import_module(f"mi_local.stability.{_PUBLIC[name]}"), name)
    raise AttributeError(f"module 'mi_local.stability' has no attribute {name!r}")
