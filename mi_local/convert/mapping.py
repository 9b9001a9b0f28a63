"""One MTL material -> a faithful (empirical) and a physical Mitsuba material.

The MTL equations (Wavefront's spec) in terms of a light of intensity I_j:

* illum 1: Kd (N.L_j) I_j;
* illum 2: Kd (N.L_j) I_j + Ks (N.H_j)^Ns I_j ("Blinn's interpretation of Phong's
  specular model": the half vector, no normalization, no N.L on the highlight);
* illum 3, 5 (and 8): a ray-traced mirror weighted by Ks; illum 4, 6, 7, 9: glass
  of index Ni, the transmitted light filtered by Tf.

Mitsuba's ``eval`` returns f cos(theta_o), and a point light of intensity I at
distance r gives L = eval * I / r^2. ``lambert`` (k_d / pi) and ``blinnphong``
with ``normalization="classic"`` (eval = (k_d cos_o + k_s cos_h^p) / pi) are
therefore the MTL formulas exactly, with I_j = I / (pi r^2): the one convention
that makes Lambert's k_d an albedo. The faithful targets are these (tested in
``tests/test_convert.py``).

The physical targets are Mitsuba built-ins only:

* illum 2: the classic lobe, f = Ks cos_h^Ns / (pi cos_o), is ``blinnphong``'s
  ``energy`` lobe with k_s' = Ks 8 / (Ns + 8) divided by cos_o (equal where
  cos_o = 1); that normalized lobe is what the exponent-to-alpha rules map to
  a microfacet lobe of F = 1. The 1 / cos_o that remains (more highlight at
  grazing view) is part of the measured error. So Kd = 0 gives ``roughconductor``
  (``material="none"``, specular_reflectance k_s'); Kd > 0 gives
  ``roughplastic`` with Kd and an index whose normal-incidence Fresnel
  reflectance is max(k_s') (F0 = ((n - 1) / (n + 1))^2), its colour
  k_s' / max(k_s') (at most 1, as a reflectance must be) in
  specular_reflectance: a coloured Ks is exact at normal incidence, and its
  Fresnel curve follows the brightest channel (the preview measures it);
* the PBR extension (Pr, Pm, ...): ``principled`` on both sides (Ni > 1 as
  ``eta``, else mean(Ks) as ``specular``, as Blender's importer reads them);
* glass: ``dielectric`` (int_ior Ni, specular_transmittance Tf) on both sides;
* mirrors: ``conductor`` (``material="none"``, specular_reflectance Ks).

Every value is checked against what the target takes before it is written: a
reflectance colour above 1 is clamped, a principled fraction above 1 is 1, each
with a ``FILE:LINE`` warning. Odd input that exporters write, each warned:
``Ns`` below 1 with a highlight is no highlight (3ds Max writes its specular
colour in Ks with the highlight off; Blender's importer reads Ns 0 as roughness
1, a highlight that the classic lobe at Ns 0, reflecting up to 2 Ks, cannot
match); ``illum 9`` with d < 1 is an alpha-blended surface (Blender's exporter
writes it so), not glass; d 0 (or Tr 1) makes the material invisible, as the
spec says.

The exponent-to-alpha rules (``--mapping``), where Ns is a half-vector exponent:

* ``fit`` (default): the report's BRDF-space fit of the energy-normalized
  ``blinnphong`` to Beckmann (``exponent_alpha.json``, made by
  ``python -m mi_local.convert.fit_table``), log-log interpolated;
* ``walter``: Walter et al. 2007, Beckmann alpha = sqrt(2 / (Ns + 2));
* ``blender``: Blender's OBJ importer, roughness = 1 - sqrt(Ns / 1000) (Ns clamped
  to 0..1000), alpha = roughness^2 (as Blender's Principled BSDF squares it), GGX.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field
from functools import cache
from pathlib import Path

import numpy as np

from mi_local.convert import textures
from mi_local.convert.mtl import Material
from mi_local.convert.text import Statement, Warn

RULES = ("fit", "walter", "blender")
GLASS, MIRROR = (4, 6, 7, 9), (3, 5, 8)
PBR = ("Pr", "Pm", "Ps", "Pc", "Pcr", "aniso", "anisor")
PBR_MAPS = ("map_Pr", "map_Pm", "map_Ps", "map_Pc", "map_Pcr", "map_aniso", "map_anisor")
DEFAULT_KD = 0.8  # Kd absent (Blender's default grey)
DEFAULT_NS = 1.0  # Ns absent (tinyobjloader's default)
MIN_ALPHA = 1e-3  # roughness below this is rounded up (alpha 0 is a mirror, refused)
TABLE = Path(__file__).with_name("exponent_alpha.json")


@cache
def _table() -> dict:
    return json.loads(TABLE.read_text())


def rule_alpha(ns: np.ndarray | float, rule: str) -> tuple[np.ndarray, str]:
    """(alpha, distribution) of an exponent (or an array of them) under ``rule``."""
    p = np.maximum(np.asarray(ns, dtype=float), 0.0)
    if rule == "fit":
        t = _table()
        a = np.exp(np.interp(np.log(np.maximum(p, 1e-6)), np.log(t["p"]),
                             np.log(t["alpha"]["beckmann"])))
        dist = "beckmann"
    elif rule == "walter":
        from mi_local import lobes  # Walter's formula lives there (it imports mitsuba)

        a, dist = lobes.walter_alpha(p), "beckmann"
    elif rule == "blender":
        a, dist = (1.0 - np.sqrt(np.clip(p, 0.0, 1000.0) / 1000.0)) ** 2, "ggx"
    else:
        raise ValueError(f"unknown mapping {rule!r} (one of {', '.join(RULES)})")
    return np.clip(a, MIN_ALPHA, 1.0), dist


def fresnel_ior(f0: float) -> float:
    """The index whose normal-incidence Fresnel reflectance is ``f0`` (from air)."""
    s = math.sqrt(min(max(f0, 1e-4), 0.8))
    return (1.0 + s) / (1.0 - s)


@dataclass
class Converted:
    name: str
    source: list[dict]
    faithful: dict
    physical: dict
    emitter: dict | None = None
    unmapped: list[dict] = field(default_factory=list)
    notes: list[str] = field(default_factory=list)
    mapping: dict = field(default_factory=dict)
    invisible: bool = False  # opacity 0: nothing of it is seen (no preview measures it)

    def faithful_kind(self) -> str:
        spec = self.faithful
        while spec.get("type") in ("twosided", "mask", "bumpmap", "normalmap"):
            spec = spec["bsdf"]
        return spec.get("type", "")

    def drop(self, stmt: Statement | None, why: str) -> None:
        entry = {**stmt.record(), "why": why} if stmt is not None else None
        if entry is not None and entry not in self.unmapped:
            self.unmapped.append(entry)


#: colours that Mitsuba's targets take as reflectances (each component in [0, 1])
REFLECTANCES = ("Kd", "Ks", "Tf", "Kt")


class _Reader:
    """A material's values, each read once, with the warnings and unmapped entries."""

    def __init__(self, mat: Material, out: Converted, warn: Warn):
        self.mat, self.out, self.warn = mat, out, warn
        self.warned: set[str] = set()

    def once(self, stmt: Statement, message: str) -> None:
        if stmt.at not in self.warned:
            self.warned.add(stmt.at)
            self.warn(f"{stmt.at}: {message}")

    def rgb(self, key: str, default=None):
        v = self.mat.numbers.get(key)
        if v is None:
            return default
        rgb = [v[0]] * 3 if len(v) == 1 else list(v)
        if key in REFLECTANCES and max(rgb) > 1.0:
            stmt = self.mat.values[key]
            rgb = [min(c, 1.0) for c in rgb]
            self.once(stmt, f"{stmt.text}: above 1, which a reflectance cannot be (Mitsuba "
                      f"refuses it); clamped to {' '.join(f'{c:g}' for c in rgb)}")
        return rgb

    def fraction(self, key: str):
        """A scalar that the target takes in [0, 1] (principled's), clamped with a warning."""
        value = self.scalar(key, None)
        if value is not None and value > 1.0:
            stmt = self.mat.values[key]
            self.once(stmt, f"{stmt.text}: above 1, the most principled takes; 1 is used")
            value = 1.0
        return value

    def scalar(self, key: str, default=None, minimum: float = 0.0):
        v = self.mat.numbers.get(key)
        if v is None:
            return default
        if v[0] < minimum:
            stmt = self.mat.values[key]
            self.warn(f"{stmt.at}: {stmt.text}: below {minimum:g}; {minimum:g} is used")
            self.out.drop(stmt, f"below {minimum:g}; {minimum:g} is used")
            return minimum
        return v[0]


