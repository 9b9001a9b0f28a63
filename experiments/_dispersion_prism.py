"""A prism's spectrum: the scene, its analytic deviation, and what is measured on the image.

A triangular prism (apex angle :data:`APEX`, a mesh built with
:func:`mi_local.meshgen.mesh`, extruded along y) stands on z = 0; a ``spot``
with a narrow cone sends white light onto the middle of its left face at the
angle of minimum deviation of :data:`CENTRE_NM`; a diffuse screen faces the
exit ray of that wavelength at :data:`SCREEN_DISTANCE` from the exit face. The
camera sits on that ray, half-way, looking at the screen head-on (a Mitsuba
camera is not geometry: it blocks no light). The light reaches the screen only
through two refractions, a caustic of a point light, so the scene is rendered
by light tracing (``ptracer``), in ``llvm_ad_spectral``, to an XYZ film.

The analytic deviation of the beam's centre ray at wavelength lambda is
delta = theta_1 + theta_4 - A, with sin theta_2 = sin theta_1 / n,
theta_3 = A - theta_2 and sin theta_4 = n sin theta_3, where n is the glass's
index relative to the air around it (Mitsuba's air, the default ``ext_ior``),
taken from the data's own convention (:meth:`Geometry.n`): the formula's value
itself for data relative to air (Schott's N-SF11), the formula over
:data:`AIR` for absolute data. The
measured one is the angle between the incident direction and the line from the
ray's analytic exit point to the centroid, on the screen, of a narrow-band
render (a ``regular`` spectrum of the spot, 5 nm wide, moved by ``mi.traverse``).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from mi_local import ior
from mi_local.study.planning.plan import table_seed

#: the prism's apex angle (degrees), its side and its height along y (scene units)
APEX, SIDE, DEPTH = 60.0, 1.0, 0.6
#: the wavelength (nm) whose minimum-deviation ray the beam, screen and camera follow
CENTRE_NM = 550.0
#: distance from the exit point to the screen along the centre ray
SCREEN_DISTANCE = 6.0
#: from the spot to the entry point
SPOT_DISTANCE = 2.0
#: the spot's cone (degrees): cutoff and full-intensity width
SPOT_CUTOFF, SPOT_WIDTH = 0.2, 0.15
#: Mitsuba's index of air (the default ext_ior)
AIR = 1.000277
#: the camera's horizontal field of view (degrees)
FOV = 48.0
#: the narrow bands (nm) whose deviation is measured
BANDS = (450.0, 550.0, 650.0)
#: width of a narrow band (nm); the spot's spectrum is a ``regular`` one of 5 nm bins
BAND_WIDTH = 5.0
_LAMBDA_MIN, _LAMBDA_MAX = 360.0, 830.0


def _rot(v: np.ndarray, deg: float) -> np.ndarray:
    """Rotate a 2D (x, z) vector by ``deg`` degrees (counter-clockwise)."""
    c, s = math.cos(math.radians(deg)), math.sin(math.radians(deg))
    return np.array([c * v[0] - s * v[1], s * v[0] + c * v[1]])


@dataclass(frozen=True)
class Geometry:
    """The prism's 2D section (x, z) and the beam, for a glass and the centre wavelength."""

    glass: ior.Index
    apex: float = APEX

    @property
    def corners(self) -> np.ndarray:
        """Left base, right base, apex (x, z)."""
        h = SIDE * math.cos(math.radians(self.apex / 2))
        w = SIDE * math.sin(math.radians(self.apex / 2))
        return np.array([[-w, 0.0], [w, 0.0], [0.0, h]])

    def n(self, nm: float) -> float:
        """The index relative to the surrounding air: a data sheet relative to air gives
        it directly; an absolute one is divided by the air's absolute index."""
        value = float(self.glass.index64(nm))
        return value if self.glass.relative_to == "air" else value / AIR

    @property
    def theta1(self) -> float:
        """Incidence angle (degrees) of minimum deviation at :data:`CENTRE_NM`."""
        return math.degrees(math.asin(self.n(CENTRE_NM) * math.sin(math.radians(self.apex / 2))))

    @property
    def entry(self) -> np.ndarray:
        left, _, top = self.corners
        return (left + top) / 2

    @property
    def inward_normal_1(self) -> np.ndarray:
        """Into the glass through the left face."""
        return _rot(np.array([1.0, 0.0]), -self.apex / 2)

    @property
    def incident(self) -> np.ndarray:
        """The beam's direction (unit, x z): theta_1 from the inward normal, upwards."""
        return _rot(self.inward_normal_1, self.theta1)

    def deviation(self, nm: float) -> float:
        """The analytic deviation (degrees) of the centre ray at ``nm``."""
        a, n = math.radians(self.apex), self.n(nm)
        t1 = math.radians(self.theta1)
        t2 = math.asin(math.sin(t1) / n)
        t4 = math.asin(n * math.sin(a - t2))
        return math.degrees(t1 + t4 - a)

    def exit_ray(self, nm: float) -> tuple[np.ndarray, np.ndarray]:
        """(exit point, exit direction) of the centre ray at ``nm`` (2D, float64)."""
        n = self.n(nm)
        t2 = math.asin(math.sin(math.radians(self.theta1)) / n)
        inside = _rot(self.inward_normal_1, math.degrees(t2))
        _, right, top = self.corners
        # intersect entry + s * inside with the right face right + u (top - right)
        m = np.array([inside, right - top]).T
        s, _ = np.linalg.solve(m, right - self.entry)
        point = self.entry + s * inside
        return point, _rot(self.incident, -self.deviation(nm))

    def screen(self) -> tuple[np.ndarray, np.ndarray]:
        """(centre, normal towards the prism) of the screen (2D)."""
        p, d = self.exit_ray(CENTRE_NM)
        return p + SCREEN_DISTANCE * d, -d


