"""The stability table's cases: data only, in report order.

A :class:`Case` names a plugin, its parameters, the inputs of its check (named
direction sets, eta, sigma_a * d, light geometry) and the number of
evaluations N; ``check`` names the function that runs it
(:data:`mi_local.stability.table.CHECKS`). The tables below are grouped as
the report shows them (near-delta lobes, geometry, interfaces, absorption,
dispersion, lights, non-finite input, renders); a sweep over one of the value lists
(:data:`EXPONENTS`, :data:`ETAS`, :data:`TAUS`) gives one case per value.
A new case is one more line in a table here; the generic rows (:func:`_generic`:
directions, NaN and inf parameters, the ends of the declared ranges) come from
each registered plugin's descriptor, with no line to write.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field

INF = math.inf
NAN = math.nan

#: the extreme exponents (inf has its own "refused" rows)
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


def fmt(x: float) -> str:
    """A parameter value as a case name shows it."""
    return "inf" if x == INF else f"{x:.9g}"


# ------------------------------------------------------------- near-delta lobes

_GLOSSY = ("phong", "blinnphong")
LOBE_ONLY = {"diffuse_reflectance": 0.0, "specular_reflectance": 1.0}
_GLASS = {"int_ior": 1.5, "ext_ior": 1.0}
_PRECISION_EXPONENTS = (1e4, 1e6, 1e8)


def _near_delta() -> list[Case]:
    g = "near-delta"
    cases = []
    for plugin in _GLOSSY:
        for p in EXPONENTS:
            cases += [
                Case(f"p={fmt(p)}", plugin, "bsdf", g, {**LOBE_ONLY, "exponent": p},
                     {"wi": "standard"}, 4096),
                Case(f"p={fmt(p)} with diffuse", plugin, "bsdf", g,
                     {"diffuse_reflectance": 0.5, "specular_reflectance": 0.5, "exponent": p},
                     {"wi": "standard"}, 2048),
            ]
        cases += [
            Case("p=1e6 classic", plugin, "bsdf", g,
                 {**LOBE_ONLY, "exponent": 1e6, "normalization": "classic"}, {"wi": "standard"}),
            Case("p=inf", plugin, "refuse", g, {"exponent": INF}, {"param": "exponent"}),
        ]
        cases += [Case(f"sampled 1-cos precision p={fmt(p)}", plugin, "lobe_precision", g,
                       {**LOBE_ONLY, "exponent": p}, {}, 1_000_000) for p in _PRECISION_EXPONENTS]
    cases += [Case(f"p={fmt(p)}", "glossydielectric", "bsdf", g, {"exponent": p, **_GLASS},
                   {"wi": "two_sided"}, 2048) for p in EXPONENTS]
    cases.append(Case("p=inf", "glossydielectric", "refuse", g, {"exponent": INF},
                      {"param": "exponent"}))
    cases += [Case(f"sampled 1-cos precision p={fmt(p)}", "glossydielectric", "lobe_precision", g,
                   {"exponent": p, **_GLASS}, {}, 1_000_000) for p in _PRECISION_EXPONENTS]
    return cases


# --------------------------------------------------------------------- geometry

#: (plugin, parameters, name suffix): the model-specific settings the geometry rows run at
#: (every BSDF runs them at its defaults too: :func:`_generic`)
_GEOMETRY_SETTINGS = [
    ("phong", {"exponent": 30.0}, " p=30"),
    ("phong", {"exponent": 1e6}, " p=1e6"),
    ("blinnphong", {"exponent": 30.0}, " p=30"),
    ("blinnphong", {"exponent": 1e6}, " p=1e6"),
    ("glossydielectric", {"exponent": 30.0, **_GLASS}, " p=30"),
    ("glossydielectric", {"exponent": 1e6, **_GLASS}, " p=1e6"),
]
#: (name, wi set, wo set): the direction sets are defined in :mod:`.inputs`
_GEOMETRY_DIRECTIONS = [
    ("grazing cos_i, cos_o in {1,1e-3,1e-7,0,-1e-7}", "grazing", "grazing"),
    ("wi = -wo (degenerate half vector)", "standard", "minus_wi"),
    ("wi = wo at grazing", "grazing", "same_as_wi"),
    ("wo on the mirror / refracted direction", "standard", "specular"),
    ("unnormalised |w| = 1 +- 1e-6", "unnormalised", "unnormalised_specular"),
    ("directions rounding just above 1", "above_one", "above_one"),
]


def _geometry() -> list[Case]:
    g = "geometry"
    cases = []
    for plugin, params, tag in _GEOMETRY_SETTINGS:
        cases += [Case(name + tag, plugin, "bsdf", g, params, {"wi": wi, "wo": wo}, 512)
                  for name, wi, wo in _GEOMETRY_DIRECTIONS]
        cases.append(Case("NaN / inf direction at eval gives 0" + tag, plugin, "nan_direction",
                          "non-finite", params, {}, 0))
    # At p = 1e12 the lobe is 1e-6 rad wide; what is left after the fix in
    # lobes.one_minus_dot / half_vector is the float32 rounding of |a| and |b|
    # (<= 4 %; it was 77 % before), hence the wider tolerance of these rows.
    for plugin, extra in (("phong", {}), ("blinnphong", {}), ("glossydielectric", _GLASS)):
        cases.append(Case("unnormalised |w| = 1 +- 1e-6 p=1e12", plugin, "bsdf", g,
                          {**extra, "exponent": 1e12},
                          {"wi": "unnormalised", "wo": "unnormalised_specular", "ref_tol": 0.05},
                          512))
    infinite = {"viewer": "infinite"}
    for p in (30.0, 1e6):
        cases += [
            Case(f"infinite viewer, view_direction opposite the normal p={fmt(p)}", "blinnphong",
                 "bsdf", g, {"exponent": p, **infinite, "view_direction": [0, 0, -1]},
                 {"wi": "standard", "wo": "sphere_and_normal"}, 2048),
            Case(f"infinite viewer, grazing view_direction p={fmt(p)}", "blinnphong", "bsdf", g,
                 {"exponent": p, **infinite, "view_direction": [1, 0, -1e-7]},
                 {"wi": "grazing", "wo": "grazing"}, 1024),
        ]
    cases.append(Case("NaN / inf direction at eval gives 0", "absorbingdielectric",
                      "nan_direction", "non-finite", {}, {}, 0))
    return cases


# ------------------------------------------------------------------- interfaces


def _interface() -> list[Case]:
    g = "interface"
    cases = []
    for eta in ETAS:
        for inverse in (False, True) if eta != 1.0 else (False,):
            label = f"eta=1/{fmt(eta)}" if inverse else f"eta={fmt(eta)}"
            params = {"int_ior": 1.0, "ext_ior": eta} if inverse else {"int_ior": eta, "ext_ior": 1.0}
            wi = {"wi": "interface"}
            cases += [
                Case(f"{label}: R+T=1, |t|=1, Snell", "absorbingdielectric", "interface", g,
                     params, wi, 0),
                Case(f"{label} p=1e4", "glossydielectric", "bsdf", g, {**params, "exponent": 1e4},
                     wi, 2048),
                Case(f"{label} samples", "absorbingdielectric", "bsdf", g, params, wi, 1024),
            ]
    return cases


# ------------------------------------------------------------------- absorption


def _absorption() -> list[Case]:
    g = "absorption"
    cases = []
    for plugin, extra in (("absorbingdielectric", {}), ("glossydielectric", {"exponent": 1e3})):
        glass = {**extra, "int_ior": 1.5}
        for tau in TAUS:
            cases.append(Case(f"sigma_a*d={fmt(tau)} (sigma_a={fmt(tau)}, d=1)", plugin,
                              "absorption", g, {**glass, "sigma_a": tau}, {"d": 1.0}, 256))
            if tau not in (0.0, 1.0, INF):  # the same optical depth along a long segment
                cases.append(Case(f"sigma_a*d={fmt(tau)} (sigma_a=1, d={fmt(tau)})", plugin,
                                  "absorption", g, {**glass, "sigma_a": 1.0}, {"d": tau}, 256))
        cases += [
            Case("d=0 with sigma_a=inf", plugin, "absorption", g, {**glass, "sigma_a": INF},
                 {"d": 0.0}, 256),
            Case("sigma_a=inf: path terminated cleanly", plugin, "absorption", g,
                 {**glass, "sigma_a": INF}, {"d": 0.5}, 256),
            Case("transmittance monotone in sigma_a*d", plugin, "monotone", g,
                 {**glass, "sigma_a": 1.0}, {}, 4096),
        ]
    return cases


# ------------------------------------------------------------------- dispersion

#: float32 neighbours of 600 nm (its spacing there is 2^-14 * 1000 / 1024 = 6.1e-5)
_ULP_600 = (599.99994, 600.0, 600.00006)
#: (label, interior index, four wavelengths in nm): run in llvm_ad_spectral
_DISPERSIONS = [
    ("Sellmeier pole: lambda = sqrt(C2) = 600 nm and 1 ulp either side",
     {"int_sellmeier": "1, 0.5, 0, 0.01, 0.36, 0"}, (*_ULP_600, 650.0)),
    ("Sellmeier pole at the range's end: sqrt(C1) = 360 nm",
     {"int_sellmeier": "1, 0, 0, 0.1296, 0, 0"}, (360.0, 360.00003, 361.0, 830.0)),
    ("index below 1: Cauchy 0.8 + 0.004 / l^2 (n 0.81 to 0.83)",
     {"int_cauchy": "0.8, 0.004"}, (400.0, 500.0, 600.0, 700.0)),
    ("index far below 1: Sellmeier B1 = -0.9 (n 0.16 to 0.28)",
     {"int_sellmeier": "-0.9, 0, 0, 0.01, 0, 0"}, (360.0, 450.0, 600.0, 830.0)),
    *[(f"{glass} at the ends of the visible range (360, 830 nm)", {"int_glass": glass},
       (360.0, 830.0, 360.00003, 829.99994)) for glass in ("sf11", "diamond", "water")],
]


def _dispersion() -> list[Case]:
    g = "dispersion"
    # each glass compiles kernels of its own (its coefficients are literals): the quick
    # table keeps the smooth interface's rows and the glossy one's pole
    return [Case(label, plugin, "dispersion", g, {**index, **extra}, {"wavelengths": lams}, 512,
                 quick=plugin == "absorbingdielectric" or i == 0)
            for i, (label, index, lams) in enumerate(_DISPERSIONS)
            for plugin, extra in (("absorbingdielectric", {}),
                                  ("glossydielectric", {"exponent": 1e3}))]


# ----------------------------------------------------------------------- lights

#: label -> the "attenuation" property (k0, k1, k2)
_ATTENUATIONS = {
    "inverse square (0,0,1)": "0, 0, 1",
    "k0 only (1,0,0)": "1, 0, 0",
    "k1 only (0,1,0)": "0, 1, 0",
    "coefficients 1e-30": "1e-30, 1e-30, 1e-30",
    "coefficients 1e30": "1e30, 1e30, 1e30",
    "k2=1e-30 only": "0, 0, 1e-30",
    "k0=1e30, k2=1e-30": "1e30, 0, 1e-30",
}
#: (name, parameters, query points): the rows both lights run
_LIGHT_ROWS = [
    ("light at distance 0 from the point", {}, "at_light", 64),
    ("light at distance 0, k0=1", {"attenuation": "1, 0, 0"}, "at_light", 64),
    ("light behind the surface", {}, "behind", 4096),
    ("range=1e-3", {"range": 1e-3}, None, 4096),
]
#: label -> d3dspot cone parameters
_SPOTS = {
    "theta = phi (hard edge)": {"theta": 30.0, "phi": 30.0},
    "theta = phi = 179.9": {"theta": 179.9, "phi": 179.9},
    "phi near 180 (179.999)": {"theta": 90.0, "phi": 179.999},
    "falloff=0": {"theta": 20.0, "phi": 60.0, "falloff": 0.0},
    "falloff=1e-3": {"theta": 20.0, "phi": 60.0, "falloff": 1e-3},
    "falloff=1e3": {"theta": 20.0, "phi": 60.0, "falloff": 1e3},
    "tiny cone theta=phi=1e-4": {"theta": 1e-4, "phi": 1e-4},
}


def _lights() -> list[Case]:
    g = "lights"
    cases = []
    for plugin in ("d3dpoint", "d3dspot"):
        cases += [Case(f"attenuation {label}", plugin, "light", g, {"attenuation": k}, {}, 4096)
                  for label, k in _ATTENUATIONS.items()]
        cases += [Case(name, plugin, "light", g, params, {"points": pts} if pts else {}, n)
                  for name, params, pts, n in _LIGHT_ROWS]
    cases += [Case(label, "d3dspot", "light", g, params, {}, 4096) for label, params in _SPOTS.items()]
    return cases


# ------------------------------------------------------------- non-finite input

#: (plugin, parameter, value): each must be refused at load time, naming the parameter
_REFUSED = [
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
    ("absorbingdielectric", "int_sellmeier", "1, 0, 0, nan, 0, 0"),
    ("absorbingdielectric", "int_cauchy", "1.5, inf"),
    ("glossydielectric", "int_cauchy", "nan, 0.004"),
    ("d3dpoint", "position", [NAN, 0.0, 0.0]), ("d3dpoint", "intensity", NAN),
    ("d3dpoint", "intensity", INF),
    ("d3dpoint", "attenuation", "nan, 0, 1"), ("d3dpoint", "attenuation", "0, inf, 1"),
    ("d3dpoint", "range", NAN),
    ("d3dspot", "theta", NAN), ("d3dspot", "phi", INF), ("d3dspot", "falloff", NAN),
    ("d3dspot", "falloff", INF), ("d3dspot", "intensity", NAN),
    ("d3dspot", "attenuation", "1, nan, 0"),
    ("whitted", "ambient", NAN), ("whitted", "ambient", INF),
]


def _nonfinite() -> list[Case]:
    return [Case(f"{param}={value} refused", plugin, "refuse", "non-finite", {param: value},
                 {"param": param}) for plugin, param, value in _REFUSED]


# ---------------------------------------------------------------------- renders

#: label -> the material of scenes/material_preview.xml
RENDER_MATERIALS = {
    "phong p=1e6": {"type": "phong", "exponent": 1e6, "specular_reflectance": 0.5},
    "blinnphong p=1e6": {"type": "blinnphong", "exponent": 1e6, "specular_reflectance": 0.5},
    "blinnphong infinite viewer p=1e6": {"type": "blinnphong", "exponent": 1e6,
                                         "viewer": "infinite", "view_direction": [0.0, -1.0, 0.0]},
    "absorbingdielectric sigma_a=1e6": {"type": "absorbingdielectric", "sigma_a": 1e6},
    "absorbingdielectric sigma_a=inf": {"type": "absorbingdielectric", "sigma_a": INF},
    "glossydielectric p=1e6 sigma_a=1e6": {"type": "glossydielectric", "exponent": 1e6,
                                           "sigma_a": 1e6},
}
#: the materials also rendered under whitted
_WHITTED_MATERIALS = ("phong p=1e6", "absorbingdielectric sigma_a=1e6",
                      "glossydielectric p=1e6 sigma_a=1e6")


def _renders() -> list[Case]:
    g = "render"
    cases = [Case(f"material_preview {label}, {camera} camera", mat["type"], "render", g, mat,
                  {"camera": camera, "integrator": "path"}, 0, quick=False)
             for label, mat in RENDER_MATERIALS.items() for camera in ("front", "grazing")]
    cases += [Case(f"material_preview {label}, grazing camera", "whitted", "render", g,
                   RENDER_MATERIALS[label], {"camera": "grazing", "integrator": "whitted"}, 0,
                   quick=False) for label in _WHITTED_MATERIALS]
    cases.append(Case("d3dpoint behind a floor, shadows off: black", "whitted",
                      "render_light_behind", g, {}, {}, 0, quick=False))
    cases += [Case(f"extreme lights under {integrator}: hard-edged and 180-degree spots, a point "
                   "on the floor, k=1e-30", integrator, "render_extreme_lights", g, {}, {}, 0,
                   quick=False) for integrator in ("whitted", "path")]
    return cases


# ------------------------------------------------ every plugin, from its descriptor

#: a float parameter unbounded above is run at this value (and at its minimum)
LARGE = 1e6


def _extremes(p) -> list[float]:
    """The ends of a parameter's declared range (a strict minimum excluded; LARGE for
    a float without a maximum)."""
    lo, hi = p.bounds()
    values = [] if lo is None or p.strict else [float(lo)]
    if hi is not None:
        values.append(float(hi))
    elif p.kind == "float":
        values.append(LARGE)
    return values


def _generic() -> list[Case]:
    """Rows no plugin writes: a BSDF's geometry rows and NaN directions at its defaults
    and at the ends of its parameters' ranges; every plugin's NaN (and inf, where its
    descriptor refuses it) in each number or texture parameter, refused naming it."""
    from mi_local.registry import plugin_classes

    cases = []
    for cls in plugin_classes():
        declared = [p for p in cls.PARAMS if p.xml and not p.optional]
        if cls.KIND == "bsdf":
            cases += [Case(name, cls.NAME, "bsdf", "geometry", {}, {"wi": wi, "wo": wo}, 512)
                      for name, wi, wo in _GEOMETRY_DIRECTIONS]
            cases.append(Case("NaN / inf direction at eval gives 0", cls.NAME, "nan_direction",
                              "non-finite", {}, {}, 0))
            cases += [Case(f"{p.name}={fmt(v)} (end of its declared range)", cls.NAME, "bsdf",
                           "geometry", {p.name: v}, {}, 512)
                      for p in declared if p.kind in ("float", "texture") and not p.custom
                      for v in _extremes(p)]
        numbers = [p for p in declared if p.kind in ("float", "texture", "spectrum")]
        cases += [Case(f"{p.name}={v} refused", cls.NAME, "refuse", "non-finite", {p.name: v},
                       {"param": p.name})
                  for p in numbers for v in ([NAN] if p.allow_inf else [NAN, INF])]
    return cases


def _content(case: Case, defaults: Mapping) -> str:
    """What a row computes: its check, its parameters with the plugin's defaults filled
    in, its inputs and N (two rows of one content are one row)."""
    params = {**defaults.get(case.plugin, {}), **case.params}
    return repr((case.plugin, case.check, sorted(params.items(), key=str),
                 sorted(case.inputs.items(), key=str), case.n))


def build_cases() -> list[Case]:
    """The whole table, in report order; a generic row that a table above also writes
    (by name, or by content: ``phong`` at its defaults is the p=30 row) appears once,
    as that table's row."""
    from mi_local.registry import plugin_classes

    defaults = {cls.NAME: {p.name: p.default for p in cls.PARAMS if p.xml}
                for cls in plugin_classes()}
    ordered = _near_delta() + _geometry() + _interface() + _absorption() + _dispersion() \
        + _lights() + _nonfinite() + _generic() + _renders()
    seen: set[str] = set()
    unique = []
    for case in ordered:
        keys = {case.id, _content(case, defaults)}
        if not keys & seen:
            seen |= keys
            unique.append(case)
    return unique


CASES: list[Case] = build_cases()
