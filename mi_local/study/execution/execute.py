"""Execute: every piece of a study's work as a :class:`Unit`, run by one executor.

A unit is a module-level function with picklable arguments that writes named
outputs (cache keys -> (float32 array, JSON-able meta)) and may read other units'
outputs. The study has five kinds, all built here from an
:class:`~mi_local.study.planning.plan.ExperimentPlan` (:func:`units`) or by
:func:`mi_local.study.planning.mapping.fit_unit`:

* ``mapping``: the exponent -> alpha fit in BRDF space (before planning: a
  :class:`~mi_local.study.spec.FittedAlpha` needs its numbers);
* ``table``: a table's render unit (:attr:`mi_local.study.spec.Table.renders`: the
  gradient fits, the prism, the stability rows);
* ``converged``: one converged part of a setup (a plan's converged
  :class:`~mi_local.study.planning.plan.Job`);
* ``ladder``: a pair's two timed ladders at one seed index, rendered A B A B ...
  (reads the converged parts its rungs are measured against);
* ``fit``: a mapped pair's roughness mappings compared in image space
  (:func:`mi_local.study.planning.mapping.compare`; reads both sides' converged parts).

:class:`Executor` runs them in this process, each when its outputs are first asked
for (:meth:`Executor.result`): from the cache (:class:`~mi_local.study.execution.cache.RenderCache`)
where it has them, else by running the unit and storing every output at once, so
an interrupted run resumes where it stopped. The Dask executor
(:class:`mi_local.study.execution.distributed.DaskExecutor`) has the same interface and sends
the units to workers as soon as they are submitted. Both run a unit through a
:class:`~mi_local.study.execution.renderer.Renderer`, the one place where scenes are
loaded, compiled (the compile time kept apart), changed in place through
``mi.traverse`` + ``update()`` and rendered, timed through :func:`mi_local.render.timed`.
"""

from __future__ import annotations

import sys
import time
from collections import Counter
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import replace

import numpy as np

from mi_local import metrics
from mi_local.render import SPENT
from mi_local.study.execution.cache import RenderCache, as_stored, make_key
from mi_local.study.execution.renderer import FreezeCounts, Renderer
from mi_local.study.planning import mapping as mapping_mod
from mi_local.study.planning.plan import ExperimentPlan, Job, PairPlan, Unit, ladder_seed, seed_of
from mi_local.study.spec import Budget

#: the order in which units are sent: the longest first (tables), then what others wait on
KINDS = ("mapping", "table", "converged", "ladder", "fit")

Outputs = dict[str, tuple[np.ndarray, dict]]


class Progress:
    """The progress bar, on a terminal only: elsewhere (a CI log) its carriage returns
    would pile up on one line; the CLI prints a line per experiment there."""

    def __init__(self, show: bool = True):
        self.show = show
        self.bar = None

    def start(self, total: int) -> None:
        from tqdm import tqdm

        self.bar = tqdm(total=total, unit="step", dynamic_ncols=True, smoothing=0.05,
                        disable=not (self.show and sys.stderr.isatty()))

    @property
    def lines(self) -> bool:
        """True where there is no bar to show (print a line per experiment instead)."""
        return self.bar is None or self.bar.disable

    def say(self, text: str) -> None:
        if self.bar is not None:
            self.bar.set_description_str(text[:60], refresh=True)

    def tick(self, steps: int = 1, text: str | None = None) -> None:
        if text:
            self.say(text)
        if self.bar is not None and steps:
            self.bar.update(steps)

    def close(self) -> None:
        if self.bar is not None:
            self.bar.close()
            self.bar = None


def _date() -> str:
    return time.strftime("%Y-%m-%dT%H:%M:%S")