def _xyz(v2: np.ndarray, y: float = 0.0) -> list[float]:
    """A 2D (x, z) point or vector as Mitsuba's (x, y, z)."""
    return [float(v2[0]), float(y), float(v2[1])]


def prism_mesh(geo: Geometry, bsdf):
    """The prism as a closed mesh with outward faces (flat: no vertex normals)."""
    from mi_local import meshgen

    c = geo.corners
    pos = [_xyz(p, y) for y in (-DEPTH / 2, DEPTH / 2) for p in c]
    # counter-clockwise seen from outside: cross(p1 - p0, p2 - p0) points out
    faces = [(0, 1, 2), (3, 5, 4),  # the two caps
             (0, 4, 1), (0, 3, 4), (1, 5, 2), (1, 4, 5), (2, 3, 0), (2, 5, 3)]
    return meshgen.mesh("prism", pos, faces, bsdf=bsdf)


def scene_dict(geo: Geometry, bsdf, res: tuple[int, int], spp: int) -> dict:
    """The prism scene (active variant: ``llvm_ad_spectral``) for ``mi.load_dict``;
    ``bsdf`` the prism's loaded BSDF."""
    import mitsuba as mi

    T = mi.ScalarTransform4f
    centre, normal = geo.screen()
    p550, d550 = geo.exit_ray(CENTRE_NM)
    eye = p550 + 0.5 * SCREEN_DISTANCE * d550
    spot_pos = geo.entry - SPOT_DISTANCE * geo.incident
    width = 2 * SCREEN_DISTANCE * math.tan(math.radians(FOV))
    bins = int(round((_LAMBDA_MAX - _LAMBDA_MIN) / BAND_WIDTH)) + 1
    return {
        "type": "scene",
        "integrator": {"type": "ptracer", "max_depth": 8},
        "sensor": {
            "type": "perspective", "fov": FOV, "fov_axis": "x",
            "to_world": T().look_at(origin=_xyz(eye), target=_xyz(centre), up=[0, 1, 0]),
            "sampler": {"type": "independent", "sample_count": spp},
            "film": {"type": "hdrfilm", "width": res[0], "height": res[1],
                     "pixel_format": "xyz", "rfilter": {"type": "box"}},
        },
        "spot": {"type": "spot", "cutoff_angle": SPOT_CUTOFF, "beam_width": SPOT_WIDTH,
                 "to_world": T().look_at(origin=_xyz(spot_pos),
                                         target=_xyz(geo.entry), up=[0, 1, 0]),
                 "intensity": {"type": "regular", "wavelength_min": _LAMBDA_MIN,
                               "wavelength_max": _LAMBDA_MAX,
                               "values": ", ".join(["1"] * bins)}},
        "prism": prism_mesh(geo, bsdf),
        "screen": {"type": "rectangle", "bsdf": {"type": "diffuse", "reflectance": 0.8},
                   "to_world": T().look_at(origin=_xyz(centre), target=_xyz(centre + normal),
                                           up=[0, 1, 0]).scale([width, width, 1])},
    }