def _is_pbr(mat: Material) -> bool:
    return any(k in mat.values for k in PBR) or any(k in mat.textures for k in PBR_MAPS)


def _opacity(r: _Reader) -> float | None:
    """The constant opacity: d, else 1 - Tr (d wins, as in tinyobjloader); None if neither."""
    d, tr = r.scalar("d", None), r.scalar("Tr", None)
    if d is not None:
        return min(d, 1.0)
    return None if tr is None else 1.0 - min(tr, 1.0)


def _pbr_specular(mat: Material, out: Converted, r: _Reader, spec: dict, ks) -> None:
    """principled's Fresnel strength: eta from Ni (> 1), else specular from mean(Ks), as
    Blender's importer reads Ks as the Specular (IOR level) and Ni as the IOR; Mitsuba
    takes one of the two (they set the same Fresnel reflectance)."""
    ni = mat.numbers.get("Ni", [0.0])[0]
    if ni > 1.0:
        spec["eta"] = ni
        if "Ks" in mat.values:
            out.drop(mat.values["Ks"], "principled takes eta or specular, not both (the "
                     "same Fresnel reflectance): Ni gives eta")
    else:
        if "Ni" in mat.values:
            out.drop(mat.values["Ni"], "an index of 1 or below gives principled no Fresnel "
                     "reflection: Ks (or principled's default) gives specular instead")
        if "Ks" in mat.values:
            spec["specular"] = float(np.mean(ks))


