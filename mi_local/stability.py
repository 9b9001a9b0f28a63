"""Numerical stability on stiff and extreme cases (issue 6): a declarative table
of cases, each run through every plugin it concerns, and the checks.

A :class:`Case` names a plugin, its parameters, the inputs (directions, eta,
sigma_a * d, light geometry) and the number of evaluations N; ``check`` picks
the function that runs it (:data:`CHECKS`). :func:`run_case` returns one row
(a dict):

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
perturbed by 2 float32 ulps (see :func:`reference_interval`), so a row fails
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

from __future__ import annotations

import csv
import io as _io
import json
import math
import time
import xml.etree.ElementTree as ET
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

F32_MAX = float(np.finfo(np.float32).max)
F32_TINY = float(np.finfo(np.float32).tiny)
INF = math.inf
NAN = math.nan

#: the extreme exponents of the issue (inf has its own "refused" rows)
EXPONENTS = (0.0, 1e-6, 1.0, 1e3, 1e4, 1e5, 1e6, 1e8, 1e12)
#: cos_i, cos_o of the grazing / degenerate geometry
GRAZING_COS = (1.0, 1e-3, 1e-7, 0.0, -1e-7)
#: index ratios int_ior / ext_ior; their inverses are run too
ETAS = (1.0, 1.0 + 1e-7, 1.00029, 1.33, 2.42, 10.0, 1e3)
#: optical depths sigma_a * d
TAUS = (0.0, 1e-8, 1.0, 87.0, 104.0, 1e3, 1e6, INF)


@dataclass(frozen=True)
class Case:
    """One row of the table: ``check`` runs ``plugin`` with ``params`` on ``inputs``."""

    name: str
    plugin: str
    check: str
    group: str
    params: Mapping = field(default_factory=dict)
    inputs: Mapping = field(default_factory=dict)
    n: int = 2048
    quick: bool = True

    @property
    def id(self) -> str:
        return f"{self.plugin}: {self.name}"


# ==========================================================================
# The table
# ==========================================================================

_REFLECTION = ("lambert", "phong", "blinnphong")
_GLOSSY = ("phong", "blinnphong")
_LOBE_ONLY = {"diffuse_reflectance": 0.0, "specular_reflectance": 1.0}


def _fmt(x: float) -> str:
    return "inf" if x == INF else f"{x:.9g}"


def _near_delta_cases() -> list[Case]:
    cases = []
    for plugin in _GLOSSY:
        for p in EXPONENTS:
            cases.append(Case(f"p={_fmt(p)}", plugin, "bsdf", "near-delta",
                              {**_LOBE_ONLY, "exponent": p}, {"wi": "standard"}, 4096))
            cases.append(Case(f"p={_fmt(p)} with diffuse", plugin, "bsdf", "near-delta",
                              {"diffuse_reflectance": 0.5, "specular_reflectance": 0.5,
                               "exponent": p}, {"wi": "standard"}, 2048))
        cases.append(Case("p=1e6 classic", plugin, "bsdf", "near-delta",
                          {**_LOBE_ONLY, "exponent": 1e6, "normalization": "classic"},
                          {"wi": "standard"}))
        cases.append(Case("p=inf", plugin, "refuse", "near-delta",
                          {"exponent": INF}, {"param": "exponent"}))
        for p in (1e4, 1e6, 1e8):
            cases.append(Case(f"sampled 1-cos precision p={_fmt(p)}", plugin, "lobe_precision",
                              "near-delta", {**_LOBE_ONLY, "exponent": p}, {}, 1_000_000))
    for p in EXPONENTS:
        cases.append(Case(f"p={_fmt(p)}", "glossydielectric", "bsdf", "near-delta",
                          {"exponent": p, "int_ior": 1.5, "ext_ior": 1.0},
                          {"wi": "two_sided"}, 2048))
    cases.append(Case("p=inf", "glossydielectric", "refuse", "near-delta",
                      {"exponent": INF}, {"param": "exponent"}))
    for p in (1e4, 1e6, 1e8):
        cases.append(Case(f"sampled 1-cos precision p={_fmt(p)}", "glossydielectric",
                          "lobe_precision", "near-delta",
                          {"exponent": p, "int_ior": 1.5, "ext_ior": 1.0}, {}, 1_000_000))
    return cases


def _geometry_cases() -> list[Case]:
    cases = []
    variants = {
        "lambert": [({}, "")],
        "phong": [({"exponent": 30.0}, " p=30"), ({"exponent": 1e6}, " p=1e6")],
        "blinnphong": [({"exponent": 30.0}, " p=30"), ({"exponent": 1e6}, " p=1e6")],
        "glossydielectric": [({"exponent": 30.0, "int_ior": 1.5, "ext_ior": 1.0}, " p=30"),
                             ({"exponent": 1e6, "int_ior": 1.5, "ext_ior": 1.0}, " p=1e6")],
    }
    for plugin, settings in variants.items():
        for params, tag in settings:
            for name, wi, wo in (
                ("grazing cos_i, cos_o in {1,1e-3,1e-7,0,-1e-7}", "grazing", "grazing"),
                ("wi = -wo (degenerate half vector)", "standard", "minus_wi"),
                ("wi = wo at grazing", "grazing", "same_as_wi"),
                ("wo on the mirror / refracted direction", "standard", "specular"),
                ("unnormalised |w| = 1 +- 1e-6", "unnormalised", "unnormalised_specular"),
                ("directions rounding just above 1", "above_one", "above_one"),
            ):
                cases.append(Case(name + tag, plugin, "bsdf", "geometry", params,
                                  {"wi": wi, "wo": wo}, 512))
            cases.append(Case("NaN / inf direction at eval gives 0" + tag, plugin,
                              "nan_direction", "non-finite", params, {}, 0))
    for plugin in ("phong", "blinnphong", "glossydielectric"):
        extra = {"int_ior": 1.5, "ext_ior": 1.0} if plugin == "glossydielectric" else {}
        # At p = 1e12 the lobe is 1e-6 rad wide; what is left after the fix in
        # lobes.one_minus_dot / half_vector is the float32 rounding of |a| and |b|
        # (<= 4 %; it was 77 % before), hence the wider tolerance of this row.
        cases.append(Case("unnormalised |w| = 1 +- 1e-6 p=1e12", plugin, "bsdf", "geometry",
                          {**extra, "exponent": 1e12},
                          {"wi": "unnormalised", "wo": "unnormalised_specular",
                           "ref_tol": 0.05}, 512))
    for p in (30.0, 1e6):
        cases.append(Case(f"infinite viewer, view_direction opposite the normal p={_fmt(p)}",
                          "blinnphong", "bsdf", "geometry",
                          {"exponent": p, "viewer": "infinite", "view_direction": [0, 0, -1]},
                          {"wi": "standard", "wo": "sphere_and_normal"}, 2048))
        cases.append(Case(f"infinite viewer, grazing view_direction p={_fmt(p)}",
                          "blinnphong", "bsdf", "geometry",
                          {"exponent": p, "viewer": "infinite",
                           "view_direction": [1, 0, -1e-7]},
                          {"wi": "grazing", "wo": "grazing"}, 1024))
    cases.append(Case("NaN / inf direction at eval gives 0", "absorbingdielectric",
                      "nan_direction", "non-finite", {}, {}, 0))
    return cases


def _interface_cases() -> list[Case]:
    cases = []
    for eta in ETAS:
        for inverse in (False, True):
            if inverse and eta == 1.0:
                continue
            int_ior, ext_ior = (1.0, eta) if inverse else (eta, 1.0)
            label = f"eta=1/{_fmt(eta)}" if inverse else f"eta={_fmt(eta)}"
            params = {"int_ior": int_ior, "ext_ior": ext_ior}
            cases.append(Case(f"{label}: R+T=1, |t|=1, Snell", "absorbingdielectric",
                              "interface", "interface", params, {"wi": "interface"}, 0))
            cases.append(Case(f"{label} p=1e4", "glossydielectric", "bsdf", "interface",
                              {**params, "exponent": 1e4}, {"wi": "interface"}, 2048))
            cases.append(Case(f"{label} samples", "absorbingdielectric", "bsdf", "interface",
                              params, {"wi": "interface"}, 1024))
    return cases


def _absorption_cases() -> list[Case]:
    cases = []
    for plugin, extra in (("absorbingdielectric", {}), ("glossydielectric", {"exponent": 1e3})):
        for tau in TAUS:
            cases.append(Case(f"sigma_a*d={_fmt(tau)} (sigma_a={_fmt(tau)}, d=1)", plugin,
                              "absorption", "absorption",
                              {**extra, "int_ior": 1.5, "sigma_a": tau}, {"d": 1.0}, 256))
            if tau not in (0.0, 1.0, INF):
                cases.append(Case(f"sigma_a*d={_fmt(tau)} (sigma_a=1, d={_fmt(tau)})", plugin,
                                  "absorption", "absorption",
                                  {**extra, "int_ior": 1.5, "sigma_a": 1.0}, {"d": tau}, 256))
        cases.append(Case("d=0 with sigma_a=inf", plugin, "absorption", "absorption",
                          {**extra, "int_ior": 1.5, "sigma_a": INF}, {"d": 0.0}, 256))
        cases.append(Case("sigma_a=inf: path terminated cleanly", plugin, "absorption",
                          "absorption", {**extra, "int_ior": 1.5, "sigma_a": INF},
                          {"d": 0.5}, 256))
        cases.append(Case("transmittance monotone in sigma_a*d", plugin, "monotone",
                          "absorption", {**extra, "int_ior": 1.5, "sigma_a": 1.0}, {}, 4096))
    return cases


def _light_cases() -> list[Case]:
    cases = []
    att = {
        "inverse square (0,0,1)": "0, 0, 1",
        "k0 only (1,0,0)": "1, 0, 0",
        "k1 only (0,1,0)": "0, 1, 0",
        "coefficients 1e-30": "1e-30, 1e-30, 1e-30",
        "coefficients 1e30": "1e30, 1e30, 1e30",
        "k2=1e-30 only": "0, 0, 1e-30",
        "k0=1e30, k2=1e-30": "1e30, 0, 1e-30",
    }
    for plugin in ("d3dpoint", "d3dspot"):
        for label, k in att.items():
            cases.append(Case(f"attenuation {label}", plugin, "light", "lights",
                              {"attenuation": k}, {}, 4096))
        cases.append(Case("light at distance 0 from the point", plugin, "light", "lights",
                          {}, {"points": "at_light"}, 64))
        cases.append(Case("light at distance 0, k0=1", plugin, "light", "lights",
                          {"attenuation": "1, 0, 0"}, {"points": "at_light"}, 64))
        cases.append(Case("light behind the surface", plugin, "light", "lights",
                          {}, {"points": "behind"}, 4096))
        cases.append(Case("range=1e-3", plugin, "light", "lights", {"range": 1e-3}, {}, 4096))
    spots = {
        "theta = phi (hard edge)": {"theta": 30.0, "phi": 30.0},
        "theta = phi = 179.9": {"theta": 179.9, "phi": 179.9},
        "phi near 180 (179.999)": {"theta": 90.0, "phi": 179.999},
        "falloff=0": {"theta": 20.0, "phi": 60.0, "falloff": 0.0},
        "falloff=1e-3": {"theta": 20.0, "phi": 60.0, "falloff": 1e-3},
        "falloff=1e3": {"theta": 20.0, "phi": 60.0, "falloff": 1e3},
        "tiny cone theta=phi=1e-4": {"theta": 1e-4, "phi": 1e-4},
    }
    for label, params in spots.items():
        cases.append(Case(label, "d3dspot", "light", "lights", params, {}, 4096))
    return cases


def _nonfinite_cases() -> list[Case]:
    rows = [
        ("lambert", "reflectance", NAN), ("lambert", "reflectance", INF),
        ("phong", "exponent", NAN), ("phong", "diffuse_reflectance", NAN),
        ("phong", "specular_reflectance", INF),
        ("blinnphong", "exponent", NAN), ("blinnphong", "view_direction", [0.0, NAN, 1.0]),
        ("blinnphong", "view_direction", [INF, 0.0, 1.0]),
        ("absorbingdielectric", "int_ior", NAN), ("absorbingdielectric", "int_ior", INF),
        ("absorbingdielectric", "ext_ior", NAN), ("absorbingdielectric", "sigma_a", NAN),
        ("absorbingdielectric", "scale", INF), ("absorbingdielectric", "scale", NAN),
        ("glossydielectric", "exponent", NAN), ("glossydielectric", "int_ior", INF),
        ("glossydielectric", "sigma_a", NAN),
        ("d3dpoint", "position", [NAN, 0.0, 0.0]), ("d3dpoint", "intensity", NAN),
        ("d3dpoint", "intensity", INF),
        ("d3dpoint", "attenuation", "nan, 0, 1"), ("d3dpoint", "attenuation", "0, inf, 1"),
        ("d3dpoint", "range", NAN),
        ("d3dspot", "theta", NAN), ("d3dspot", "phi", INF), ("d3dspot", "falloff", NAN),
        ("d3dspot", "falloff", INF), ("d3dspot", "intensity", NAN),
        ("d3dspot", "attenuation", "1, nan, 0"),
        ("whitted", "ambient", NAN), ("whitted", "ambient", INF),
    ]
    return [Case(f"{param}={value} refused", plugin, "refuse", "non-finite",
                 {param: value}, {"param": param}) for plugin, param, value in rows]


def _render_cases() -> list[Case]:
    cases = []
    mats = {
        "phong p=1e6": {"type": "phong", "exponent": 1e6, "specular_reflectance": 0.5},
        "blinnphong p=1e6": {"type": "blinnphong", "exponent": 1e6,
                             "specular_reflectance": 0.5},
        "blinnphong infinite viewer p=1e6": {"type": "blinnphong", "exponent": 1e6,
                                             "viewer": "infinite",
                                             "view_direction": [0.0, -1.0, 0.0]},
        "absorbingdielectric sigma_a=1e6": {"type": "absorbingdielectric", "sigma_a": 1e6},
        "absorbingdielectric sigma_a=inf": {"type": "absorbingdielectric", "sigma_a": INF},
        "glossydielectric p=1e6 sigma_a=1e6": {"type": "glossydielectric", "exponent": 1e6,
                                               "sigma_a": 1e6},
    }
    for label, mat in mats.items():
        for camera in ("front", "grazing"):
            cases.append(Case(f"material_preview {label}, {camera} camera", mat["type"],
                              "render", "render", mat,
                              {"camera": camera, "integrator": "path"}, 0, quick=False))
    for label in ("phong p=1e6", "absorbingdielectric sigma_a=1e6",
                  "glossydielectric p=1e6 sigma_a=1e6"):
        cases.append(Case(f"material_preview {label}, grazing camera", "whitted", "render",
                          "render", mats[label],
                          {"camera": "grazing", "integrator": "whitted"}, 0, quick=False))
    cases.append(Case("d3dpoint behind a floor, shadows off: black", "whitted",
                      "render_light_behind", "render", {}, {}, 0, quick=False))
    for integrator in ("whitted", "path"):
        cases.append(Case(f"extreme lights under {integrator}: hard-edged and 180-degree "
                          "spots, a point on the floor, k=1e-30", integrator,
                          "render_extreme_lights", "render", {}, {}, 0, quick=False))
    return cases


def build_cases() -> list[Case]:
    """The whole table, in report order."""
    return (_near_delta_cases() + _geometry_cases() + _interface_cases()
            + _absorption_cases() + _light_cases() + _nonfinite_cases() + _render_cases())


CASES: list[Case] = build_cases()


# ==========================================================================
# Small helpers
# ==========================================================================


def _f32(a) -> np.ndarray:
    return np.asarray(a, dtype=np.float64).astype(np.float32)


def _unit(v: np.ndarray) -> np.ndarray:
    v = np.asarray(v, dtype=np.float64)
    return v / np.linalg.norm(v, axis=-1, keepdims=True)


def _dir_from_cos(c: float, phi: float = 0.0) -> list[float]:
    s = math.sqrt(max(0.0, 1.0 - c * c))
    return [s * math.cos(phi), s * math.sin(phi), c]


def _vec(a: np.ndarray):
    import mitsuba as mi

    a = _f32(a).reshape(-1, 3)
    return mi.Vector3f(*(np.ascontiguousarray(a[:, k]) for k in range(3)))


def _np(v) -> np.ndarray:
    """drjit array -> float64 numpy, (N, C) for vectors / spectra, (N,) for floats."""
    a = np.array(v, dtype=np.float64)
    return a.T if a.ndim > 1 else a


def _si(wi: np.ndarray, t: np.ndarray | float | None = None):
    import drjit as dr
    import mitsuba as mi

    wi = _f32(wi).reshape(-1, 3)
    si = dr.zeros(mi.SurfaceInteraction3f, len(wi))
    si.wi = _vec(wi)
    si.sh_frame = mi.Frame3f(mi.Vector3f(0, 0, 1))
    si.n = mi.Normal3f(0, 0, 1)
    si.uv = mi.Point2f(0.5, 0.5)
    si.t = mi.Float(np.broadcast_to(_f32(1.0 if t is None else t), (len(wi),)).copy())
    return si


def _spec(case: Case) -> dict:
    spec = {"type": case.plugin}
    for key, value in case.params.items():
        if key == "view_direction" or key == "position":
            import mitsuba as mi

            value = mi.ScalarVector3f(*value) if key == "view_direction" else \
                mi.ScalarPoint3f(*value)
        spec[key] = value
    return spec


def _load(case: Case):
    import mitsuba as mi

    return mi.load_dict(_spec(case))


def _fresnel64(cos_i: np.ndarray, eta: float):
    """(R, eta_ti) of Mitsuba's unpolarized dielectric Fresnel, in float64."""
    cos_i = np.asarray(cos_i, dtype=np.float64)
    outside = cos_i >= 0
    eta_it = np.where(outside, eta, 1.0 / eta)
    eta_ti = 1.0 / eta_it
    ct2 = 1.0 - eta_ti**2 * (1.0 - cos_i**2)
    ci, ct = np.abs(cos_i), np.sqrt(np.maximum(ct2, 0.0))
    with np.errstate(invalid="ignore", divide="ignore"):
        a_s = (eta_it * ct - ci) / (eta_it * ct + ci)
        a_p = (eta_it * ci - ct) / (eta_it * ci + ct)
        r = 0.5 * (a_s**2 + a_p**2)
    r = np.where(ct2 <= 0, 1.0, r)
    r = np.where(eta == 1.0, 0.0, r)
    return np.nan_to_num(r, nan=1.0), eta_ti


