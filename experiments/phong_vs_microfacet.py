"""phong and blinnphong against microfacet models, over an exponent sweep.

Both normalizations of each empirical model (``energy``: Lafortune-Willems /
(p+8)/(8 pi); ``classic``: the lecture's equation) are set beside the F = 1
``roughconductor`` (pure lobe: k_d = 0, k_s = 1) and beside ``roughplastic``
(k_d the plastic's diffuse colour, k_s = 0.04, the Fresnel reflectance of the
ior 1.49 coat at normal incidence), each with the Beckmann and the GGX
distribution. At every exponent p the microfacet alpha is the one fitted to
that model in BRDF space over a grid of directions (table below); each
model's own Walter mapping (sqrt(2/(p+2)) for Blinn-Phong's half-vector lobe,
sqrt(2/(4p+2)) for Phong's mirror-direction lobe), a fit weighted by the
direction pairs this scene's image sees, and an image-space fit are measured
beside it, so the gap left is the lobe's shape, not a poor mapping. The
sweep sets ``exponent`` and ``alpha`` in place on loaded scenes: one kernel
per model, no recompilation along the sweep. The quick report sweeps the
conductor with Beckmann only; the full report all four references.
"""

from __future__ import annotations

from mi_local.study.cli import experiment_main
from mi_local.study.spec import (
    BRDFPlots,
    Budget,
    Experiment,
    FittedAlpha,
    Group,
    MappingFit,
    Pair,
    Setup,
    Table,
)

ORDER = 10
#: quick within its 3 minutes; full within its 25 (with p = 30 as well, and converged
#: images at 1024 spp over 8 seeds, the full report took 32.6 min cold, measured)
SWEEP = {"tiny": (10.0, 1000.0), "quick": (10.0, 1000.0),
         "full": (3.0, 10.0, 100.0, 1000.0, 10000.0)}
KD = [0.5, 0.15, 0.1]
KS_PLASTIC = 0.04
IOR = 1.49
MODELS = ("phong", "blinnphong")
NORMALIZATIONS = ("energy", "classic")
DISTRIBUTIONS = ("beckmann", "ggx")
#: the distributions each budget sweeps: quick keeps its 3-minute budget with Beckmann only
#: (the GGX groups double this experiment, the report's most expensive one)
SWEPT_DISTRIBUTIONS = {"tiny": DISTRIBUTIONS, "quick": ("beckmann",), "full": DISTRIBUTIONS}
#: the references each budget sweeps: quick keeps the F = 1 conductor (the pure lobe, the
#: comparison Walter's mapping and Ngan's question are about); the plastic's diffuse base
#: and Fresnel are the full report's (with them, and converged images at 512 spp, this
#: experiment took 60.8 s of a 206-s cold quick report; without, at 256 spp, 22.3 s of 152)
SWEPT_KINDS = {"tiny": ("conductor", "plastic"), "quick": ("conductor",),
               "full": ("conductor", "plastic")}


def empirical(model: str, norm: str, kind: str) -> dict:
    lobe = ({"diffuse_reflectance": 0.0, "specular_reflectance": 1.0} if kind == "conductor"
            else {"diffuse_reflectance": KD, "specular_reflectance": KS_PLASTIC})
    return {"type": model, "normalization": norm, "exponent": 100.0, **lobe}


def physical(kind: str, dist: str) -> dict:
    if kind == "conductor":
        return {"type": "roughconductor", "material": "none", "distribution": dist, "alpha": 0.1}
    return {"type": "roughplastic", "distribution": dist, "diffuse_reflectance": KD,
            "int_ior": IOR, "alpha": 0.1}


#: (model, normalization) of the albedo table, k_s = 1, k_d = 0
ALBEDO_MODELS = (("phong", "energy"), ("blinnphong", "energy"), ("blinnphong", "exact"))
ALBEDO_PS = (0.0, 1.0, 8.76, 100.0, 1000.0)
ALBEDO_THETAS = (0.0, 45.0, 80.0)