def _nonzero(rgb) -> bool:
    return rgb is not None and max(rgb) > 0.0


def _lost(mat: Material, out: Converted, keys, why: str) -> None:
    """Record the statements among ``keys`` as unmapped, but not a colour that is 0
    (nothing is lost by dropping Kd 0 0 0)."""
    for key in keys:
        if key in mat.textures:
            out.drop(mat.textures[key].stmt, why)
        elif key in mat.values and (key not in ("Kd", "Ks") or max(mat.numbers[key]) > 0):
            out.drop(mat.values[key], why)


def convert_material(mat: Material, rule: str, bake: textures.Baker, warn: Warn) -> Converted:
    """The two targets of one material, with what could not be mapped."""
    out = Converted(mat.name, [s.record() for s in mat.read()], {}, {})
    r = _Reader(mat, out, warn)
    v, tex = mat.values, mat.textures
    for stmt in mat.unknown:
        out.drop(stmt, "not an MTL statement this converter knows")
    for stmt, why in mat.ignored:
        out.drop(stmt, why)
    kd = r.rgb("Kd", [DEFAULT_KD] * 3)
    ks = r.rgb("Ks", [0.0] * 3)
    ns = r.scalar("Ns", DEFAULT_NS)
    illum = r.scalar("illum", None)
    if illum is not None and (illum != int(illum) or not 0 <= illum <= 10):
        warn(f"{v['illum'].at}: illum {illum:g} is not 0..10; read as illum 2")
        out.drop(v["illum"], "not an illumination model 0..10; read as 2")
        illum = 2
    illum = int(illum) if illum is not None else (2 if _nonzero(ks) or "map_Ks" in tex else 1)
    opacity = _opacity(r)
    if illum == 9 and opacity is not None and opacity < 1.0:
        stmt = v.get("d") or v["Tr"]
        warn(f"{v['illum'].at}: illum 9 with {stmt.text} ({stmt.at}): read as an alpha-blended "
             "surface (Blender's exporter writes illum 9 for any non-metal with alpha < 1), "
             "not as glass: the illum 2 model, masked by the opacity")
        out.drop(v["illum"], f"illum 9 with {stmt.text}: an alpha-blended surface, read as "
                 "illum 2 under a mask (Blender's meaning), not glass")
        illum = 2
        out.notes.append("illum 9 with d < 1: alpha-blended (as Blender writes it), not glass")
    highlight = _nonzero(ks) or "map_Ks" in tex
    if illum == 2 and highlight and ns < 1.0 and "Ns" in v and not _is_pbr(mat):
        warn(f"{v['Ns'].at}: {v['Ns'].text} with a highlight (Ks): an exponent below 1 "
             "spreads the classic lobe over the hemisphere (it reflects up to 2 Ks, more "
             "than it receives); read as no highlight, as 3ds Max exporters mean it "
             "(their Ks is the specular colour, written even where the highlight is off)")
        _lost(mat, out, ("Ks", "Ns", "map_Ks", "map_Ns"), f"{v['Ns'].text}: no highlight "
              "(an exponent below 1 is no Blinn-Phong highlight); diffuse only")
        ks, illum = [0.0] * 3, 1
        out.notes.append("Ns below 1 with Ks: read as no highlight (diffuse); Blender's "
                         "importer reads it as roughness 1, which the classic lobe at Ns 0 "
                         "(reflecting up to 2 Ks) is not")
    for key, why in (("Ka", "Mitsuba has no ambient term: light comes from the emitters "
                      "(mi_local's whitted integrator has one ambient for the whole scene, "
                      "not one per material)"),
                     ("map_Ka", "Mitsuba has no ambient term"),
                     ("sharpness", "reflection-map sharpness: Mitsuba traces reflections"),
                     ("refl", "reflection maps: Mitsuba traces reflections instead"),
                     ("disp", "displacement is not converted (Mitsuba has no displacement)"),
                     ("decal", "decals are not converted"),
                     ("map_Ni", "Mitsuba's dielectric takes a scalar index"),
                     ("map_Tf", "the transmittance filter is taken as a constant")):
        if key in v or key in tex:
            if key == "Ka" and max(r.rgb("Ka", [0.0])) > 1.0:
                why += " (Ka above 1: if this material is meant to glow, give it Ke)"
            out.drop(v.get(key) or tex[key].stmt, why)

    def texture(key: str, **kw) -> dict | None:
        return bake.spec(tex[key], out, **kw) if key in tex else None

    # diffuse colour: map_Kd multiplies Kd (baked into the texture when Kd != 1)
    kd_value = kd
    if "map_Kd" in tex:
        kd_value = texture("map_Kd", factor=kd if "Kd" in v else None) or kd
    is_pbr = _is_pbr(mat)
    if illum == 0:
        out.drop(v.get("illum"), "illum 0 (colour without lighting) has no Mitsuba "
                 "counterpart; shaded as illum 1")
        illum = 1
    if is_pbr:
        spec = {"type": "principled", "base_color": kd_value}
        for key, name, tkey in (("Pr", "roughness", "map_Pr"), ("Pm", "metallic", "map_Pm"),
                                ("Ps", "sheen", None), ("Pc", "clearcoat", None),
                                ("aniso", "anisotropic", None)):
            value = r.fraction(key)
            if value is not None:
                spec[name] = value
            t = texture(tkey, scalar=True, clip=(0.0, 1.0)) if tkey and tkey in tex else None
            if t is not None:
                spec[name] = t
        pcr = r.fraction("Pcr")
        if pcr is not None:
            spec["clearcoat_gloss"] = 1.0 - pcr
        _pbr_specular(mat, out, r, spec, ks)
        for key in ("anisor", "map_Ps", "map_Pc", "map_Pcr", "map_aniso", "map_anisor"):
            if key in v or key in tex:
                out.drop(v.get(key) or tex[key].stmt, "principled has no such parameter "
                         "(anisotropy rotation, or a texture of a scalar parameter)")
        _lost(mat, out, ("Ns", "map_Ks", "map_Ns"), "a PBR material: the principled "
              "parameters replace the Phong highlight")
        out.faithful, out.physical = spec, dict(spec)
        out.notes.append("PBR extension: principled on both sides")
    elif illum in GLASS:
        ni = r.scalar("Ni", 1.5, minimum=1.0)
        tf = r.rgb("Tf", None) or r.rgb("Kt", None)
        spec = {"type": "dielectric", "int_ior": ni}
        if tf is not None:
            spec["specular_transmittance"] = [min(c, 1.0) for c in tf]
        out.faithful, out.physical = spec, dict(spec)
        _lost(mat, out, ("Kd", "Ks", "Ns", "map_Kd", "map_Ks", "map_Ns"), f"glass (illum "
              f"{illum}): the smooth dielectric has no diffuse or Phong term")
        out.notes.append(f"illum {illum}: glass, dielectric on both sides")
    elif illum in MIRROR:
        ks_value = texture("map_Ks", factor=ks if "Ks" in v else None) or ks
        spec = {"type": "conductor", "material": "none", "specular_reflectance": ks_value}
        out.faithful, out.physical = spec, dict(spec)
        _lost(mat, out, ("Kd", "Ns", "map_Kd", "map_Ns"), f"a mirror (illum {illum}): the "
              "conductor has no diffuse term or highlight")
        out.notes.append(f"illum {illum}: mirror, conductor on both sides")
    elif illum == 1 or not (_nonzero(ks) or "map_Ks" in tex):
        out.faithful = {"type": "lambert", "reflectance": kd_value}
        out.physical = {"type": "diffuse", "reflectance": kd_value}
        if illum == 1 and (_nonzero(ks) or "map_Ks" in tex):
            _lost(mat, out, ("Ks", "Ns", "map_Ks", "map_Ns"), "illum 1 has no highlight")
    else:
        _blinn_phong(mat, out, r, rule, bake, kd, kd_value, ks, ns, illum)
    _wrap(mat, out, r, bake)
    _unused(mat, out, illum, is_pbr)
    ke = r.rgb("Ke", None)
    radiance = texture("map_Ke", factor=ke) if "map_Ke" in tex else None
    if radiance is not None or _nonzero(ke):
        out.emitter = {"type": "area", "radiance": radiance or ke}
    return out