def _eta(case: Case) -> float:
    from mi_local.bsdfs._dielectric_common import lookup_ior_name

    def ior(key, default):
        v = case.params.get(key, default)
        return float(v) if not isinstance(v, str) else lookup_ior_name(case.plugin, key, v)

    return float(np.float32(ior("int_ior", "bk7") / ior("ext_ior", "air")))


def _critical(eta: float) -> list[list[float]]:
    """wi at the critical angle and 1 ulp either side (from the denser side)."""
    if eta == 1.0:
        return []
    seen = eta if eta < 1 else 1.0 / eta  # eta_ti on the dense side
    sign = 1.0 if eta < 1 else -1.0  # dense side: outside for eta < 1
    c = np.float32(math.sqrt(1.0 - seen * seen))
    out = []
    for cc in (np.nextafter(c, np.float32(0)), c, np.nextafter(c, np.float32(1))):
        cc = float(cc)
        out.append([math.sqrt(max(0.0, 1.0 - cc * cc)), 0.0, sign * cc])
    return out


def _wi_set(name: str, case: Case) -> np.ndarray:
    """The incident directions of a row, named in the table."""
    if name == "standard":
        w = [[0, 0, 1], _dir_from_cos(0.8), _dir_from_cos(0.3, 1.0), _dir_from_cos(0.02, 2.0)]
    elif name == "grazing":
        w = [_dir_from_cos(c) for c in GRAZING_COS]
    elif name == "two_sided":
        w = [[0, 0, 1], _dir_from_cos(0.5), _dir_from_cos(1e-3), [0, 0, -1],
             _dir_from_cos(-0.5), _dir_from_cos(-0.9)]
    elif name == "interface":
        eta = _eta(case)
        w = [[0, 0, 1], [0, 0, -1], _dir_from_cos(0.7), _dir_from_cos(-0.7),
             _dir_from_cos(1e-7), _dir_from_cos(-1e-7), [1, 0, 0]] + _critical(eta)
    elif name == "unnormalised":
        base = _unit([[0.3, 0.1, 0.9], [0, 0, 1], [0.8, 0, 0.6]])
        w = np.concatenate([base * (1 + 1e-6), base * (1 - 1e-6)])
    elif name == "above_one":
        w = [[0, 0, 1.0000001], [0, 0, 1.0000002], [1e-4, 0, 1.0000001]]
    else:
        raise KeyError(f"unknown direction set {name!r}")
    return _f32(w)