def normalization_albedo(budget: Budget):
    """Directional albedo of each normalization against p and incidence: the plugin's
    own samples (mean of eval/pdf) beside numeric quadrature of eval."""
    import mitsuba as mi

    from mi_local.study.brdf import directional_albedo, quadrature_albedo

    cells, numbers = [], []
    for model, norm in ALBEDO_MODELS:
        for p in ALBEDO_PS:
            bsdf = mi.load_dict({"type": model, "exponent": p, "normalization": norm,
                                 "diffuse_reflectance": 0.0, "specular_reflectance": 1.0})
            mc, se = directional_albedo(bsdf, ALBEDO_THETAS, budget.albedo_samples)
            for t, m, s in zip(ALBEDO_THETAS, mc, se, strict=True):
                q = quadrature_albedo(bsdf, t)
                cells.append([f"{model} {norm}", f"{p:g}", f"{t:g}", f"{m:.4f} ± {s:.4f}",
                              f"{q:.4f}", f"{m - q:+.4f}"])
                numbers.append({"model": model, "normalization": norm, "p": p, "theta": t,
                                "sampled": float(m), "sampled_se": float(s), "quadrature": q})
    return (["model", "p", "theta_i [deg]", "albedo, sampled ± s.e.", "albedo, quadrature",
             "sampled - quadrature (quadrature error ~1e-3 for the sharpest lobes)"], cells,
            {"rows": numbers})


def spec(budget: Budget) -> Experiment:
    groups = []
    for model in MODELS:
        for norm in NORMALIZATIONS:
            for kind in SWEPT_KINDS[budget.name]:
                for dist in SWEPT_DISTRIBUTIONS[budget.name]:
                    ref_name = f"rough{kind} {dist}"
                    pairs = [Pair(f"{model} {norm} vs {ref_name}, p={p:g}",
                                  Setup(f"{model} {norm}",
                                        overrides={"material": empirical(model, norm, kind)},
                                        params={"exponent": p}),
                                  Setup(ref_name, overrides={"material": physical(kind, dist)},
                                        params={"alpha": FittedAlpha(model, dist, p)}),
                                  x=p) for p in SWEEP[budget.name]]
                    groups.append(Group(f"{model}_{norm}_{kind}_{dist}",
                                        f"{model} ({norm}) vs {ref_name}", pairs, sweep="p"))
    panels = []
    for model in MODELS:
        for dist in DISTRIBUTIONS:
            p = 100.0
            from mi_local.study.brdf import empirical_dict, microfacet_dict, walter_alpha

            alpha = float(walter_alpha(model, p))  # the model's own mapping
            panels.append((f"{model} p={p:g} vs roughconductor {dist}, Walter alpha {alpha:.3g}",
                           empirical_dict(model, p), microfacet_dict(dist, alpha)))
    return Experiment(
        name="phong_vs_microfacet",
        title="Phong and Blinn-Phong against microfacet BRDFs",
        question=("Do half-vector lobes (Blinn-Phong) match microfacet models better than "
                  "mirror-direction lobes (Phong) at their own mapped roughness (Ngan, "
                  "Durand & Matusik 2005), and what separates the classic normalizations "
                  "from them?"),
        groups=groups,
        brdf=[BRDFPlots("lobes", "BRDF space: energy-normalized lobes (k_s = 1) at p = 100 "
                        "against F = 1 roughconductor with each model's own Walter alpha", panels)],
        mapping=MappingFit(MODELS, DISTRIBUTIONS, image_weighted=True),
        tables=[Table("normalization_albedo", "Directional albedo of the normalizations (k_s = 1)",
                      normalization_albedo, note=(
                          "Blinn-Phong's (p+8)/(8 pi) overshoots 1 at normal incidence by up to "
                          "7.5 % near p = 8.8; Giesen's exact factor (normalization=exact) and "
                          "Phong's (p+2)/(2 pi) give exactly 1 there. Every normalization is exact "
                          "at normal incidence only: at oblique incidence the albedo falls as "
                          "cos theta_i for Phong (its lobe keeps its shape around the mirror "
                          "direction, where cos theta_o ~ cos theta_i) and about as "
                          "cos^2 theta_i for Blinn-Phong (the half-vector lobe also shrinks "
                          "in solid angle by 4 h.wi); at p = 1000 and 80 deg almost nothing "
                          "lies under the horizon."))],
    )


if __name__ == "__main__":
    raise SystemExit(experiment_main(__file__))