#: what each family reads besides the statements every material reads (USED)
USED = {"illum", "Ke", "map_Ke", "d", "Tr", "map_d", "bump", "map_bump", "norm"}
READS = {"pbr": {"Kd", "map_Kd", *PBR, "map_Pr", "map_Pm", "Ks", "Ni"},
         "glass": {"Ni", "Tf", "Kt"},
         "mirror": {"Ks", "map_Ks"}, "diffuse": {"Kd", "map_Kd"},
         "blinnphong": {"Kd", "Ks", "Ns", "map_Kd", "map_Ks", "map_Ns"}}


def _unused(mat: Material, out: Converted, illum: int, is_pbr: bool) -> None:
    """The safety net: a statement that the material's family does not read is listed
    in ``unmapped`` (unless it already is, or carries nothing: a colour of 0, or Ns
    without a highlight)."""
    family = ("pbr" if is_pbr else "glass" if illum in GLASS else "mirror" if illum in MIRROR
              else "diffuse" if out.faithful_kind() == "lambert" else "blinnphong")
    listed = {u["at"] for u in out.unmapped}
    no_highlight = family == "diffuse"
    for key, stmt in [*mat.values.items(), *((k, t.stmt) for k, t in mat.textures.items())]:
        if key in USED or key in READS[family] or stmt.at in listed:
            continue
        if key in ("Kd", "Ks", "Tf", "Kt") and not max(mat.numbers.get(key, [1.0])) > 0:
            continue
        if key == "Ns" and no_highlight:
            continue
        out.drop(stmt, f"not read by this material's model ({family}, illum {illum})")