def _wo_set(name: str, wi: np.ndarray, n: int, case: Case, rng) -> np.ndarray:
    """Exit directions for one wi (float32)."""
    sphere = _f32(_unit(rng.normal(size=(n, 3))))
    if name == "sphere":
        return sphere
    if name == "sphere_and_normal":
        return np.concatenate([sphere, _f32([[0, 0, 1], [0, 0, -1]])])
    if name == "grazing":
        return _f32([_dir_from_cos(c, phi) for c in GRAZING_COS for phi in (0, 1.5, math.pi)])
    if name == "minus_wi":
        return _f32(-np.asarray(wi, dtype=np.float64)[None])
    if name == "same_as_wi":
        return _f32(np.asarray(wi)[None])
    spec = _specular_dirs(wi, case)
    if name == "specular":
        return spec
    if name == "unnormalised_specular":
        return _f32(np.concatenate([spec * (1 + 1e-6), spec * (1 - 1e-6)]))
    if name == "above_one":
        return _f32([[0, 0, 1.0000001], [0, 0, 1.0000002], [-1e-4, 0, 1.0000001]])
    raise KeyError(f"unknown direction set {name!r}")


def _specular_dirs(wi: np.ndarray, case: Case) -> np.ndarray:
    """The mirror direction of wi and, for a dielectric, the refracted one (float64 math)."""
    wi = _unit(np.asarray(wi, dtype=np.float64))
    r = np.array([-wi[0], -wi[1], wi[2]])
    out = [r]
    if "dielectric" in case.plugin:
        eta = _eta(case)
        eta_ti = 1.0 / eta if wi[2] >= 0 else eta
        ct2 = 1.0 - eta_ti**2 * (1.0 - wi[2] ** 2)
        if ct2 > 0:
            ct = -math.copysign(math.sqrt(ct2), wi[2])
            out.append(np.array([-eta_ti * wi[0], -eta_ti * wi[1], ct]))
    return _f32(out)