def band_values(nm: float | None) -> np.ndarray:
    """The spot's spectrum: 1 in the 5 nm bin at ``nm`` (all bins for None, white)."""
    grid = np.arange(_LAMBDA_MIN, _LAMBDA_MAX + 0.5 * BAND_WIDTH, BAND_WIDTH)
    if nm is None:
        return np.ones(len(grid))
    values = np.zeros(len(grid))
    values[int(np.argmin(np.abs(grid - nm)))] = 1.0
    return values


def screen_points(scene, width: int) -> np.ndarray:
    """Where the sensor's ray through each pixel column's centre, on the middle row (the
    plane y = 0 of the beam), meets the scene (the screen): (width, 2) x z points."""
    import mitsuba as mi

    sensor = scene.sensors()[0]
    u = ((np.arange(width) + 0.5) / width).astype(np.float32)
    ray, _ = sensor.sample_ray(0.0, 0.5, mi.Point2f(u, np.full(width, 0.5, np.float32)),
                               mi.Point2f(0.5, 0.5))
    p = np.array(scene.ray_intersect(ray).p, dtype=np.float64).reshape(3, -1)
    return np.stack([p[0], p[2]], axis=1)


def measured_deviation(geo: Geometry, points: np.ndarray, column: float, nm: float
                       ) -> tuple[float, float]:
    """(deviation in degrees, one pixel's angle in degrees) of a centroid ``column`` of the
    band at ``nm``: the direction from the band's exit point to its spot on the screen."""
    cols = np.arange(len(points)) + 0.5
    hit = np.array([np.interp(column, cols, points[:, k]) for k in range(2)])
    exit_point, _ = geo.exit_ray(nm)
    d = hit - exit_point
    inc = geo.incident
    cross = inc[0] * d[1] - inc[1] * d[0]
    delta = -math.degrees(math.atan2(cross, float(inc @ d)))  # clockwise, as the deviation
    pitch = float(np.linalg.norm(points[1:] - points[:-1], axis=1).mean())
    return delta, math.degrees(pitch / float(np.linalg.norm(d)))