def converged_unit(r: Renderer, inputs: Mapping, job: Job) -> Outputs:
    """A converged part: one render at ``job.spp``, in bounded passes."""
    scene = r.ready(job)
    r.say(f"{job.experiment}: {job.setup.label} @ {job.spp} spp")
    max_pass = max(1, (1 << 22) // (r.budget.res**2))  # bounded wavefront memory
    result = r.converge(scene, job.spp, job.seed, max_pass_spp=max_pass)
    return {job.key: (result.image, {
        "seconds": result.seconds, "spp": job.spp, "seed": job.seed, "setup": job.setup.label,
        "params": dict(job.setup.params), "role": job.role, "date": _date()})}


def ladder_unit(r: Renderer, inputs: Mapping, jobs: Sequence[Job],
                parts: Mapping[str, tuple[str, ...]]) -> Outputs:
    """One batch of timed ladders (a pair's two sides at one seed index), rendered pass
    by pass in turn, B first for odd seeds; every pass repeated until its timing covers
    ``min_timing``. ``parts``: each target converged key -> its parts' keys (in
    ``inputs``). Seed index 0 keeps its rung images (for the equal-time images); the
    others keep their top rung (a weight render of the squared biases)."""
    converged = {t: metrics.mean_image([inputs[k][0] for k in keys])
                 for t, keys in parts.items()}
    todo = list(jobs)
    if todo[0].seed % 2:
        todo.reverse()  # B A for odd seeds: neither side always goes first
    b = r.budget
    for job in todo:  # an untimed warm-up pass; a later seed's only where the
        # parameters changed (else the last seed's passes left the kernel warm)
        scene = r.scene(job)
        if r.apply(job, scene) or job.seed == 0:
            r.warm(scene)  # traced: it warms the kernel the timed passes run
    states = [{"acc": None, "done": 0, "t": 0.0, "rungs": [], "times": [], "pass": [],
               "repeats": [], "timed": []} for _ in todo]
    for i, spp in enumerate(b.passes()):
        for job, st in zip(todo, states, strict=True):
            r.say(f"{job.experiment}: {job.setup.label} ladder {job.seed}, "
                  f"{st['done'] + spp} spp")
            scene = r.ready(job)
            img, secs, reps, timed = r.timed_pass(scene, spp, ladder_seed(b, job.seed, i),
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
    out: Outputs = {}
    for job, st in zip(todo, states, strict=True):
        relmse = {t: [metrics.relmse(x, converged[t]) for x in st["rungs"]]
                  for t in job.targets}
        # every rung of seed 0 (the equal-time images), the top rung of the others (the
        # squared biases' weight renders)
        image = np.stack(st["rungs"] if job.seed == 0 else st["rungs"][-1:])
        out[job.key] = image, {
            "times": st["times"], "pass_seconds": st["pass"], "repeats": st["repeats"],
            "timed_seconds": st["timed"], "relmse": relmse, "spp": b.ladder(),
            "passes": b.passes(), "ladder": job.seed, "setup": job.setup.label,
            "params": dict(job.setup.params), "role": job.role, "min_timing": b.min_timing,
            "date": _date()}
    return out


def fit_unit(r: Renderer, inputs: Mapping, pp: PairPlan) -> Outputs:
    """A mapped pair's roughness mappings compared in image space
    (:func:`mi_local.study.planning.mapping.compare`): the model's own Walter mapping, the
    BRDF-space grid fit (the pair's own alpha: its bias is the pair's ``bias_sq``),
    the image-weighted BRDF fit where the experiment has one, and the image-space fit,
    each with its squared bias against the empirical converged parts.
    Its plan (``pp.fit``) holds its key, the closed forms' alphas and the job that renders
    the reference's scene; ``inputs`` hold both sides' parts and the reference's ladders
    (their top rungs weight every squared bias)."""
    b, fit, job = r.budget, pp.fit, pp.fit.job
    name, fitted = pp.fitted.parameter, pp.fitted.alpha
    emp = np.stack([inputs[k][0] for k in pp.empirical.parts])
    ref = np.stack([inputs[k][0] for k in pp.reference.parts])
    weights = np.stack([inputs[k][0][-1] for k in pp.reference.weights])  # in no product
    spp = fit.spp
    r.say(f"{job.experiment}: image-space fit {pp.pair.name}")

    def render_at(alpha: float, stream: str) -> np.ndarray:
        """The physical side at ``alpha``: the search's two renders, or K measured parts."""
        j = replace(job, setup=replace(job.setup, params={**job.setup.params, name: alpha}))
        scene = r.ready(j)
        count = 2 if stream == "search" else b.parts
        return np.stack([r.once(scene, spp, seed_of(b.seed, stream, i))
                         for i in range(count)])

    out = {"parameter": name, "model": fitted.model, "distribution": fitted.distribution,
           "p": fitted.p, **mapping_mod.compare(dict(fit.alphas), render_at, emp, ref, weights,
                                                spp, fit.iters)}
    return {fit.key: (np.zeros(1, np.float32), {"mapping": out})}


def table_unit(r: Renderer, inputs: Mapping, key: str, renders: Callable) -> Outputs:
    """A table's render unit, ``renders(budget, renderer)``: it loads and renders its own
    scenes through ``r`` (the renderer drops the scenes it holds first)."""
    r.drop_scenes()
    r.say(f"rendering {renders.__qualname__}")
    with SPENT.on("table"):
        return {key: renders(r.budget, r)}


def missing_part(unit: Unit, missing: Sequence[str]) -> Unit:
    """The unit reduced to its ``missing`` outputs: a ladder batch renders only the
    ladders the cache lacks (one side, after a run killed between the two stores, is not
    rendered again: what finished is kept); any other unit runs whole."""
    if unit.kind != "ladder" or len(missing) == len(unit.outputs):
        return unit
    jobs = tuple(j for j in unit.args[0] if j.key in missing)
    return replace(unit, outputs=tuple(j.key for j in jobs), args=(jobs, *unit.args[1:]),
                   steps=len(jobs))


def scopes(plan: ExperimentPlan) -> tuple[list[tuple[Job, ...]], list[int]]:
    """(the plan's scopes, the scope of each pair in plan order): a scope is the scenes
    of one pair's setups, one job per structure, empirical first, each set once (a
    sweep's pairs share one). A setup's renders run in the first scope that has it."""
    first = {j.key: j for j in plan.jobs if j.role == "converged"}
    found: dict[tuple[str, ...], int] = {}
    out: list[tuple[Job, ...]] = []
    of_pair = []
    for group in plan.groups:
        for pp in group.pairs:
            jobs = {}
            for side in (pp.empirical, pp.reference):
                jobs.setdefault(side.structure, first[side.converged])
            index = found.setdefault(tuple(jobs), len(out))
            if index == len(out):
                out.append(tuple(jobs.values()))
            of_pair.append(index)
    return out, of_pair


def units(plan: ExperimentPlan) -> list[Unit]:
    """Every unit of ``plan`` after its mapping fit, in the order they are run
    in-process, scope after scope (:func:`scopes`: a pair's two scenes held): a scope's
    converged parts, then its ladder batches and image-space fits where every input they
    read is made by then, so the scope is loaded once; a ladder that reads a later
    scope's converged image (a setup shared by several pairs is measured against each
    partner) waits, with what reads it, until every scope's parts are made. Tables come
    last. Every key is the plan's: nothing is resolved here."""
    name, parts = plan.name, plan.parts
    held, of_pair = scopes(plan)
    pairs = [pp for group in plan.groups for pp in group.pairs]
    of_structure: dict[str, int] = {}
    of_ladder: dict[str, int] = {}
    for pp, index in zip(pairs, of_pair, strict=True):
        for side in (pp.empirical, pp.reference):
            of_structure.setdefault(side.structure, index)
            for key in side.ladders:  # a shared setup's ladders: in its first pair's batch
                of_ladder.setdefault(key, index)
    by_scope: list[list[Unit]] = [[] for _ in held]
    for j in plan.jobs:  # converged parts first in each scope, in the plan's order
        if j.role == "converged":
            index = of_structure[j.structure_key]
            by_scope[index].append(Unit("converged", (j.key,), converged_unit, (j,),
                                        experiment=name, label=j.setup.label, steps=1,
                                        scenes=held[index]))
    batches: dict[int, list[Job]] = {}
    for j in plan.jobs:
        if j.role == "ladder":
            batches.setdefault(j.batch, []).append(j)
    for todo in batches.values():
        need = {t: parts[t] for t in sorted({t for j in todo for t in j.targets})}
        index = of_ladder[todo[0].key]
        by_scope[index].append(Unit(
            "ladder", tuple(j.key for j in todo), ladder_unit, (tuple(todo), need),
            tuple(k for pair in need.values() for k in pair), name,
            f"{todo[0].setup.label} ladders {todo[0].seed}", len(todo), held[index]))
    for pp, index in zip(pairs, of_pair, strict=True):
        if pp.fit is not None:
            by_scope[index].append(Unit(
                "fit", (pp.fit.key,), fit_unit, (pp,),
                (*pp.empirical.parts, *pp.reference.parts, *pp.reference.weights), name,
                f"image-space fit {pp.pair.name}", scenes=held[index]))
    out: list[Unit] = []
    waiting: list[Unit] = []
    made: set[str] = set()
    for scope_units in by_scope:
        for unit in scope_units:
            if set(unit.inputs) <= made:  # a converged part reads nothing
                out.append(unit)
                made.update(unit.outputs)
            else:
                waiting.append(unit)
    out += waiting  # scope after scope, each after what it reads
    out += [Unit("table", (key,), table_unit, (key, fn), experiment=name, label=fn.__qualname__)
            for key, fn in plan.tables]
    return out


# ------------------------------------------------------------ the executor


class Executor:
    """Runs units in this process, each when its outputs are first asked for.

    :meth:`submit` announces the units a run will ask for (the Dask executor sends them
    then); :meth:`result` gives a unit's outputs, from what this run already holds, the
    cache, or by running it; :meth:`release` drops what no later experiment needs."""

    #: whether outputs carry the host and worker that made them (a cluster's do)
    records_where = False

    def __init__(self, budget: Budget, cache: RenderCache, progress: Progress | None = None,
                 *, freeze: bool = True):
        self.budget = budget
        self.cache = cache
        self.progress = progress or Progress(False)
        self.freeze = freeze  # untimed renders of held scenes through dr.freeze
        self.renderer = Renderer(budget, self.progress.say, freeze=freeze)
        self.frozen = FreezeCounts()  # untimed renders by path (frozen, fallback)
        self.rendered = 0  # outputs made by this run (not cache hits)
        self._held: Outputs = {}  # outputs this run has and a later unit may read
        self._uses: Counter[str] = Counter()  # key -> units still to ask for it
        #: structure key -> (compile seconds, lighting pass seconds) measured in this run
        self.compiles: dict[str, tuple[float, float | None]] = {}

    def submit(self, todo: Iterable[Unit]) -> None:
        for unit in todo:
            for key in unit.outputs:
                self._uses[key] += 1

    def result(self, unit: Unit) -> Outputs:
        hits, todo = self._known(unit)
        if hits and unit.steps:
            self.progress.tick(len(hits), f"{unit.experiment}: {unit.label} (cached)")
        if todo is None:
            return hits
        inputs = {k: self._input(k) for k in todo.inputs}
        self.renderer.enter(todo.experiment, todo.scenes)
        made = todo.fn(self.renderer, inputs, *todo.args)
        self.note_compiles(self.renderer.take_compiles())
        self.frozen.merge(self.renderer.take_freeze())
        return {**hits, **self.finish(todo, made)}

    def _known(self, unit: Unit) -> tuple[Outputs, Unit | None]:
        """(the unit's outputs this run holds or the cache has, the unit that makes the
        rest: None when nothing is missing; see :func:`missing_part`)."""
        hits = {}
        for key in unit.outputs:
            hit = self._held.get(key) or self.cache.load(key)
            if hit is not None:
                hits[key] = self._held[key] = hit
        missing = [k for k in unit.outputs if k not in hits]
        return hits, (missing_part(unit, missing) if missing else None)

    def _input(self, key: str) -> tuple[np.ndarray, dict]:
        got = self._held.get(key) or self.cache.load(key)
        if got is None:
            raise RuntimeError(f"a unit needs {key}, which no earlier unit of this run made "
                               "and the cache lacks")
        return got

    def finish(self, unit: Unit, made: Outputs) -> Outputs:
        """Store a unit's new outputs (each once, atomically) and keep them for this run;
        what comes back is what a later run loads from the cache."""
        out = {}
        for key in unit.outputs:
            image, meta = as_stored(*made[key])
            self.cache.store(key, image, meta)
            out[key] = self._held[key] = image, meta
        if unit.steps:  # a render unit: one step per render
            self.rendered += len(unit.outputs)
            self.progress.tick(len(unit.outputs))
        return out

    def note_compiles(self, measured: Mapping[str, tuple[float, float | None, str]]) -> None:
        """Keep the first compile time of each structure in this run; the cache keeps
        the first ever measured (a rerun that renders nothing still reports one)."""
        for skey, (seconds, lighting, label) in measured.items():
            self.compiles.setdefault(skey, (seconds, lighting))
            key = make_key({"compile": skey})
            if not self.cache.contains(key):
                self.cache.store(key, np.zeros(1, np.float32), {
                    "compile_seconds": seconds, "lighting_pass_seconds": lighting,
                    "setup": label})

    def compile_time(self, skey: str, lighting: bool = False) -> float | None:
        """The structure's compile seconds (or its lighting pass's: ``lighting``)."""
        if skey in self.compiles:
            return self.compiles[skey][1 if lighting else 0]
        hit = self.cache.load(make_key({"compile": skey}))
        return hit[1].get("lighting_pass_seconds" if lighting else "compile_seconds") if hit else None

    def release(self, keys: Iterable[str]) -> None:
        """An experiment is done with ``keys``: drop those no later unit asks for."""
        for key in keys:
            self._uses[key] -= 1
            if self._uses[key] <= 0:
                self._held.pop(key, None)

    def end_experiment(self) -> None:
        """In this process, an experiment's scenes go once its renders are done."""
        self.renderer.drop_scenes()

    def close(self) -> None:
        self.renderer.drop_scenes()