def _samples(n: int, rng) -> np.ndarray:
    """(3, n) float32 uniforms, the first ones at the edges 0, 1 - 2^-24 and 1/2."""
    u = rng.random((3, n)).astype(np.float32)
    edge = np.float32([0.0, 1.0 - 2.0**-24, 0.5])
    for k in range(min(n, 9)):
        u[0, k], u[1, k], u[2, k] = edge[k % 3], edge[(k // 3) % 3], edge[k % 3]
    return u


def _count_nonfinite(*arrays: np.ndarray) -> tuple[int, int]:
    bad = sum(int(np.count_nonzero(~np.isfinite(a))) for a in arrays)
    total = sum(int(np.size(a)) for a in arrays)
    return bad, total


def _worst_finite(*arrays: np.ndarray) -> float:
    vals = [np.abs(a[np.isfinite(a)]) for a in arrays if np.size(a)]
    vals = [v for v in vals if v.size]
    return float(max(v.max() for v in vals)) if vals else 0.0


def _rel(a: np.ndarray, b: np.ndarray, floor: float = 1e-30) -> np.ndarray:
    a, b = np.asarray(a, np.float64), np.asarray(b, np.float64)
    return np.abs(a - b) / np.maximum(np.maximum(np.abs(a), np.abs(b)), floor)


def _row(case: Case, *, worst: float, nonfinite: tuple[int, int], consistency: str,
         albedo: str, failures: list[str], notes: Sequence[str] = ()) -> dict:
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


# ==========================================================================
# The checks
# ==========================================================================

#: tolerances (float32 arithmetic)
TOL_CONSISTENCY = 1e-4  # weight vs eval/pdf, sampled pdf vs pdf()
TOL_UNIT = 1e-5  # |wo| - 1 of a valid sample
TOL_ENERGY = 1e-6  # R + T - 1


def _albedo_bound(case: Case, wi: np.ndarray) -> float:
    """The largest directional albedo the plugin may have at ``wi``."""
    if "dielectric" in case.plugin:
        r, eta_ti = _fresnel64(np.array([wi[2]]), _eta(case))
        return float(r[0] + (1.0 - r[0]) * eta_ti[0] ** 2)  # radiance: T is scaled by eta^2
    if case.plugin == "blinnphong" and case.params.get("normalization", "energy") == "energy":
        return 1.08  # (p+8)/(8 pi) overshoots by up to 7.5 % (README, pinned by the tests)
    if case.params.get("normalization") == "classic":
        kd = float(case.params.get("diffuse_reflectance", 0.5))
        ks = float(case.params.get("specular_reflectance", 0.2))
        return kd + 2.0 * ks
    return 1.0


def _lobe64(omc: np.ndarray, p: float) -> np.ndarray:
    """cos^p from 1 - cos in float64; 0 where cos <= 0 (the lobe's hemisphere)."""
    omc = np.clip(omc, 0.0, 2.0)
    with np.errstate(divide="ignore", invalid="ignore"):
        v = np.exp(p * np.log1p(-np.minimum(omc, 1.0)))
    return np.where(omc < 1.0, 1.0 if p == 0 else v, 0.0)


def _omc64(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """1 - a.b of unit float64 vectors without cancellation."""
    return 0.5 * np.sum((a - b) ** 2, axis=-1)


def reference_eval(case: Case, wi: np.ndarray, wo: np.ndarray,
                   normalize: bool = True, spread: bool = False):
    """f cos_o (mean over channels) in float64; None for a plugin without one.

    Written from the formulas in the plugins' docstrings, not from their code.
    ``normalize``: make the directions unit first (the model's definition);
    without it the vectors are used as given (a float32 input is unit only to an ulp).
    ``spread``: also return the uncertainty of the float32 formula itself (the
    dielectric's T = 1 - R, as in Mitsuba's ``fresnel``, loses its relative precision
    where R is near 1; 0 for the other models).
    """
    pr = case.params
    wi, wo = np.asarray(wi, np.float64), np.asarray(wo, np.float64)
    if normalize:
        wi, wo = _unit(wi), _unit(wo)
    ci, co = wi[..., 2], wo[..., 2]
    with np.errstate(invalid="ignore"):
        front = (ci > 0) & (co > 0)
    if case.plugin == "lambert":
        return np.where(front, float(pr.get("reflectance", 0.5)) / math.pi * co, 0.0)
    if case.plugin in ("phong", "blinnphong"):
        kd = float(pr.get("diffuse_reflectance", 0.5))
        ks = float(pr.get("specular_reflectance", 0.2))
        p = float(pr.get("exponent", 30.0))
        if case.plugin == "phong":
            lobe = _lobe64(_omc64(wi * [-1, -1, 1], wo), p)
            a, b = 2.0, 2.0
        else:
            v = wi if pr.get("viewer", "local") == "local" else \
                np.broadcast_to(_unit(np.array(pr["view_direction"], np.float64)), wi.shape)
            h = v + wo
            nh = np.linalg.norm(h, axis=-1, keepdims=True)
            with np.errstate(invalid="ignore", divide="ignore"):
                h = h / nh
                omc = (h[..., 0] ** 2 + h[..., 1] ** 2) / (1.0 + h[..., 2])
            omc = np.where(h[..., 2] > 0, omc, 1.0 - h[..., 2])
            lobe = np.where(nh[..., 0] > 1e-10, _lobe64(np.nan_to_num(omc, nan=2.0), p), 0.0)
            a, b = 8.0, 8.0
        if pr.get("normalization", "energy") == "energy":
            spec = ks * (p + a) / (b * math.pi) * lobe * co
        else:
            spec = ks * lobe / math.pi
        return np.where(front, kd * co / math.pi + spec, 0.0)
    if case.plugin == "glossydielectric":
        p = float(pr.get("exponent", 100.0))
        eta = _eta(case)
        r, eta_ti = _fresnel64(ci, eta)
        mirror = wi * [-1, -1, 1]
        ct2 = 1.0 - eta_ti**2 * (1.0 - ci**2)
        ct = -np.sign(ci) * np.sqrt(np.maximum(ct2, 0.0))
        t = np.stack([-eta_ti * wi[..., 0], -eta_ti * wi[..., 1], ct], axis=-1)
        dens = (p + 1.0) / (2.0 * math.pi)
        same, other = ci * co > 0, ci * co < 0
        d_r = dens * _lobe64(_omc64(mirror, wo), p)
        d_t = eta_ti**2 * dens * _lobe64(_omc64(t, wo), p)
        out = np.where(same, r * d_r, np.where(other & (r < 1), (1.0 - r) * d_t, 0.0))
        if spread:
            # Mitsuba's fresnel: the amplitudes (eta ct - ci) / (eta ct + ci) cancel near
            # eta = 1 (absolute error of a few ulps), and T = 1 - R inherits R's absolute
            # error: R is known to 2 sqrt(R) delta + delta^2, T to that + an ulp of 1.
            delta = 4.0 * 2.0**-24
            dr_abs = 2.0 * np.sqrt(r) * delta + delta**2
            return out, np.where(same, dr_abs * d_r,
                                 np.where(other & (r < 1), (dr_abs + 2.0**-23) * d_t, 0.0))
        return out
    return None


#: float32 evaluation vs the float64 reference interval: within REL * ref + ABS * max(ref)
TOL_REF_REL, TOL_REF_ABS = 1e-4, 1e-6
#: relative perturbation of each input component that spans the reference interval
#: (2 float32 ulps: the plugin sees float32 directions and rounds its intermediates)
REF_PERTURBATION = 2.0**-22


def reference_interval(case: Case, wi: np.ndarray, wo: np.ndarray, k: int = 8):
    """(low, high) of :func:`reference_eval` over inputs perturbed by 2 ulps (or None).

    The unit directions are perturbed componentwise by 2 float32 ulps and used as
    they are (not renormalized): that is all a float32 plugin can know of a
    direction. Ill-conditioned places (the critical angle, the half vector of
    nearly opposite directions, the cut of a lobe by the horizon) get a wide
    interval, well-conditioned ones a narrow one; a float32 result outside it is
    the plugin's own error. A length error of the *input* beyond 2 ulps (the
    "unnormalised" rows) is not in the interval: the plugin must treat its inputs
    as directions.
    """
    ref = reference_eval(case, wi, wo, spread=True)
    if ref is None:
        return None
    ref, spread = ref if isinstance(ref, tuple) else (ref, 0.0)
    rng = np.random.default_rng(11)
    lo, hi = ref - spread, ref + spread
    ui, uo = _unit(wi), _unit(wo)
    for _ in range(k):
        e_i = 1.0 + REF_PERTURBATION * rng.choice([-1.0, 1.0], size=np.shape(wi))
        e_o = 1.0 + REF_PERTURBATION * rng.choice([-1.0, 1.0], size=np.shape(wo))
        r = reference_eval(case, ui * e_i, uo * e_o, normalize=False)
        lo, hi = np.minimum(lo, r - spread), np.maximum(hi, r + spread)
    return lo, hi


def check_bsdf(case: Case) -> dict:
    """eval, pdf and sample finite and >= 0, one-sided, consistent, energy bounded."""
    import mitsuba as mi

    bsdf = _load(case)
    rng = np.random.default_rng(1)
    one_sided = case.plugin in _REFLECTION
    delta = case.plugin == "absorbingdielectric"
    wis = _wi_set(case.inputs.get("wi", "standard"), case)
    ctx = mi.BSDFContext()
    failures: list[str] = []
    outputs: list[np.ndarray] = []
    worst_cons, albedos, leaks, negatives, nonunit, orphan = 0.0, [], 0, 0, 0, 0
    ref_err, bad_ref = 0.0, 0
    for wi in wis:
        wos = _wo_set(case.inputs.get("wo", "sphere"), wi, case.n, case, rng)
        si = _si(np.broadcast_to(wi, wos.shape))
        value, pdf = bsdf.eval_pdf(ctx, si, _vec(wos))
        ev, pd = _np(bsdf.eval(ctx, si, _vec(wos))), _np(bsdf.pdf(ctx, si, _vec(wos)))
        value, pdf = _np(value), _np(pdf)
        outputs += [value, pdf, ev, pd]
        ref = reference_interval(case, np.broadcast_to(wi, wos.shape).astype(np.float64),
                                 wos.astype(np.float64))
        if ref is not None and np.all(np.isfinite(value)):
            v = value.mean(axis=-1)
            lo, hi = ref
            dev = np.maximum(lo * (1 - TOL_REF_REL) - v, v - hi * (1 + TOL_REF_REL))
            scale = max(float(np.max(np.abs(hi), initial=0.0)), 1e-30)
            ref_err = max(ref_err, float(np.max(np.maximum(dev, 0.0), initial=0.0)) / scale)
            tol_abs = float(case.inputs.get("ref_tol", TOL_REF_ABS))
            bad_ref += int(np.count_nonzero(dev > tol_abs * scale))
        negatives += int(np.count_nonzero(value < 0) + np.count_nonzero(pdf < 0))
        if np.all(np.isfinite(value)) and np.all(np.isfinite(ev)):
            worst_cons = max(worst_cons, float(np.max(_rel(value, ev), initial=0.0)),
                             float(np.max(_rel(pdf, pd), initial=0.0)))
        if one_sided:
            below = (wi[2] <= 0) | (wos[:, 2] <= 0)
            leaks += int(np.count_nonzero((np.abs(value[below]).max(axis=-1) > 0)
                                          | (pdf[below] != 0)))
        # sampling
        n = max(case.n, 16)
        u = _samples(n, rng)
        si_s = _si(np.broadcast_to(wi, (n, 3)))
        bs, weight = bsdf.sample(ctx, si_s, mi.Float(u[0]), mi.Point2f(u[1], u[2]))
        weight, bpdf, bwo = _np(weight), _np(bs.pdf), _np(bs.wo)
        valid = bpdf > 0
        outputs += [weight, bpdf, bwo[valid]]
        negatives += int(np.count_nonzero(weight < 0) + np.count_nonzero(bpdf < 0))
        orphan += int(np.count_nonzero((np.abs(weight).max(axis=-1) > 0) & ~valid))
        if valid.any():
            nonunit += int(np.count_nonzero(np.abs(np.linalg.norm(bwo[valid], axis=1) - 1)
                                            > TOL_UNIT))
            if not delta:
                si_v = _si(np.broadcast_to(wi, (int(valid.sum()), 3)))
                v2, p2 = bsdf.eval_pdf(ctx, si_v, _vec(bwo[valid]))
                v2, p2 = _np(v2), _np(p2)
                ok = np.isfinite(v2).all(axis=-1) & np.isfinite(p2) & (p2 > 0)
                if ok.any():
                    w_ref = v2[ok] / p2[ok][:, None]
                    worst_cons = max(worst_cons,
                                     float(np.max(_rel(p2[ok], bpdf[valid][ok]))),
                                     float(np.max(_rel(weight[valid][ok], w_ref))))
        w_mean = np.where(np.isfinite(weight), weight, 0.0).mean(axis=-1)
        alb, err = float(w_mean.mean()), float(w_mean.std() / math.sqrt(n))
        albedos.append(alb)
        bound = _albedo_bound(case, wi)
        if alb > bound * (1 + 1e-3) + 5 * err + 1e-6:
            failures.append(f"albedo {alb:.4g} +- {err:.2g} > {bound:.4g} at wi={wi.tolist()}")
    bad = _count_nonfinite(*outputs)
    if bad[0]:
        failures.append(f"{bad[0]} NaN/inf outputs")
    if negatives:
        failures.append(f"{negatives} negative outputs")
    if leaks:
        failures.append(f"{leaks} nonzero eval/pdf below the horizon")
    if orphan:
        failures.append(f"{orphan} samples with weight > 0 but pdf = 0")
    if nonunit:
        failures.append(f"{nonunit} sampled directions not unit")
    if worst_cons > TOL_CONSISTENCY:
        failures.append(f"eval/pdf inconsistency {worst_cons:.3g} > {TOL_CONSISTENCY:g}")
    if bad_ref:
        failures.append(f"{bad_ref} evals off the float64 reference (worst {ref_err:.3g} of max)")
    ref_txt = "in ref." if ref_err < 1e-12 else f"ref. +{ref_err:.1e}"
    cons = "delta (eval=pdf=0)" if delta else f"{worst_cons:.1e}, {ref_txt}"
    return _row(case, worst=_worst_finite(*outputs), nonfinite=bad, consistency=cons,
                albedo=f"{albedos[0]:.4f}", failures=failures)


def check_lobe_precision(case: Case) -> dict:
    """Mean of 1 - cos(alpha) of the sampled lobe vs the exact 1 / (p + 2).

    For the normalized lobe (p+1)/(2 pi) cos^p(alpha) in solid angle,
    cos(alpha) = u^(1/(p+1)) with u uniform, so E[cos] = (p+1)/(p+2) and
    E[1 - cos] = 1/(p+2). 1 - cos is measured from the float32 sample as
    |w - axis|^2 / 2 in float64 (exact for unit vectors), so only the sampler's
    own rounding counts. 1 - cos is exponential-like with sd = mean, so the
    tolerance is 1 % + 5 standard errors.
    """
    import drjit as dr
    import mitsuba as mi

    bsdf = _load(case)
    p = float(case.params["exponent"])
    n = case.n
    rng = np.random.default_rng(7)
    u = rng.random((3, n)).astype(np.float32)
    wi = np.array([0.0, 0.0, 1.0])
    si = _si(np.broadcast_to(wi, (n, 3)))
    bs, weight = bsdf.sample(mi.BSDFContext(), si, mi.Float(u[0]), mi.Point2f(u[1], u[2]))
    dr.eval(bs, weight)
    wo, pdf = _np(bs.wo), _np(bs.pdf)
    valid = (pdf > 0) & np.isfinite(wo).all(axis=1)
    failures: list[str] = []
    if case.plugin == "blinnphong":
        h = wo + wi  # the sampled half vector, recovered in float64
        h /= np.linalg.norm(h, axis=1, keepdims=True)
        omc = 0.5 * np.sum((h - wi) ** 2, axis=1)
    elif case.plugin == "glossydielectric":
        t = np.array([0.0, 0.0, -1.0])  # at normal incidence t = -n for every eta
        axis = np.where((wo[:, 2] > 0)[:, None], wi, t)
        omc = 0.5 * np.sum((wo - axis) ** 2, axis=1)
    else:
        omc = 0.5 * np.sum((wo - wi) ** 2, axis=1)
    # per sample: the exact 1 - cos of the uniform that drew it (the lobe inverts
    # cos = u^(1/(p+1)) with u = sample2.x), so the sampler's own rounding shows
    exact_each = -np.expm1(np.log(u[1].astype(np.float64)) / (p + 1.0))[valid]
    omc = omc[valid]
    keep = exact_each > 0
    each = np.abs(omc[keep] - exact_each[keep]) / exact_each[keep]
    each_med = float(np.median(each)) if each.size else NAN
    each_max = float(np.max(each)) if each.size else NAN
    if not each_med <= 1e-5:
        failures.append(f"per-sample 1-cos median rel. error {each_med:.3g}")
    exact = 1.0 / (p + 2.0)
    mean = float(omc.mean()) if omc.size else NAN
    rel = abs(mean - exact) / exact
    tol = 0.01 + 5.0 / math.sqrt(max(omc.size, 1))
    distinct = int(np.unique(omc.astype(np.float32)).size)
    zeros = int(np.count_nonzero(omc == 0))
    if not rel <= tol:
        failures.append(f"mean 1-cos {mean:.6g} vs exact {exact:.6g}: rel. error {rel:.3g}")
    if valid.sum() < 0.9 * n and case.plugin != "glossydielectric":
        failures.append(f"only {int(valid.sum())} of {n} samples valid")
    bad = _count_nonfinite(_np(weight), pdf)
    if bad[0]:
        failures.append(f"{bad[0]} NaN/inf outputs")
    return _row(case, worst=_worst_finite(_np(weight), pdf), nonfinite=bad,
                consistency=f"mean rel. err {rel:.2e}", albedo="n/a", failures=failures,
                notes=[f"E[1-cos]={mean:.6g} exact {exact:.6g}; per sample rel. err median "
                       f"{each_med:.1e} max {each_max:.1e}; {distinct} distinct values, "
                       f"{zeros} exact zeros"])


def check_refuse(case: Case) -> dict:
    """Loading must fail with an error that names the parameter."""
    param = case.inputs["param"]
    failures: list[str] = []
    message = ""
    try:
        spec = _spec(case)
        if case.plugin == "whitted":
            spec = {"type": "scene", "integrator": spec,
                    "sphere": {"type": "sphere"}}
        import mitsuba as mi

        mi.load_dict(spec)
        failures.append("accepted")
    except Exception as exc:  # Mitsuba reports a plugin's error as RuntimeError
        message = str(exc).strip().splitlines()[-1]
        if f"'{param}'" not in message and f'"{param}"' not in message:
            failures.append(f"error does not name '{param}': {message[:120]}")
    notes = [f"refused clearly: {message[-120:]}"] if not failures else []
    return _row(case, worst=0.0, nonfinite=(0, 0), consistency="n/a", albedo="n/a",
                failures=failures, notes=notes)


def check_nan_direction(case: Case) -> dict:
    """NaN / inf components in wi or wo at eval / pdf / eval_pdf give exactly 0."""
    import mitsuba as mi

    bsdf = _load(case)
    good = np.array(_dir_from_cos(0.6))
    bad_dirs = [[NAN, 0, 1], [0, NAN, 0.5], [0, 0, NAN], [NAN, NAN, NAN], [INF, 0, 1],
                [0, 0, INF], [-INF, 0, 0.5], [0, 0, -INF]]
    wi = np.array([good] * len(bad_dirs) + bad_dirs + bad_dirs, dtype=np.float64)
    wo = np.array(bad_dirs + [good] * len(bad_dirs) + bad_dirs, dtype=np.float64)
    ctx = mi.BSDFContext()
    si = _si(wi)
    outs = [_np(bsdf.eval(ctx, si, _vec(wo))), _np(bsdf.pdf(ctx, si, _vec(wo)))]
    v, p = bsdf.eval_pdf(ctx, si, _vec(wo))
    outs += [_np(v), _np(p)]
    failures = []
    bad = _count_nonfinite(*outs)
    nonzero = sum(int(np.count_nonzero(o != 0)) for o in outs)
    if bad[0]:
        failures.append(f"{bad[0]} NaN/inf")
    if nonzero:
        failures.append(f"{nonzero} nonzero values")
    return _row(case, worst=_worst_finite(*outs), nonfinite=bad, consistency="n/a",
                albedo="n/a", failures=failures)


def check_interface(case: Case) -> dict:
    """absorbingdielectric: R, T in [0, 1], R + T = 1, |t| = 1, Snell's eta recovered."""
    import mitsuba as mi

    bsdf = _load(case)
    eta = _eta(case)
    wis = _wi_set("interface", case)
    n = len(wis)
    si = _si(wis)
    u1, u2 = mi.Float(np.full(n, 0.5, np.float32)), mi.Point2f(0.5, 0.5)
    imp = mi.TransportMode.Importance
    bs_r, r = bsdf.sample(mi.BSDFContext(imp, mi.BSDFFlags.All, 0), si, u1, u2)
    bs_t, t = bsdf.sample(mi.BSDFContext(imp, mi.BSDFFlags.All, 1), si, u1, u2)
    r, t = _np(r)[:, 0], _np(t)[:, 0]
    wo_t, eta_t = _np(bs_t.wo), _np(bs_t.eta)
    wo_r = _np(bs_r.wo)
    failures = []
    outs = [r, t, wo_t, wo_r, eta_t]
    bad = _count_nonfinite(*outs)
    if bad[0]:
        failures.append(f"{bad[0]} NaN/inf")
    if np.any((r < 0) | (r > 1) | (t < 0) | (t > 1)):
        failures.append("R or T outside [0, 1]")
    energy = float(np.max(np.abs(r + t - 1.0)))
    if not energy <= TOL_ENERGY:
        failures.append(f"|R + T - 1| = {energy:.3g}")
    r_ref, _ = _fresnel64(wis[:, 2].astype(np.float64), eta)
    crit = np.zeros(n, bool)
    crit[7:] = True  # the critical-angle triple: R jumps within an ulp
    r_err = float(np.max(np.abs(r - r_ref)[~crit], initial=0.0))
    if r_err > 1e-5:
        failures.append(f"R differs from float64 Fresnel by {r_err:.3g}")
    refracts = t > 0
    unit_err = float(np.max(np.abs(np.linalg.norm(wo_t[refracts], axis=1) - 1), initial=0.0))
    if unit_err > TOL_UNIT:
        failures.append(f"| |t| - 1 | = {unit_err:.3g}")
    runit = float(np.max(np.abs(np.linalg.norm(wo_r, axis=1) - 1), initial=0.0))
    if runit > TOL_UNIT:
        failures.append(f"| |r| - 1 | = {runit:.3g}")
    # eta from Snell's law: n_i sin_i = n_t sin_t, eta_it = sin_i / sin_t
    wi64 = _unit(wis.astype(np.float64))
    sin_i = np.hypot(wi64[:, 0], wi64[:, 1])
    sin_t = np.hypot(wo_t[:, 0], wo_t[:, 1]) / np.linalg.norm(wo_t, axis=1).clip(1e-30)
    snell = refracts & (sin_i > 1e-3) & (sin_t > 1e-3)
    eta_rec = sin_i[snell] / sin_t[snell]
    eta_exp = np.where(wis[snell, 2] >= 0, eta, 1.0 / eta)
    eta_err = float(np.max(_rel(eta_rec, eta_exp), initial=0.0))
    eta_ret = float(np.max(_rel(eta_t[refracts], np.where(wis[refracts, 2] >= 0, eta,
                                                           1 / eta)), initial=0.0))
    if eta_err > 2e-5 or eta_ret > 1e-6:
        failures.append(f"Snell eta error {eta_err:.3g}, returned eta error {eta_ret:.3g}")
    # the refracted ray lies in the plane of wi and n, on the other side
    if np.any(wo_t[refracts, 2] * wis[refracts, 2] > 0):
        failures.append("refracted ray on the incident side")
    cons = f"R+T-1 {energy:.1e}, |t|-1 {unit_err:.1e}, eta {eta_err:.1e}"
    return _row(case, worst=_worst_finite(*outs), nonfinite=bad, consistency=cons,
                albedo=f"R+T in [{float((r + t).min()):.7f}, {float((r + t).max()):.7f}]",
                failures=failures)


def _transmission_weights(bsdf, wi: np.ndarray, d: np.ndarray, glossy: bool):
    """(weight, pdf, eval) of the transmitted sample from inside, per lane of ``d``."""
    import mitsuba as mi

    n = len(d)
    si = _si(np.broadcast_to(wi, (n, 3)), d)
    ctx = mi.BSDFContext(mi.TransportMode.Radiance, mi.BSDFFlags.All, 1)
    bs, w = bsdf.sample(ctx, si, mi.Float(np.full(n, 0.5, np.float32)), mi.Point2f(0.5, 0.5))
    ev = bsdf.eval(mi.BSDFContext(), si, bs.wo) if glossy else None
    return _np(w)[:, 0], _np(bs.pdf), (None if ev is None else _np(ev)[:, 0])


_INSIDE_WI = np.array(_dir_from_cos(-0.95))


def check_absorption(case: Case) -> dict:
    """exp(-sigma_a d) on the inside segment: no NaN, exact, inf terminates the path."""
    bsdf = _load(case)
    glossy = case.plugin == "glossydielectric"
    sigma = float(case.params["sigma_a"])
    d = float(case.inputs["d"])
    n = case.n
    w, pdf, ev = _transmission_weights(bsdf, _INSIDE_WI, np.full(n, d), glossy)
    ref_case = Case("ref", case.plugin, "", "", {**case.params, "sigma_a": 0.0})
    w0, _, _ = _transmission_weights(_load(ref_case), _INSIDE_WI, np.full(n, d), glossy)
    tau = 0.0 if (sigma == 0 or d == 0) else float(np.float32(sigma)) * float(np.float32(d))
    expected = math.exp(-tau)
    failures = []
    outs = [w, pdf] + ([ev] if ev is not None else [])
    bad = _count_nonfinite(*outs)
    if bad[0]:
        failures.append(f"{bad[0]} NaN/inf")
    ok0 = w0 > 0
    ratio = w[ok0] / w0[ok0]
    if expected >= F32_TINY:
        err = float(np.max(_rel(ratio, expected), initial=0.0))
        if err > 1e-5:
            failures.append(f"transmittance rel. error {err:.3g} vs exp(-{tau:g})")
    else:
        err = float(np.max(np.abs(ratio - expected), initial=0.0))
        if err > 2 * F32_TINY:
            failures.append(f"transmittance {ratio.max():.3g} where exp(-{tau:g}) underflows")
    if expected == 0.0 and (np.any(w != 0) or np.any(pdf != 0)):
        failures.append("opaque interior: the path is not terminated (weight or pdf != 0)")
    if np.any(w < 0):
        failures.append("negative weight")
    return _row(case, worst=_worst_finite(*outs), nonfinite=bad,
                consistency=f"rel. err {err:.1e}", albedo=f"T={float(np.mean(w)):.4g}",
                failures=failures,
                notes=["terminated: weight = pdf = 0"] if expected == 0.0 else [])


def check_monotone(case: Case) -> dict:
    """Transmittance over a dense sweep of sigma_a * d (d varies per lane) never increases."""
    bsdf = _load(case)
    glossy = case.plugin == "glossydielectric"
    taus = np.unique(np.concatenate([
        [0.0], np.logspace(-12, 6, case.n), np.float32(TAUS[:-1]),
        np.float32([87.3, 87.33655, 103.97, 104.0]), [INF]]).astype(np.float32))
    w, pdf, ev = _transmission_weights(bsdf, _INSIDE_WI, taus.astype(np.float64), glossy)
    failures = []
    outs = [w, pdf] + ([ev] if ev is not None else [])
    bad = _count_nonfinite(*outs)
    if bad[0]:
        failures.append(f"{bad[0]} NaN/inf")
    inc = int(np.count_nonzero(np.diff(w) > 0))
    if inc:
        failures.append(f"transmittance increases at {inc} steps")
    if w[-1] != 0 or pdf[-1] != 0:
        failures.append("tau = inf not terminated")
    return _row(case, worst=_worst_finite(*outs), nonfinite=bad,
                consistency=f"{inc} increases over {len(taus)} taus",
                albedo=f"T(0)={w[0]:.4g}", failures=failures)


# ------------------------------------------------------------------ lights


_LIGHT_POS = (0.3, -0.2, 1.0)


def _light_points(case: Case, rng) -> tuple[np.ndarray, np.ndarray]:
    """(query points, light position), float32; distances from 0 to 1e30."""
    pos = np.array(_LIGHT_POS if case.plugin == "d3dpoint" else (0.0, 0.0, 0.0))
    which = case.inputs.get("points", "all")
    n = case.n
    if which == "at_light":
        return _f32(np.broadcast_to(pos, (n, 3))), _f32(pos)
    dirs = _unit(rng.normal(size=(n, 3)))
    if case.plugin == "d3dspot":
        theta = math.radians(float(case.params.get("theta", 30.0))) / 2
        phi = math.radians(float(case.params.get("phi", 40.0))) / 2
        edge = [[math.sin(a + e), 0.0, math.cos(a + e)] for a in (theta, phi)
                for e in (-1e-3, -1e-6, 0.0, 1e-6, 1e-3)]
        dirs[: len(edge)] = edge
        dirs[len(edge)] = [0, 0, 1]
    if which == "behind":
        dirs[:, 2] = -np.abs(dirs[:, 2])  # the light is above the point: n = +z faces away
    # scene scales 1e-15 .. 1e15 (d^2 stays a normal float32), a few at 1e18, exact 0
    dist = 10.0 ** rng.uniform(-15, 15, n)
    dist[::7] = 1.0
    dist[::11] = 0.0
    dist[5::13] = 1e18
    pts = pos + dirs * dist[:, None]
    if which == "behind":
        pts = pos - dirs * dist[:, None]  # points above the light, normal +z: light behind
    return _f32(pts), _f32(pos)


#: the uncertainty of a float32 cosine to the spot axis (a few ulps of 1)
RHO_ULPS = 4.0 * 2.0**-24


def _spot64(rho: np.ndarray, ci: float, co: float, falloff: float) -> np.ndarray:
    band = ci - co
    with np.errstate(divide="ignore", invalid="ignore"):
        base = np.clip((rho - co) / (band if band > 0 else 1.0), 0.0, 1.0)
        mid = np.ones_like(base) if falloff == 0 else base**falloff
    return np.where(rho > ci, 1.0, np.where(rho <= co, 0.0, mid))


def _light_reference(case: Case, pts: np.ndarray, pos: np.ndarray):
    """(low, high) of intensity * Spot * Atten in float64 from the float32 inputs.

    The interval covers the spot factor over rho +- a few float32 ulps (the spot
    edge and a large falloff make Spot ill-conditioned in rho); the stored cone
    angles are the float32 parameters, as in the plugin. A light at the point
    lights nothing (the direction to it is undefined), so the reference is 0 there.
    """
    from mi_local.emitters._attenuation import cone_cosines

    v = pts.astype(np.float64) - pos.astype(np.float64)
    dist = np.linalg.norm(v, axis=1)
    k = [float(np.float32(x)) for x in str(case.params.get("attenuation", "0, 0, 1")).split(",")]
    with np.errstate(divide="ignore", invalid="ignore"):
        atten = 1.0 / (k[0] + k[1] * dist + k[2] * dist * dist)
    atten = np.where(dist <= float(np.float32(case.params.get("range", INF))), atten, 0.0)
    lo = hi = atten
    spot_lo = np.ones_like(atten)
    if case.plugin == "d3dspot":
        theta = float(np.float32(case.params.get("theta", 30.0)))
        phi = float(np.float32(case.params.get("phi", 40.0)))
        ci, co = (float(np.float32(c)) for c in cone_cosines(theta, phi))
        f = float(case.params.get("falloff", 1.0))
        with np.errstate(divide="ignore", invalid="ignore"):
            rho = v[:, 2] / dist
        spot_lo = _spot64(rho - RHO_ULPS, ci, co, f)
        lo, hi = atten * spot_lo, atten * _spot64(rho + RHO_ULPS, ci, co, f)
    # Each factor is a float32: where Spot itself underflows (< FLT_MIN, a falloff of
    # 1e3 at the cone edge) the product is 0 even if Atten is huge; not compared.
    representable = (spot_lo >= F32_TINY) | (hi == 0)
    return (np.where(dist > 0, lo, 0.0), np.where(dist > 0, hi, 0.0),
            representable & (atten < F32_MAX))


def check_light(case: Case) -> dict:
    """sample_direction: finite, >= 0, exact vs float64, unit d; light x BSDF finite."""
    import drjit as dr
    import mitsuba as mi

    rng = np.random.default_rng(3)
    pts, pos = _light_points(case, rng)
    spec = _spec(case)
    if case.plugin == "d3dpoint":
        spec["position"] = mi.ScalarPoint3f(*pos.tolist())
    light = mi.load_dict(spec)
    n = len(pts)
    it = dr.zeros(mi.SurfaceInteraction3f, n)
    it.p = mi.Point3f(_vec(pts))
    it.n = mi.Normal3f(0, 0, 1)
    it.sh_frame = mi.Frame3f(mi.Vector3f(0, 0, 1))
    it.wi = mi.Vector3f(0, 0, 1)
    ds, value = light.sample_direction(it, mi.Point2f(0.5, 0.5))
    ev = light.eval_direction(it, ds)
    lam = mi.load_dict({"type": "lambert", "reflectance": 1.0})
    f = lam.eval(mi.BSDFContext(), it, it.to_local(ds.d))
    product = _np(value * f)[:, 0]
    value, ev = _np(value)[:, 0], _np(ev)[:, 0]
    d, dist = _np(ds.d), _np(ds.dist)
    lo, hi, representable = _light_reference(case, pts, pos)
    failures = []
    outs = [value, ev, d, dist, product]
    bad = _count_nonfinite(*outs)
    if bad[0]:
        failures.append(f"{bad[0]} NaN/inf (value {int(np.sum(~np.isfinite(value)))}, "
                        f"d {int(np.sum(~np.isfinite(d)))}, light x BSDF "
                        f"{int(np.sum(~np.isfinite(product)))})")
    if np.any(value < 0):
        failures.append("negative value")
    lit = value > 0
    nonunit = int(np.count_nonzero(np.abs(np.linalg.norm(d[lit], axis=1) - 1) > TOL_UNIT))
    if nonunit:
        failures.append(f"{nonunit} non-unit directions")
    # the value must lie in the reference interval (rel. 1e-5) where it is representable
    cmp = ((hi < F32_MAX / 16) & np.isfinite(value) & ((hi == 0) | (lo > 1e-30))
           & representable)
    tol = 1e-5
    with np.errstate(over="ignore", invalid="ignore"):
        below = np.maximum(lo * (1 - tol) - value, 0.0) / np.maximum(lo, 1e-300)
        above = np.maximum(value - hi * (1 + tol), 0.0) / np.maximum(hi, 1e-300)
    above = np.where(hi == 0, np.where(value > 0, 1.0, 0.0), above)
    err = float(np.max(np.where(cmp, np.maximum(below, above), 0.0), initial=0.0))
    if err > 0:
        failures.append(f"value off the float64 reference by {err:.3g} (rel.)")
    overflow = int(np.count_nonzero(hi >= F32_MAX / 16))
    if np.any(_rel(value, ev) > 1e-6):
        failures.append("eval_direction != sample_direction value")
    if case.inputs.get("points") == "behind" and np.any(product != 0):
        failures.append("a light behind the surface contributes")
    if case.inputs.get("points") == "at_light" and np.any(value != 0):
        failures.append(f"light at distance 0 gives {value.max():.3g}, not 0")
    notes = [f"{overflow} points where the exact value exceeds float32"] if overflow else []
    return _row(case, worst=_worst_finite(*outs), nonfinite=bad,
                consistency=f"off ref. interval {err:.1e}", albedo="n/a", failures=failures,
                notes=notes)


# ----------------------------------------------------------------- renders

RENDER_RES = 32
RENDER_SPP = 4
_CAMERAS = {
    "front": ("0, 1.6, 5.5", "0, 0.55, 0"),
    "grazing": ("0, 0.002, 5.5", "0, 0.9, 0"),  # the floor at ~0.02 deg, sphere silhouettes
}


def _preview_scene(case: Case):
    """scenes/material_preview.xml with the case's material, camera and integrator."""
    import mitsuba as mi

    from mi_local.study import scenes

    params = {k: v for k, v in case.params.items() if k != "view_direction"}
    root = ET.fromstring(scenes.scene_xml("material_preview.xml", {"material": params}))
    if "view_direction" in case.params:  # a vector property (scene_xml writes scalars)
        mat = next(el for el in root.iter("bsdf") if el.get("id") == "material")
        ET.SubElement(mat, "vector", name="view_direction",
                      value=", ".join(repr(float(c)) for c in case.params["view_direction"]))
    origin, target = _CAMERAS[case.inputs["camera"]]
    look = root.find("sensor/transform/lookat")
    look.set("origin", origin)
    look.set("target", target)
    integrator = case.inputs.get("integrator", "path")
    if integrator != "path":
        el = root.find("integrator")
        el.set("type", integrator)
        ET.SubElement(el, "rgb", name="ambient", value="0.05")
    folder = scenes.find_scene("material_preview.xml").parent
    resolver = mi.file_resolver()
    if str(folder) not in [str(p) for p in resolver]:
        resolver.prepend(str(folder))
    return mi.load_string(ET.tostring(root, encoding="unicode"),
                          res=str(RENDER_RES), spp=str(RENDER_SPP))


def _render_row(case: Case, image: np.ndarray, extra_fail: Iterable[str] = ()) -> dict:
    failures = list(extra_fail)
    bad = _count_nonfinite(image)
    if bad[0]:
        failures.append(f"{bad[0]} NaN/inf pixel values")
    if np.any(image < 0):
        failures.append("negative pixels")
    fin = image[np.isfinite(image)]
    return _row(case, worst=_worst_finite(image), nonfinite=bad, consistency="n/a",
                albedo=f"mean {float(fin.mean()) if fin.size else NAN:.4g}",
                failures=failures)


def check_render(case: Case) -> dict:
    """The material-preview scene at an extreme setting: no NaN / inf pixel."""
    import drjit as dr
    import mitsuba as mi

    scene = _preview_scene(case)
    img = mi.render(scene, spp=RENDER_SPP, seed=0)
    dr.eval(img)
    return _render_row(case, np.array(img, dtype=np.float64))


def check_render_light_behind(case: Case) -> dict:
    """whitted, shadows off: a d3dpoint under a phong floor must leave the floor black."""
    import drjit as dr
    import mitsuba as mi

    T = mi.ScalarTransform4f
    scene = mi.load_dict({
        "type": "scene",
        "integrator": {"type": "whitted", "shadows": False},
        "sensor": {"type": "perspective", "fov": 60,
                   "to_world": T().look_at(origin=[0, 3, 3], target=[0, 0, 0], up=[0, 1, 0]),
                   "film": {"type": "hdrfilm", "width": RENDER_RES, "height": RENDER_RES},
                   "sampler": {"type": "independent", "sample_count": RENDER_SPP}},
        "floor": {"type": "rectangle", "to_world": T().rotate([1, 0, 0], -90).scale(4),
                  "bsdf": {"type": "phong", "exponent": 1e6}},
        "light": {"type": "d3dpoint", "position": mi.ScalarPoint3f(0, -0.5, 0),
                  "intensity": {"type": "rgb", "value": [100.0, 100.0, 100.0]}},
        "grazing": {"type": "d3dpoint", "position": mi.ScalarPoint3f(0.5, 0.0, 0.2)},
    })
    img = mi.render(scene, spp=RENDER_SPP, seed=0)
    dr.eval(img)
    image = np.array(img, dtype=np.float64)
    extra = ["light behind the floor shows"] if np.any(image[np.isfinite(image)] != 0) else []
    return _render_row(case, image, extra)


def check_render_extreme_lights(case: Case) -> dict:
    """d3dspot / d3dpoint at their extreme settings over a p = 1e6 floor: finite pixels."""
    import drjit as dr
    import mitsuba as mi

    T = mi.ScalarTransform4f
    spot = {"type": "d3dspot", "intensity": {"type": "rgb", "value": [5.0, 5.0, 5.0]}}
    scene = mi.load_dict({
        "type": "scene",
        "integrator": {"type": case.plugin, "max_depth": 4},
        "sensor": {"type": "perspective", "fov": 60,
                   "to_world": T().look_at(origin=[0, 2, 3], target=[0, 0, 0], up=[0, 1, 0]),
                   "film": {"type": "hdrfilm", "width": RENDER_RES, "height": RENDER_RES},
                   "sampler": {"type": "independent", "sample_count": RENDER_SPP}},
        "floor": {"type": "rectangle", "to_world": T().rotate([1, 0, 0], -90).scale(4),
                  "bsdf": {"type": "blinnphong", "exponent": 1e6}},
        "ball": {"type": "sphere", "center": [0.8, 0.5, 0], "radius": 0.5,
                 "bsdf": {"type": "lambert"}},
        "hard": {**spot, "theta": 30.0, "phi": 30.0,
                 "to_world": T().look_at(origin=[-1, 2, 0], target=[-1, 0, 0], up=[0, 0, 1])},
        "wide": {**spot, "theta": 179.0, "phi": 179.999, "falloff": 1e3,
                 "to_world": T().look_at(origin=[1, 1.5, 1], target=[1, 0, 1], up=[0, 0, 1])},
        "on_floor": {"type": "d3dpoint", "position": mi.ScalarPoint3f(0.0, 0.0, 0.0),
                     "intensity": {"type": "rgb", "value": [0.01, 0.01, 0.01]}},
        "tiny_k": {"type": "d3dpoint", "position": mi.ScalarPoint3f(-0.5, 0.3, 0.5),
                   "attenuation": "1e-30, 1e-30, 1e-30",
                   "intensity": {"type": "rgb", "value": [1e-30, 1e-30, 1e-30]}},
        "behind": {"type": "d3dpoint", "position": mi.ScalarPoint3f(0.0, -0.5, 0.0)},
    })
    img = mi.render(scene, spp=RENDER_SPP, seed=0)
    dr.eval(img)
    return _render_row(case, np.array(img, dtype=np.float64))


CHECKS: dict[str, Callable[[Case], dict]] = {
    "bsdf": check_bsdf,
    "lobe_precision": check_lobe_precision,
    "refuse": check_refuse,
    "nan_direction": check_nan_direction,
    "interface": check_interface,
    "absorption": check_absorption,
    "monotone": check_monotone,
    "light": check_light,
    "render": check_render,
    "render_light_behind": check_render_light_behind,
    "render_extreme_lights": check_render_extreme_lights,
}


# ==========================================================================
# Running, printing, writing
# ==========================================================================


#: the package's plugins (other names in the table are Mitsuba built-ins, e.g. ``path``)
MI_LOCAL_PLUGINS = frozenset({"lambert", "phong", "blinnphong", "absorbingdielectric",
                              "glossydielectric", "d3dpoint", "d3dspot", "whitted"})


def available_plugins() -> set[str]:
    """The plugin names that mi_local registers (rows for absent ones are skipped)."""
    import mi_local

    return set(mi_local.register())


def run_case(case: Case) -> dict:
    """Run one case; an exception in the check is a failing row, not a crash."""
    t0 = time.perf_counter()
    try:
        row = CHECKS[case.check](case)
    except Exception as exc:  # a crash is a finding: report it in the row
        row = _row(case, worst=NAN, nonfinite=(0, 0), consistency="n/a", albedo="n/a",
                   failures=[f"crashed: {type(exc).__name__}: {str(exc).splitlines()[-1][:160]}"
                             if str(exc) else f"crashed: {type(exc).__name__}"])
    row["seconds"] = round(time.perf_counter() - t0, 3)
    row["quick"] = case.quick
    return row


def run(quick: bool = False, cases: Sequence[Case] | None = None,
        progress: Callable[[Case, dict], None] | None = None) -> list[dict]:
    """Run the table (only the fast rows with ``quick``); rows of absent plugins are skipped."""
    import mi_local

    mi_local.register()
    have = available_plugins()
    rows = []
    for case in cases if cases is not None else CASES:
        if quick and not case.quick:
            continue
        if case.plugin in MI_LOCAL_PLUGINS and case.plugin not in have:
            continue  # a plugin still being written: its rows wait for it
        row = run_case(case)
        rows.append(row)
        if progress is not None:
            progress(case, row)
    return rows


COLUMNS = ("case", "worst finite", "NaN/inf of N", "pdf/eval consistency", "albedo", "result")


def row_cells(row: dict) -> list[str]:
    """The row as the table's text cells (one per :data:`COLUMNS`)."""
    worst = row["worst_finite"]
    return [
        f"{row['plugin']}: {row['case']}",
        "n/a" if not math.isfinite(worst) else f"{worst:.3g}",
        f"{row['nonfinite']}/{row['n']}",
        str(row["consistency"]),
        str(row["albedo"]),
        ("pass" if row["passed"] else "FAIL") + f" ({row['reason']})",
    ]


def summary(rows: Sequence[dict]) -> str:
    failed = sum(not r["passed"] for r in rows)
    return f"{len(rows)} rows, {len(rows) - failed} pass, {failed} fail"


def format_table(rows: Sequence[dict], width: int = 200) -> str:
    """A fixed-width text table (the last column is cut at ``width``)."""
    cells = [list(COLUMNS)] + [row_cells(r) for r in rows]
    widths = [max(len(c[i]) for c in cells) for i in range(len(COLUMNS) - 1)]
    widths = [min(w, 78) for w in widths]
    lines = []
    for k, c in enumerate(cells):
        parts = [c[i][:widths[i]].ljust(widths[i]) for i in range(len(widths))]
        lines.append("  ".join(parts + [c[-1]])[:width].rstrip())
        if k == 0:
            lines.append("  ".join("-" * w for w in widths) + "  " + "-" * 6)
    lines.append(summary(rows))
    return "\n".join(lines)


def format_markdown(rows: Sequence[dict]) -> str:
    esc = [lambda s: str(s).replace("|", "\\|")][0]
    lines = ["| " + " | ".join(COLUMNS) + " |", "|" + "---|" * len(COLUMNS)]
    for r in rows:
        lines.append("| " + " | ".join(esc(c) for c in row_cells(r)) + " |")
    lines += ["", summary(rows)]
    return "\n".join(lines) + "\n"


def format_csv(rows: Sequence[dict]) -> str:
    keys = ["group", "plugin", "case", "worst_finite", "nonfinite", "n", "consistency",
            "albedo", "passed", "reason", "seconds", "quick"]
    buf = _io.StringIO()
    w = csv.DictWriter(buf, fieldnames=keys, extrasaction="ignore", lineterminator="\n")
    w.writeheader()
    for r in rows:
        w.writerow(r)
    return buf.getvalue()


def _json_safe(x):
    if isinstance(x, float) and not math.isfinite(x):
        return repr(x)
    if isinstance(x, dict):
        return {k: _json_safe(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_json_safe(v) for v in x]
    return x


def write(rows: Sequence[dict], out: str | Path) -> list[Path]:
    """stability.json, .csv and .md under ``out`` (each written atomically)."""
    from mi_local import io

    out = Path(out)
    paths = [out / "stability.json", out / "stability.csv", out / "stability.md"]
    passed = sum(r["passed"] for r in rows)
    doc = {"summary": {"rows": len(rows), "passed": passed, "failed": len(rows) - passed},
           "rows": _json_safe(list(rows))}
    io.write_text(paths[0], json.dumps(doc, indent=1) + "\n")
    io.write_text(paths[1], format_csv(rows))
    io.write_text(paths[2], "# Numerical stability\n\n" + format_markdown(rows))
    return paths


# ==========================================================================
# Command line
# ==========================================================================


def cmd_stability(args) -> int:
    import sys

    def progress(case: Case, row: dict) -> None:
        if not row["passed"] and not args.quiet:
            print(f"FAIL {case.id}: {row['reason']}", file=sys.stderr)

    rows = run(quick=args.quick, progress=progress)
    print(format_table(rows))
    for path in write(rows, args.out):
        if not args.quiet:
            print(path)
    return 0 if all(r["passed"] for r in rows) else 1


def add_stability_command(subparsers) -> None:
    """Register ``mi-local stability [--quick] [--out DIR]``."""
    s = subparsers.add_parser("stability", help="run the numerical-stability table "
                              "(stiff and extreme cases); exit 1 if a row fails")
    s.add_argument("--quick", action="store_true", help="skip the slow rows (the renders)")
    s.add_argument("--out", default="out/stability", help="output folder (default "
                   "out/stability): stability.json, .csv, .md")
    s.add_argument("-q", "--quiet", action="store_true", help="print only the table")
    s.add_argument("--debug", action="store_true", help="show tracebacks")
    s.set_defaults(func=cmd_stability)
