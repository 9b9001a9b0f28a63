"""The one runner behind every experiment: a plan in, measured plain data out.

An experiment script (``experiments/NAME.py``) declares ``spec(budget) ->
Experiment`` (:mod:`mi_local.study.spec`): which scenes, which model pairs,
which sweeps, which BRDF-space plots. :mod:`mi_local.study.plan` resolves it once
into an immutable :class:`~mi_local.study.plan.ExperimentPlan`; the measuring
happens here, once:

* **ladders**: each pair's two models have converged images (``ref_spp``) and,
  per seed k, a *progressive* ladder: passes of 1, 1, 2, 4, ... spp with distinct
  seeds, accumulated as a running weighted mean, so rung i is an image of 1, 2,
  4, ..., ``ladder_max`` spp and its time is the cumulative time of the passes so
  far (monotone in spp by construction);
* **timing**: the two ladders of a pair are rendered pass by pass in turn
  (A B A B ..., B first for odd seeds), so drift and load hit both alike; each
  ladder starts with an untimed warm-up pass (a later seed's ladder only where
  the parameters changed since the last seed's); every pass is repeated until its
  timing covers ``min_timing`` seconds of work (as ``timeit.autorange`` does)
  and its time is the mean over the repeats (each repeat is the same render,
  with the same seed and pixels);
* **rendering**: setups that share a structure (scene, overrides, defines) are
  loaded once; a sweep changes their parameters in place through
  ``mi.traverse`` + ``update()`` (the plugins expose opaque values), so no step
  recompiles. Before a structure's first render the kernel is compiled by a
  1-spp warm-up whose extra cost is kept apart as its compile time; every timed
  render ends with ``dr.sync_thread()`` (:mod:`mi_local.render`);
* **caching**: every render goes to :class:`~mi_local.study.cache.RenderCache`
  as soon as it is done, so an interrupted run resumes where it stopped;
* **reduction**: metrics (:mod:`mi_local.metrics`), convergence
  (:mod:`mi_local.study.convergence`) and BRDF space (:mod:`mi_local.study.brdf`)
  into a :class:`Measured`: the JSON-able section and the arrays to draw.
  Drawing (:mod:`mi_local.study.figures`) and the page
  (:mod:`mi_local.study.report`) come after, in layers above this one.

Both sides of a pair use the same seeds, so models that compute the same thing
the same way (``lambert`` and ``diffuse``) give identical pixels, and a run
with the same seeds gives the same pixels bit for bit.
"""

from __future__ import annotations

import sys
import time
from collections import OrderedDict
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field, replace

import numpy as np

from mi_local import metrics
from mi_local.render import render, render_once, timed_pass, timed_render, warm_up
from mi_local.study import brdf, convergence, scenes
from mi_local.study import mapping as mapping_mod
from mi_local.study.cache import RenderCache, make_key
from mi_local.study.plan import (
    CONVERGED_SEED,
    ExperimentPlan,
    GroupPlan,
    Job,
    PairPlan,
    converged_keys,
    ladder_seed,
    render_key,
    traverse_keys,
    unit_key,
)
from mi_local.study.spec import Budget, Experiment

SCENES_KEPT = 12  # loaded scenes kept at once (least recently used go first)
WARM_SEED = 12345
FIT_SEEDS = (777, 778)  # the image-space search's two renders (common random numbers)
BIAS_SEEDS = (779, 780)  # the mappings' measured renders (apart from the search's)
IMAGE_FIT_ITERS = 6


@dataclass
class Measured:
    """One experiment, measured: ``section`` is plain JSON-able data (what results.json
    holds); ``converged`` (group name -> (empirical, reference) image per pair) and
    ``slices`` (BRDF-plots name -> panels of in-plane curves) are what figures draw."""

    experiment: Experiment
    budget: Budget
    section: dict
    converged: dict[str, list[tuple[np.ndarray, np.ndarray]]] = field(default_factory=dict)
    #: group name -> (empirical, reference) image per pair at equal render time
    equal_time: dict[str, list[tuple[np.ndarray, np.ndarray]]] = field(default_factory=dict)
    slices: dict[str, list[dict]] = field(default_factory=dict)
    #: table name -> {caption: linear sRGB image} (a :class:`Table` may return images)
    table_images: dict[str, dict[str, np.ndarray]] = field(default_factory=dict)