def _profile(img: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(column centres, X + Y + Z per column) within a window around the band's peak.

    The window (1/8 of the width either side of the smoothed maximum) leaves out the rare
    paths that leave the prism through another face after internal reflections: far from
    the band, they would pull a plain centroid by a fraction of a pixel.
    """
    w = np.clip(img.sum(axis=2), 0.0, None).sum(axis=0)
    half = max(len(w) // 8, 8)
    peak = int(np.argmax(np.convolve(w, np.ones(5), mode="same")))
    lo, hi = max(peak - half, 0), min(peak + half + 1, len(w))
    return np.arange(lo, hi) + 0.5, w[lo:hi]


def centroid(img: np.ndarray) -> float:
    """The column centroid of a band in an (H, W, 3) XYZ image, weighted by X + Y + Z (>= 0
    for every sample: the colour matching functions are)."""
    cols, w = _profile(img)
    return float((w * cols).sum() / max(w.sum(), 1e-30))


def spread(img: np.ndarray) -> float:
    """The standard deviation (columns) of the same weights."""
    cols, w = _profile(img)
    mu = (w * cols).sum() / max(w.sum(), 1e-30)
    return float(np.sqrt((w * (cols - mu) ** 2).sum() / max(w.sum(), 1e-30)))


def xyz_to_srgb(img: np.ndarray) -> np.ndarray:
    """Linear sRGB of an XYZ image (IEC 61966-2-1 matrix)."""
    m = np.array([[3.2404542, -1.5371385, -0.4985314],
                  [-0.9692660, 1.8760108, 0.0415560],
                  [0.0556434, -0.2040259, 1.0572252]])
    return img @ m.T


def band_render(renderer, scene, params, values: np.ndarray, spp: int, seed: int
                ) -> tuple[np.ndarray, float]:
    """(float64 image, seconds) with the spot's spectrum set to ``values`` (no recompile)."""
    import mitsuba as mi

    params["spot.intensity.values"] = mi.Float(values.astype(np.float32))
    params.update()
    img, seconds = renderer.timed_once(scene, spp, seed)
    return img.astype(np.float64), seconds


# ------------------------------------------------------------------ the measurements

#: the glass of the experiment and the glossy exponent of its blurred twin
GLASS, GLOSSY_EXPONENT = "n-sf11", 20000.0
#: budget name -> (film width, film height, light paths per pixel)
SIZES = {"tiny": (128, 16, 16), "quick": (256, 32, 64), "full": (512, 64, 256)}
#: the published Abbe numbers the table is checked against (``ior.CATALOGUE`` sources)
PUBLISHED_ABBE = {"n-bk7": 64.17, "n-sf11": 25.68, "sf11-classic": 25.76, "water": 55.76}
_VARIANT = "llvm_ad_spectral"
#: the prism's materials, in the order of their images in the cache
MATERIALS = ("dispersive", "constant", "glossy")


def relvar(totals) -> float:
    """var / mean^2 of independent estimates."""
    totals = np.asarray(totals, dtype=np.float64)
    return float(totals.var(ddof=1) / max(float(totals.mean()) ** 2, 1e-30))


def ratio_interval(a, b, resamples: int = 2000, seed: int = 0) -> tuple[float, float]:
    """A 95 % bootstrap interval of relvar(a) / relvar(b) (independent samples)."""
    rng = np.random.default_rng(seed)
    a, b = np.asarray(a), np.asarray(b)
    r = [relvar(rng.choice(a, len(a))) / max(relvar(rng.choice(b, len(b))), 1e-300)
         for _ in range(resamples)]
    lo, hi = np.percentile(r, [2.5, 97.5])
    return float(lo), float(hi)


def _run(budget_name: str, renderer, seed: Callable[[int], int] = int
         ) -> tuple[np.ndarray, dict]:
    """Every render of the experiment, through ``renderer`` (the execution's
    :class:`~mi_local.study.execution.execute.Renderer`): (the white-light XYZ images of
    :data:`MATERIALS` as rendered, float32, stacked; the measurements, plain JSON-able
    numbers). ``seed`` gives the k-th seed of these renders (the run's shift of k)."""
    import mitsuba as mi

    from mi_local.study.execution.renderer import load_plugin, load_scene

    width, height, spp = SIZES[budget_name]
    # the noise: many short renders (variance x time does not depend on their length)
    seeds, noise_spp = (48, spp // 8) if budget_name == "full" else (24, max(spp // 8, 4))
    glass = ior.GLASSES[GLASS]
    geo = Geometry(glass)
    materials = {
        "dispersive": {"type": "absorbingdielectric", "int_glass": GLASS},
        # the same glass without dispersion, at the index of the measured band's centre
        # (int_ior is absolute, as Mitsuba's: the index relative to air times the air's)
        "constant": {"type": "absorbingdielectric", "int_ior": geo.n(CENTRE_NM) * AIR},
        "glossy": {"type": "glossydielectric", "int_glass": GLASS, "exponent": GLOSSY_EXPONENT},
    }
    assert tuple(materials) == MATERIALS
    out: dict = {"bands": {}, "noise": {}}
    whites = []
    with renderer.variant(_VARIANT):
        for key, bsdf in materials.items():
            scene = load_scene(scene_dict(geo, load_plugin(bsdf), (width, height), spp))
            params = mi.traverse(scene)
            # compile apart from the noise runs' timing: Mitsuba's ptracer bakes 1 / spp into
            # its kernel, so a warm-up at another spp compiled a kernel nothing ran again
            band_render(renderer, scene, params, band_values(None), noise_spp, seed(0))
            white, _ = band_render(renderer, scene, params, band_values(None), spp, seed(0))
            whites.append(white.astype(np.float32))  # exact: the render's own float32
            points = screen_points(scene, width)
            out["points"] = points.tolist()
            bands = {}
            for nm in BANDS:
                img, _ = band_render(renderer, scene, params, band_values(nm), spp, seed(1))
                col = centroid(img)
                delta, pixel = measured_deviation(geo, points, col, nm)
                bands[f"{nm:g}"] = {"column": col, "measured": delta, "pixel": pixel,
                             "spread_deg": spread(img) * pixel}
            out["bands"][key] = bands
            # noise at equal time: independent renders in white light (a narrow band's noise
            # is that of its wavelength sampling, the same with or without dispersion)
            runs = [band_render(renderer, scene, params, band_values(None), noise_spp,
                                 seed(100 + s))
                    for s in range(seeds)]
            out["noise"][key] = {"totals": [float(r[0].sum()) for r in runs],
                                 "seconds": float(np.median([r[1] for r in runs]))}
    out.update(width=width, height=height, spp=spp, seeds=seeds, noise_spp=noise_spp)
    return np.stack(whites), out


def renders(budget, renderer) -> tuple[np.ndarray, dict]:
    """The dispersion tables' render unit (:attr:`mi_local.study.spec.Table.renders`): every
    render of the prism at ``budget``, as :func:`_run` gives it. The runner caches it and
    a cluster runs it on a worker."""
    return _run(budget.name, renderer, lambda k: table_seed(budget, k))


def measurements(rendered: tuple[np.ndarray, dict]) -> dict:
    """What the tables read, from :func:`renders`' output (as the cache gives it back):
    the sRGB images, the bands by wavelength, the noise's relative variance, the geometry."""
    whites, meta = rendered
    out = {**meta, "geometry": Geometry(ior.GLASSES[GLASS]),
           "points": np.asarray(meta["points"], dtype=np.float64),
           "images": {key: xyz_to_srgb(w.astype(np.float64))
                      for key, w in zip(MATERIALS, whites, strict=True)},
           "bands": {key: {nm: b[f"{nm:g}"] for nm in BANDS}
                     for key, b in meta["bands"].items()},
           "noise": {key: dict(n) for key, n in meta["noise"].items()}}
    for n in out["noise"].values():
        n["relvar"] = relvar(n["totals"])
        n["relvar_x_seconds"] = n["relvar"] * n["seconds"]
    return out


def deviation_table(budget, rendered) -> tuple[list[str], list[list[str]], dict, dict]:
    """Measured against analytic deviation per band, with the rendered spectra."""
    r = measurements(rendered)
    geo = r["geometry"]
    rows, numbers = [], {"glass": GLASS, "apex_deg": geo.apex, "theta1_deg": geo.theta1,
                         "screen_distance": SCREEN_DISTANCE, "bands": []}
    for nm in BANDS:
        b = r["bands"]["dispersive"][nm]
        analytic = geo.deviation(nm)
        diff = b["measured"] - analytic
        rows.append([f"{nm:g} nm", f"{geo.n(nm):.5f}", f"{analytic:.3f}", f"{b['measured']:.3f}",
                     f"{diff:+.3f}", f"{b['pixel']:.3f}",
                     "yes" if abs(diff) <= b["pixel"] else "no"])
        numbers["bands"].append({"nm": nm, "n": geo.n(nm), "analytic_deg": analytic,
                                 "measured_deg": b["measured"], "difference_deg": diff,
                                 "pixel_deg": b["pixel"], "within_pixel": abs(diff) <= b["pixel"]})
    images = {f"white light through {GLASS} (absorbingdielectric, hero wavelengths); the "
              "screen spans the deviations "
              f"{_span(r, geo)} (deg), left to right":
              r["images"]["dispersive"],
              f"a constant index, n = {geo.n(CENTRE_NM):.5f} relative to air ({GLASS} at "
              f"{CENTRE_NM:g} nm): a white spot":
              r["images"]["constant"],
              f"glossydielectric {GLASS}, p = {GLOSSY_EXPONENT:g}: the spectrum blurred":
              r["images"]["glossy"]}
    images = {k: np.clip(im, 0.0, None) / max(float(np.percentile(im, 99.9)), 1e-30)
              for k, im in images.items()}
    cols = ["band", "n (relative to air)", "analytic deviation (deg)", "measured (deg)", "difference",
            "one pixel (deg)", "within one pixel"]
    return cols, rows, numbers, images


def _span(r: dict, geo: Geometry) -> str:
    """The deviations (degrees) at the image's left and right edges."""
    pts = r["points"]
    lo = measured_deviation(geo, pts, 0.0, CENTRE_NM)[0]
    hi = measured_deviation(geo, pts, float(len(pts)), CENTRE_NM)[0]
    return f"{lo:.1f} to {hi:.1f}"


def noise_table(budget, rendered) -> tuple[list[str], list[list[str]], dict]:
    """The cost of the hero-wavelength collapse: noise times time, dispersive vs constant."""
    r = measurements(rendered)
    base = r["noise"]["constant"]["relvar_x_seconds"]
    rows, numbers = [], {"spp": r["noise_spp"], "seeds": r["seeds"]}
    const = r["noise"]["constant"]
    for key in ("dispersive", "constant", "glossy"):
        n = r["noise"][key]
        ratio = n["relvar_x_seconds"] / base
        t_ratio = n["seconds"] / const["seconds"]
        lo, hi = (x * t_ratio for x in ratio_interval(n["totals"], const["totals"]))
        rows.append([key, f"{n['seconds'] * 1e3:.1f}", f"{n['relvar']:.3g}",
                     f"{n['relvar_x_seconds']:.3g}",
                     f"{ratio:.3g} [{lo:.3g}, {hi:.3g}]" if key != "constant" else "1"])
        numbers[key] = {"seconds": n["seconds"], "relvar": n["relvar"],
                        "relvar_x_seconds": n["relvar_x_seconds"], "cost_ratio": ratio,
                        "cost_ratio_95": [lo, hi]}
    cols = ["glass", "ms per render", "relative variance of the light on the screen",
            "variance x time", "cost vs constant index [95 % bootstrap]"]
    return cols, rows, numbers


def blur_table(budget, rendered) -> tuple[list[str], list[list[str]], dict]:
    """How far each band spreads on the screen (standard deviation, degrees)."""
    r = measurements(rendered)
    rows, numbers = [], {}
    for key in ("dispersive", "glossy"):
        spreads = [r["bands"][key][nm]["spread_deg"] for nm in BANDS]
        label = "absorbingdielectric" if key == "dispersive" else \
            f"glossydielectric p = {GLOSSY_EXPONENT:g}"
        rows.append([label, *[f"{s:.3f}" for s in spreads]])
        numbers[key] = dict(zip([f"{nm:g}" for nm in BANDS], spreads, strict=True))
    return ["BSDF", *[f"{nm:g} nm spread (deg)" for nm in BANDS]], rows, numbers


def abbe_table(budget) -> tuple[list[str], list[list[str]], dict]:
    """n_F, n_d, n_C (each in its data's own convention) and V_d of every glass of the
    table (aliases left out)."""
    rows, numbers = [], {}
    for name, g in ior.CATALOGUE.items():
        n_f, n_c = float(g.index64(ior.LINE_F)), float(g.index64(ior.LINE_C))
        pub = PUBLISHED_ABBE.get(name)
        rows.append([name, g.relative_to, f"{n_f:.5f}", f"{g.n_d:.5f}", f"{n_c:.5f}",
                     f"{g.abbe:.2f}", f"{pub:.2f}" if pub else "-"])
        numbers[name] = {"relative_to": g.relative_to, "n_F": n_f, "n_d": g.n_d, "n_C": n_c,
                         "abbe": g.abbe, "published_abbe": pub}
    return ["glass", "n relative to", "n_F (486.13 nm)", "n_d (587.56 nm)", "n_C (656.27 nm)",
            "V_d", "published V_d"], rows, numbers