def _blinn_phong(mat, out, r, rule, bake, kd, kd_value, ks, ns, illum) -> None:
    v, tex = mat.values, mat.textures
    if illum not in (2,):
        out.drop(v.get("illum"), f"illum {illum} is read as illum 2 (Blinn-Phong)")
    ks_value = ks
    if "map_Ks" in tex:
        ks_value = bake.spec(tex["map_Ks"], out, factor=ks if "Ks" in v else None) or ks
    exponent = ns
    if "map_Ns" in tex:
        exponent = bake.spec(tex["map_Ns"], out, scalar=True, factor=[ns] * 3) or ns
    out.faithful = {"type": "blinnphong", "normalization": "classic", "diffuse_reflectance":
                    kd_value if _nonzero(kd) or "map_Kd" in tex else 0.0,
                    "specular_reflectance": ks_value, "exponent": exponent}
    alpha, dist = rule_alpha(ns, rule)
    scale = 8.0 / (ns + 8.0)
    ksp = [c * scale for c in ks]
    out.mapping = {"rule": rule, "Ns": ns, "alpha": float(alpha), "distribution": dist,
                   "specular_scale": scale}
    alpha_value = float(alpha)
    if "map_Ns" in tex and tex["map_Ns"].path is not None:
        alpha_value = bake.spec(tex["map_Ns"], out, scalar=True, factor=[ns] * 3,
                                apply=lambda p: rule_alpha(p, rule)[0], quiet=True) or alpha_value
    if not (_nonzero(kd) or "map_Kd" in tex):
        spec_ks = ksp
        if "map_Ks" in tex:
            spec_ks = bake.spec(tex["map_Ks"], out, factor=ksp, quiet=True) or ksp
        out.physical = {"type": "roughconductor", "material": "none", "distribution": dist,
                        "alpha": alpha_value, "specular_reflectance": spec_ks}
    else:
        # the index from the brightest channel and the colour as specular_reflectance
        # ks' / max(ks') <= 1 (what a reflectance may be): F0 * tint = ks' exactly at
        # normal incidence; the Fresnel curve's rise and the diffuse's (1 - F) follow
        # the brightest channel, the approximation the preview measures
        f0 = float(max(ksp))
        ior = fresnel_ior(f0)
        out.mapping.update({"F0": f0, "int_ior": ior})
        out.physical = {"type": "roughplastic", "distribution": dist, "alpha": float(alpha),
                        "int_ior": ior, "diffuse_reflectance": kd_value}
        tint = [c / f0 for c in ksp] if f0 > 0 else [1.0] * 3
        if max(abs(c - 1.0) for c in tint) > 1e-9:  # a coloured highlight
            out.physical["specular_reflectance"] = tint
            out.mapping["specular_tint"] = tint
            out.notes.append("coloured Ks: roughplastic's index from the brightest channel "
                             "of Ks 8 / (Ns + 8), its colour (each channel over the "
                             "brightest) in specular_reflectance: exact at normal incidence, "
                             "approximate in the Fresnel curve (measured in error)")
        if not isinstance(alpha_value, float):
            out.drop(tex["map_Ns"].stmt, "roughplastic's alpha is a scalar: the physical "
                     "side uses Ns (the empirical side keeps the texture)")
        if "map_Ks" in tex:
            out.drop(tex["map_Ks"].stmt, "roughplastic's specular strength is its index: "
                     "the physical side uses Ks (the empirical side keeps the texture)")