# ----------------------------------------------------------------- runner


class Runner:
    """Runs experiments against one cache, with one progress bar over everything."""

    def __init__(self, budget: Budget, cache: RenderCache, progress: bool = True,
                 log: Callable[[str], None] | None = None):
        self.budget = budget
        self.cache = cache
        self.bar = None
        self.show_progress = progress
        self.log = log or (lambda msg: None)
        self._scenes: OrderedDict[str, object] = OrderedDict()  # structure key -> scene
        self._current: dict[str, dict] = {}  # structure key -> params last applied
        self.compile_seconds: dict[str, float] = {}
        self.lighting_seconds: dict[str, float | None] = {}  # whitted's per-vertex pass
        self.rendered = 0

    def estimate_seconds(self, jobs: Sequence[Job]) -> dict:
        """A time estimate for the renders the cache lacks, from a calibration render."""
        todo = [j for j in jobs if not self.cache.contains(j.key)]
        structures = {j.structure_key for j in todo}
        if not todo:
            return {"renders": len(jobs), "todo": 0, "seconds": 0.0}
        scene = scenes.load("material_preview.xml", defines={"res": 64, "max_depth": 6})
        _, t, compile_s = timed_render(scene, 64)
        per_sample = t / (64 * 64 * 64)
        pixels = self.budget.res**2
        samples = sum(j.spp for j in todo) * pixels
        del scene
        passes = sum(len(self.budget.passes()) for j in todo if j.role == "ladder")
        seconds = (samples * per_sample + len(structures) * (compile_s + 0.5)
                   + 2.0 * len(todo) * 0.01 + passes * self.budget.min_timing * 0.5)
        return {"renders": len(jobs), "todo": len(todo), "seconds": seconds,
                "samples_per_second": 1.0 / per_sample}

    # ------------------------------------------------------------ rendering

    def _scene(self, job: Job):
        scene = self._scenes.get(job.structure_key)
        if scene is not None:
            self._scenes.move_to_end(job.structure_key)
            return scene
        while len(self._scenes) >= SCENES_KEPT:  # bounded memory
            gone, _ = self._scenes.popitem(last=False)
            self._current.pop(gone, None)
        self._set_desc(f"{job.experiment}: loading {job.setup.label}")
        scene = scenes.load_setup(job.setup, self.budget.res)
        self._scenes[job.structure_key] = scene
        self._current[job.structure_key] = {}
        self._compile(job, scene)
        return scene

    def _compile(self, job: Job, scene) -> None:
        """Trace and compile the structure's kernel before its first timed render."""
        key = make_key({"compile": job.structure_key})
        self._apply(job, scene)
        seconds = warm_up(scene, seed=WARM_SEED)
        # whitted's per-vertex lighting pass (inside every render), reported apart as well
        lighting = getattr(scene.integrator(), "vertex_pass_seconds", None) or None
        cached = self.cache.load(key) if key not in self.compile_seconds else None
        if cached is None or "compile_seconds" not in cached[1]:
            self.cache.store(key, np.zeros(1, np.float32), {
                "compile_seconds": seconds, "lighting_pass_seconds": lighting,
                "setup": job.setup.label})
        self.compile_seconds[job.structure_key] = seconds
        self.lighting_seconds[job.structure_key] = lighting

    def _apply(self, job: Job, scene) -> bool:
        """Set the setup's parameters in place; only what changed, then one update().
        True when something changed."""
        import mitsuba as mi

        current = self._current.setdefault(job.structure_key, {})
        wanted = dict(job.setup.params)
        if wanted == current:
            return False
        params = mi.traverse(scene)
        keys = dict(job.traverse)
        for name, value in wanted.items():
            if current.get(name) != value:
                params[scenes.param_key(params, keys[name], job.setup.label)] = value
        params.update()
        self._current[job.structure_key] = wanted
        return True

    def render(self, job: Job) -> tuple[np.ndarray, dict]:
        """A converged image (one render at ``ref_spp``, in bounded passes)."""
        hit = self.cache.load(job.key)
        if hit is not None:
            self.tick(job, cached=True)
            return hit
        scene = self._scene(job)
        self._apply(job, scene)
        self._set_desc(f"{job.experiment}: {job.setup.label} @ {job.spp} spp")
        max_pass = max(1, (1 << 22) // (self.budget.res**2))  # bounded wavefront memory
        result = render(scene, job.spp, job.seed, max_pass_spp=max_pass)
        meta = {"seconds": result.seconds, "spp": job.spp, "seed": job.seed,
                "setup": job.setup.label, "params": dict(job.setup.params), "role": job.role,
                "date": time.strftime("%Y-%m-%dT%H:%M:%S")}
        self.cache.store(job.key, result.image, meta)
        self.rendered += 1
        self.tick(job, cached=False)
        return result.image, {**meta, "key": job.key}

    def render_ladders(self, jobs: Sequence[Job],
                       converged: Mapping[str, np.ndarray]) -> dict[str, tuple[np.ndarray, dict]]:
        """The progressive ladders of one batch (a pair's two sides at one seed index),
        the missing ones rendered pass by pass in turn. Seed index 0 keeps its rung
        images (for the equal-time images); the others keep only their numbers."""
        out: dict[str, tuple[np.ndarray, dict]] = {}
        todo = []
        for job in jobs:
            hit = self.cache.load(job.key)
            if hit is not None:
                out[job.key] = hit
                self.tick(job, cached=True)
            else:
                todo.append(job)
        if not todo:
            return out
        if todo[0].seed % 2:
            todo.reverse()  # B A for odd seeds: neither side always goes first
        b = self.budget
        for job in todo:  # an untimed warm-up pass; a later seed's only where the
            # parameters changed (else the last seed's passes left the kernel warm)
            scene = self._scene(job)
            if self._apply(job, scene) or job.seed == 0:
                render_once(scene, 1, WARM_SEED)
        states = [{"acc": None, "done": 0, "t": 0.0, "rungs": [], "times": [], "pass": [],
                   "repeats": [], "timed": []} for _ in todo]
        for i, spp in enumerate(b.passes()):
            for job, st in zip(todo, states, strict=True):
                self._set_desc(f"{job.experiment}: {job.setup.label} ladder {job.seed}, "
                               f"{st['done'] + spp} spp")
                scene = self._scene(job)
                self._apply(job, scene)
                img, secs, reps, timed = timed_pass(scene, spp, ladder_seed(job.seed, i),
                                                    b.min_timing)
                part = img.astype(np.float64) * spp
                st["acc"] = part if st["acc"] is None else st["acc"] + part
                st["done"] += spp
                st["t"] += secs
                st["rungs"].append((st["acc"] / st["done"]).astype(np.float32))
                st["times"].append(st["t"])
                st["pass"].append(secs)
                st["repeats"].append(reps)
                st["timed"].append(timed)
        for job, st in zip(todo, states, strict=True):
            relmse = {t: [metrics.relmse(r, converged[t]) for r in st["rungs"]]
                      for t in job.targets}
            meta = {"times": st["times"], "pass_seconds": st["pass"], "repeats": st["repeats"],
                    "timed_seconds": st["timed"], "relmse": relmse, "spp": b.ladder(),
                    "passes": b.passes(), "ladder": job.seed, "setup": job.setup.label,
                    "params": dict(job.setup.params), "role": job.role,
                    "min_timing": b.min_timing, "date": time.strftime("%Y-%m-%dT%H:%M:%S")}
            image = np.stack(st["rungs"]) if job.seed == 0 else np.zeros(1, np.float32)
            self.cache.store(job.key, image, meta)
            self.rendered += 1
            self.tick(job, cached=False)
            out[job.key] = image, {**meta, "key": job.key}
        return out

    # ------------------------------------------------------------ progress

    def start_bar(self, total: int) -> None:
        """The progress bar, on a terminal only: elsewhere (a CI log) its carriage
        returns would pile up on one line; the CLI prints a line per experiment there."""
        from tqdm import tqdm

        self.bar = tqdm(total=total, unit="step", dynamic_ncols=True, smoothing=0.05,
                        disable=not (self.show_progress and sys.stderr.isatty()))

    def _set_desc(self, text: str) -> None:
        if self.bar is not None:
            self.bar.set_description_str(text[:60], refresh=True)

    def tick(self, job: Job | None = None, cached: bool = False) -> None:
        if self.bar is not None:
            if job is not None and cached:
                self._set_desc(f"{job.experiment}: {job.setup.label} (cached)")
            self.bar.update(1)

    def close_bar(self) -> None:
        if self.bar is not None:
            self.bar.close()
            self.bar = None

    # ---------------------------------------------------------- the whole

    def run(self, plan: ExperimentPlan) -> Measured:
        """Render what ``plan`` needs and the cache lacks, and reduce: the experiment's
        numbers and arrays to draw."""
        t_start = time.perf_counter()
        exp, mapping, jobs = plan.resolved, plan.mapping, plan.jobs
        mapping = dict(mapping) if mapping is not None else None
        images: dict[str, tuple[np.ndarray, dict]] = {}
        batches: dict[int, list[Job]] = {}
        for job in jobs:
            if job.role == "converged":
                images[job.key] = self.render(job)
            else:
                batches.setdefault(job.batch, []).append(job)
        converged = {}
        for job in jobs:  # each converged image is the mean of its two halves
            if job.role == "converged" and job.seed == CONVERGED_SEED:
                halves = converged_keys(job.setup, self.budget)
                converged[job.key] = self._converged(halves, images)[0]
        for batch in batches.values():
            images.update(self.render_ladders(batch, converged))
        self._scenes.clear()
        self._current.clear()
        measured = Measured(exp, self.budget, {"name": exp.name, "title": exp.title,
                                  "description": exp.description, "question": exp.question,
                                  "budget": self.budget.name,
                                  "groups": [], "brdf": [], "figures": []})
        for group in plan.groups:
            section, converged, same_time = self._reduce_group(exp, group, images, mapping)
            measured.section["groups"].append(section)
            measured.converged[group.group.name] = converged
            measured.equal_time[group.group.name] = same_time
        for plots in exp.brdf:
            self._set_desc(f"{exp.name}: BRDF plots {plots.name}")
            section, panels = brdf.plots_section(plots, self.budget.albedo_samples)
            measured.section["brdf"].append(section)
            measured.slices[plots.name] = panels
            self.tick()
        if mapping is not None:
            measured.section["mapping"] = mapping
        measured.section["tables"] = []
        for table in exp.tables:
            self._set_desc(f"{exp.name}: table {table.name}")
            columns, cells, numbers, *images = (
                table.compute(self.budget, self.table_renders(table.renders))
                if table.renders is not None else table.compute(self.budget))
            measured.table_images[table.name] = images[0] if images else {}
            measured.section["tables"].append({
                "name": table.name, "title": table.title, "note": table.note,
                "columns": list(columns), "cells": [list(map(str, c)) for c in cells],
                "numbers": numbers})
            self.tick()
        measured.section["compile_seconds"] = {
            j.setup.label: self._compile_time(j.structure_key) for j in jobs}
        measured.section["lighting_pass_seconds"] = {
            j.setup.label: t for j in jobs if (t := self._compile_time(j.structure_key, True))}
        measured.section["renders"] = len(jobs)
        measured.section["wall_seconds"] = time.perf_counter() - t_start
        return measured

    def table_renders(self, renders: Callable) -> tuple[np.ndarray, dict]:
        """A table's render unit, run here once and cached (:meth:`RenderCache.once`)."""
        self._set_desc(f"rendering {renders.__qualname__}")
        return self.cache.once(unit_key(renders, self.budget), lambda: renders(self.budget))

    def _compile_time(self, skey: str, lighting: bool = False) -> float | None:
        """The structure's compile seconds (or its lighting pass's: ``lighting``)."""
        known = self.lighting_seconds if lighting else self.compile_seconds
        if skey in known:
            return known[skey]
        hit = self.cache.load(make_key({"compile": skey}))
        return hit[1].get("lighting_pass_seconds" if lighting else "compile_seconds") if hit else None

    def _reduce_group(self, exp: Experiment, plan: GroupPlan, images: dict,
                      mapping: dict | None = None
                      ) -> tuple[dict, list[tuple[np.ndarray, np.ndarray]], list[tuple]]:
        group = plan.group
        out = {"name": group.name, "title": group.title,
               "sweep": plan.sweep.quantity if plan.sweep else None,
               "overlay": group.overlay, "note": group.note, "pairs": []}
        converged, equal_time = [], []
        for pp in plan.pairs:
            self._set_desc(f"{exp.name}: metrics {pp.pair.name}")
            numbers, emp, ref, same_time = self._reduce_pair(pp, images, unbiased=group.overlay)
            if pp.fitted is not None:
                self._set_desc(f"{exp.name}: image-space fit {pp.pair.name}")
                numbers["mapping"] = self.three_mappings(
                    pp, mapping or {}, self._converged(pp.empirical.halves, images)[2],
                    self._converged(pp.reference.halves, images)[2], ref)
            out["pairs"].append(numbers)
            converged.append((emp, ref))
            equal_time.append(same_time)
            self.tick()
        return out, converged, equal_time

    def three_mappings(self, pp: PairPlan, mapping: dict,
                       emp_halves: tuple[np.ndarray, np.ndarray],
                       ref_halves: tuple[np.ndarray, np.ndarray], weight: np.ndarray) -> dict:
        """The reference's roughness at every mapping (:func:`mi_local.study.mapping.compare`):
        the model's own Walter mapping, the BRDF-space grid fit (the pair's own alpha:
        its bias is the pair's ``bias_sq``), the image-weighted BRDF fit where the
        experiment has one, and the image-space fit, each with its squared bias relative
        to ``weight``, the pair's physical converged image. Cached."""
        b = self.budget
        pair, name, fitted = pp.pair, pp.fitted.parameter, pp.fitted.alpha
        fit_spp, bias_spp = max(2, b.ladder_max // 32), max(8, b.ladder_max // 8)
        conv, skey = render_key(pair.reference, b, b.half_spp(), CONVERGED_SEED)
        alphas = {"walter": float(brdf.walter_alpha(fitted.model, fitted.p,
                                                    mapping.get("eta"))),
                  "brdf_fit": float(pair.reference.params[name])}
        if "image_weighted" in mapping:
            alphas["brdf_image"] = brdf.mapping_alpha(
                {"p": mapping["p"], "fits": mapping["image_weighted"]["fits"]}, fitted.model,
                fitted.distribution, fitted.p)
        key = make_key({"mappings": 5, "reference": conv, "parameter": name,
                        "empirical": pp.empirical.converged,
                        "spp": [fit_spp, bias_spp], "iters": IMAGE_FIT_ITERS,
                        "alphas": alphas})
        hit = self.cache.load(key)
        if hit is not None:
            return hit[1]["mapping"]
        job = Job(conv, pair.reference, skey, 0, 0, "fit", "",
                  traverse=traverse_keys(pair.reference))
        e1, e2 = emp_halves

        def terms_at(alpha: float, spp: int, search: bool) -> np.ndarray:
            j = replace(job, setup=replace(pair.reference,
                                           params={**pair.reference.params, name: alpha}))
            scene = self._scene(j)
            self._apply(j, scene)
            s1, s2 = FIT_SEEDS if search else BIAS_SEEDS
            return convergence.bias_terms(e1, render_once(scene, spp, s1), e2,
                                          render_once(scene, spp, s2), weight)

        own = convergence.bias_terms(e1, ref_halves[0], e2, ref_halves[1], weight)
        out = {"parameter": name, "model": fitted.model, "distribution": fitted.distribution,
               "p": fitted.p, **mapping_mod.compare(alphas, terms_at, own, fit_spp, bias_spp,
                                                    IMAGE_FIT_ITERS)}
        self.cache.store(key, np.zeros(1, np.float32), {"mapping": out})
        return out

    @staticmethod
    def _converged(halves: tuple[str, str], images: dict
                   ) -> tuple[np.ndarray, dict, tuple[np.ndarray, np.ndarray]]:
        """(the converged image = the mean of its halves, meta, (half 1, half 2))."""
        (h1, m1), (h2, m2) = (images[k] for k in halves)
        mean = (0.5 * (h1.astype(np.float64) + h2)).astype(np.float32)
        return mean, {**m1, "seconds": m1["seconds"] + m2["seconds"],
                      "spp": m1["spp"] + m2["spp"]}, (h1, h2)

    def _reduce_pair(self, pp: PairPlan, images: dict, unbiased: bool = False
                     ) -> tuple[dict, np.ndarray, np.ndarray, tuple]:
        b, pair = self.budget, pp.pair
        ekey, rkey = pp.empirical.converged, pp.reference.converged
        emp, emp_meta, (e1, e2) = self._converged(pp.empirical.halves, images)
        ref, ref_meta, (r1, r2) = self._converged(pp.reference.halves, images)
        # e1, r1 share a seed, e2, r2 another: independent pairs, common random numbers
        bias_sq = convergence.bias_sq(e1, r1, e2, r2, ref)
        la = [images[k] for k in pp.empirical.ladders]
        lb = [images[k] for k in pp.reference.ladders]
        e_own = [m["relmse"][ekey] for _, m in la]
        e_phys = [m["relmse"][rkey] for _, m in la]
        e_ref = [m["relmse"][rkey] for _, m in lb]
        numbers = metrics.compare(emp, ref)
        bias = numbers["relmse"]
        ladder = b.ladder()
        # the converged images' own noise: relMSE ~ 1/spp, scaled from the last ladder step
        noise = (np.mean([e[-1] for e in e_own]) + np.mean([e[-1] for e in e_ref])) \
            * ladder[-1] / b.ref_spp
        timed = [t for _, m in (*la, *lb) for t in m["timed_seconds"]]
        timing = {"target_seconds": b.min_timing, "min_timed_seconds": min(timed),
                  "max_repeats": max(r for _, m in (*la, *lb) for r in m["repeats"]),
                  "reached": min(timed) >= b.min_timing}
        conv = convergence.analyse(ladder, [m["times"] for _, m in la], e_own, e_phys,
                                   [m["times"] for _, m in lb], e_ref, bias,
                                   float(noise), unbiased=unbiased, timing=timing,
                                   pass_emp=[m["pass_seconds"] for _, m in la],
                                   pass_ref=[m["pass_seconds"] for _, m in lb],
                                   bias_sq=bias_sq)
        # equal time: the reference at the middle rung, the empirical rung nearest in time
        m = len(ladder) // 2
        t_budget = conv["time_ref"][m]
        j = int(np.argmin([abs(t - t_budget) for t in conv["time_emp"]]))
        same_time = (la[0][0][j], lb[0][0][m])
        conv["equal_time_image"] = {"time": t_budget, "ref_spp": ladder[m], "emp_spp": ladder[j],
                                    "emp_time": conv["time_emp"][j],
                                    "emp_relmse": metrics.relmse(la[0][0][j], ref),
                                    "ref_relmse": metrics.relmse(lb[0][0][m], ref)}
        numbers = {"name": pair.name, "x": pair.x, "empirical": pair.empirical.label,
                   "reference": pair.reference.label, "params_empirical": dict(
                       pair.empirical.params), "params_reference": dict(pair.reference.params),
                   "metrics": numbers, "convergence": conv, "bias_sq": bias_sq,
                   "speed_ratio": conv["speed_ratio"],
                   "converged_seconds": {"empirical": emp_meta["seconds"],
                                         "reference": ref_meta["seconds"]},
                   "mean_empirical": float(np.mean(emp)), "mean_reference": float(np.mean(ref))}
        return numbers, emp, ref, same_time