def _bump_scale(ref, r: _Reader) -> float | None:
    """``-bm``'s value; None (warned once) when it is absent or not a finite number."""
    value = ref.options.get("-bm", (None,))[0]
    if value is None:
        return None
    try:
        scale = float(value)
    except ValueError:
        scale = math.nan
    if not math.isfinite(scale):
        r.once(ref.stmt, f"-bm {value}: not a finite number; the bump scale 1 is used")
        return None
    return scale


def _wrap(mat: Material, out: Converted, r: _Reader, bake) -> None:
    """Opacity (mask), bump and normal maps, and two-sidedness around both targets."""
    v, tex = mat.values, mat.textures
    opacity = _opacity(r)
    if "d" in v and "Tr" in v:
        out.drop(v["Tr"], f"d is given too ({v['d'].at}); d is used, as tinyobjloader does")
    glass = out.faithful["type"] == "dielectric"
    if opacity == 0.0:  # the spec's reading: fully dissolved
        stmt = v.get("d") or v["Tr"]
        if glass:
            r.warn(f"{stmt.at}: {stmt.text} on glass: ignored (glass is not masked; it is "
                   "transparent by its illum)")
        else:
            r.warn(f"{stmt.at}: {stmt.text}: fully dissolved, the material is invisible"
                   f"{' (map_d is multiplied by 0)' if 'map_d' in tex else ''}; if the "
                   "exporter meant opaque, write d 1")
            out.notes.append(f"invisible: {stmt.text} ({stmt.at}) makes the material fully "
                             "transparent")
            out.invisible = True
    if "map_d" in tex:
        opacity = bake.spec(tex["map_d"], out, scalar=True,
                            factor=[opacity] * 3 if opacity not in (None, 1.0) else None) or opacity
    if "map_Tr" in tex:
        out.drop(tex["map_Tr"].stmt, "use map_d for opacity textures")
    bump = tex.get("map_bump") or tex.get("bump")
    # Blender writes (and its importer reads) map_Bump as a tangent-space normal map; the
    # spec, assimp and older exporters mean a height map: the image decides
    normal_bump = bump is not None and "norm" not in tex and bake.readable(bump, out) and \
        bake.image(bump.path).normal_map
    if normal_bump:
        out.notes.append(f"{bump.stmt.keyword} {bump.name} ({bump.stmt.at}): its image is a "
                         "tangent-space normal map (mean RGB near 0.5 0.5 1), as Blender "
                         "writes map_Bump: a normalmap, not a bumpmap")
        if _bump_scale(bump, r) not in (None, 1.0):
            out.drop(bump.stmt, "-bm: Mitsuba's normalmap has no strength; ignored")
    elif bump is not None and bump.stmt.keyword == "map_Bump" and bake.readable(bump, out):
        out.notes.append(f"map_Bump {bump.name} ({bump.stmt.at}): a height map (bumpmap), as "
                         "the spec and assimp read it; Blender's importer would read "
                         "map_Bump as a normal map, but this image is not one")
    for side in ("faithful", "physical"):
        spec = getattr(out, side)
        if bump is not None and not normal_bump:
            t = bake.spec(bump, out, scalar=True, quiet=side == "physical")
            if t is not None:
                bm = _bump_scale(bump, r)
                spec = {"type": "bumpmap", "texture": t, "bsdf": spec,
                        **({"scale": bm} if bm is not None else {})}
        normal_ref = bump if normal_bump else tex.get("norm")
        if normal_ref is not None:
            t = bake.spec(normal_ref, out, normal=True, quiet=side == "physical")
            if t is not None:
                spec = {"type": "normalmap", "normalmap": t, "bsdf": spec}
        if not glass:  # OBJ faces seldom agree on a side: shade both, as viewers do
            spec = {"type": "twosided", "bsdf": spec}
        if opacity is not None and (not isinstance(opacity, float) or opacity < 1.0):
            if glass:
                out.drop(v.get("d") or v.get("Tr"), "glass is not masked: it is transparent")
            else:
                spec = {"type": "mask", "opacity": opacity, "bsdf": spec}
        setattr(out, side, spec)
