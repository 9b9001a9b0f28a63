"""The plan: an experiment resolved once into what to render, immutable.

:func:`make` takes a declared :class:`~mi_local.study.spec.Experiment`, a budget and
its exponent -> alpha mapping where it fits one (:func:`mi_local.study.planning.mapping.fit_unit`,
run by the executor first) and returns an :class:`ExperimentPlan` (frozen
dataclasses): numbers in place of every :class:`~mi_local.study.spec.FittedAlpha` (each
pair keeps which of its reference's parameters was fitted: :class:`Fitted`), each
group's sweep axis (:class:`Sweep`), each setup's render keys and where its
parameters go in the scene (:func:`traverse_keys`), and the render jobs:

* **converged** images: K = ``budget.parts`` independent parts of ``ref_spp / K`` spp
  per setup (stream ``converged`` of :func:`seed_of`; part i of both sides of a pair
  shares its seed), one structure after the other (the executor renders them scope
  by scope, a pair's two scenes held: :func:`mi_local.study.execution.execute.units`);
* **ladders**: per seed index k < the group's seed count, a progressive ladder of
  passes 1, 1, 2, 4, ... spp (:func:`ladder_seed`); a pair's two ladders at one k form
  a batch, timed in turn. A ladder's key names the converged images its rungs are
  compared with: its own, and for the empirical side the physical one too.

* **fits**: a mapped pair's image-space comparison of its mappings (:class:`FitPlan`:
  its key, the reference's job, the closed-form alphas read from the
  :class:`~mi_local.study.data.mapping_table.MappingTable`), and each table's render
  unit with its key (:attr:`ExperimentPlan.tables`).

The plan holds every key: the executor's units
(:func:`mi_local.study.execution.execute.units`) read them and resolve nothing. Renders
are deduplicated by their cache key, so a setup shared by several pairs is rendered
once. The command line plans every experiment before the first render
(the time estimate, the progress bar, the cluster's tasks) and the runner executes
and reduces that same plan: nothing is resolved twice.
"""

from __future__ import annotations

import dataclasses
import hashlib
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field, replace

from mi_local.render import pass_seed
from mi_local.study import scenes
from mi_local.study.data.mapping_table import MappingTable
from mi_local.study.execution.cache import make_key
from mi_local.study.spec import Budget, Experiment, FittedAlpha, Group, Pair, Setup
from mi_local.versions import versions

#: the run's independent random streams, one per use of random numbers: the converged
#: parts, the timed ladders, the image-space search's renders and the mappings'
#: measured renders (:func:`seed_of`)
STREAMS = ("converged", "ladder", "search", "measure")
#: golden-section steps of a mapped pair's image-space search (a fit's key names them)
IMAGE_FIT_ITERS = 6


def seed_of(run: int, stream: str, k: int = 0) -> int:
    """The 32-bit seed of item ``k`` of ``stream`` in the run seeded ``run``
    (``mi-local report --seed``): a hash, so that the streams and the runs draw
    independent random numbers (a render's passes add :func:`pass_seed` offsets)."""
    if stream not in STREAMS:
        raise ValueError(f"unknown seed stream {stream!r} (one of {', '.join(STREAMS)})")
    digest = hashlib.blake2s(f"{int(run)}/{stream}/{int(k)}".encode(), digest_size=4).digest()
    return int.from_bytes(digest, "little")


#: a run seed's shift of the seeds a table's own renders choose (the prism's, the gradient
#: fits'): at --seed 0 they are the tables' own, so their numbers stay as they were
TABLE_SEED_SHIFT = 1 << 20


def table_seed(budget: Budget, k: int) -> int:
    """Seed ``k`` of a table's own renders in the run seeded ``budget.seed``
    (``mi-local report --seed`` shifts them too: another run seed, other renders)."""
    return int(k) + TABLE_SEED_SHIFT * int(budget.seed)


def part_seeds(budget: Budget) -> tuple[int, ...]:
    """The seeds of a converged image's parts (the same on both sides of a pair)."""
    return tuple(seed_of(budget.seed, "converged", i) for i in range(budget.parts))


def ladder_seed(budget: Budget, k: int, index: int) -> int:
    """The seed of pass ``index`` of ladder ``k`` (distinct from the converged renders')."""
    return pass_seed(seed_of(budget.seed, "ladder", k), index)


def fit_spp(budget: Budget) -> int:
    """spp of the image-space search's renders and of each measured part of a mapping:
    8 at the quick budget, 16 at the full (the search used 2 and 4 until 2026-12-21, when
    the fit lost to closed-form mappings in quick reports; the search now renders at the
    measurements' spp, which was not measured against 2 and 4 on its own)."""
    return max(8, budget.ladder_max // 8)


def variant() -> str:
    import mitsuba as mi

    return mi.variant()


def _structure(setup: Setup, budget: Budget) -> dict:
    """What decides a setup's kernel: its scene's structure, the variant, the versions."""
    return {"structure": scenes.structure(setup, budget.res), "variant": variant(),
            "versions": versions()}


def _render_key(base: dict, setup: Setup, spp: int, seed: int) -> str:
    return make_key({**base, "params": dict(setup.params), "spp": spp, "seed": seed})


def render_key(setup: Setup, budget: Budget, spp: int, seed: int) -> tuple[str, str]:
    """(render key, structure key): what determines the pixels, hashed."""
    base = _structure(setup, budget)
    return _render_key(base, setup, spp, seed), make_key(base)


def ladder_key(setup: Setup, budget: Budget, k: int, targets: Sequence[str]) -> str:
    """What determines ladder k of ``setup``: its pixels (params, passes, seeds), the
    timing rule and the converged images its rungs are measured against."""
    struct = scenes.structure(setup, budget.res)
    return make_key({"structure": struct, "variant": variant(), "versions": versions(),
                     "params": dict(setup.params), "passes": budget.passes(), "ladder": k,
                     "seed": seed_of(budget.seed, "ladder", k), "keeps": "top rung",
                     "min_timing": budget.min_timing, "targets": sorted(targets)})


def converged_keys(setup: Setup, budget: Budget) -> tuple[str, ...]:
    """The keys of a setup's converged parts (seeds :func:`part_seeds`); the first names
    the converged image."""
    base = _structure(setup, budget)  # once: a scene's structure is read from its file
    return tuple(_render_key(base, setup, budget.part_spp(), seed)
                 for seed in part_seeds(budget))


def traverse_keys(setup: Setup) -> tuple[tuple[str, str], ...]:
    """(parameter, its ``mi.traverse`` key) for each of the setup's ``params``: a name
    without a dot is the ``material``'s, a dotted one is the key itself (an object whose
    parameter is set has an id in its scene: Mitsuba names one without an id after its
    address)."""
    return tuple((name, name if "." in name else f"material.{name}") for name in setup.params)


def unit_key(renders: Callable, budget: Budget) -> str:
    """The cache key of a table's render unit (:attr:`mi_local.study.spec.Table.renders`):
    the function, the sources beside its module (a table's code that changes renders
    it again: a warm cache kept the stability table's old messages), the budget, the
    variant and the library versions."""
    return make_key({"unit": f"{renders.__module__}.{renders.__qualname__}",
                     "source": _source_hash(renders),
                     "budget": dataclasses.asdict(budget), "variant": variant(),
                     "versions": versions()})


def _source_hash(fn: Callable) -> str:
    """A hash of the Python files in the folder of ``fn``'s module ("" where it has none)."""
    import inspect
    from pathlib import Path

    try:
        path = inspect.getsourcefile(fn)
    except TypeError:
        return ""
    if not path:
        return ""
    h = hashlib.blake2s(digest_size=8)
    for f in sorted(Path(path).parent.glob("*.py")):
        h.update(f.name.encode() + b"\0" + f.read_bytes())
    return h.hexdigest()


@dataclass(frozen=True)
class Job:
    """One render unit: a converged part (``role`` "converged", ``seed`` its seed) or one
    timed ladder (``role`` "ladder", ``seed`` the seed index k, ``targets`` the converged
    keys its rungs are compared with, ``batch`` the pair's batch it is timed in);
    ``traverse``: where each of the setup's parameters goes (:func:`traverse_keys`)."""

    key: str
    setup: Setup
    structure_key: str
    spp: int
    seed: int
    role: str
    experiment: str
    targets: tuple[str, ...] = ()
    batch: int = -1
    traverse: tuple[tuple[str, str], ...] = ()


@dataclass(frozen=True)
class Unit:
    """One piece of work for an executor (:mod:`mi_local.study.execution.execute`):
    ``fn(renderer, inputs, *args) -> outputs``, a module-level function with picklable
    arguments. ``kind``: mapping, table, converged, ladder or fit; ``outputs``: the cache
    keys it writes, each (float32 array, JSON-able meta); ``inputs``: the keys of other
    units' outputs it reads (given to ``fn`` by key); ``steps``: the renders it makes
    (its share of the progress bar; 0 for a fit, a table or a mapping); ``label``: the
    bar's text."""

    kind: str
    outputs: tuple[str, ...]
    fn: Callable[..., dict]
    args: tuple = ()
    inputs: tuple[str, ...] = ()
    experiment: str = ""
    label: str = ""
    steps: int = 0
    #: the scenes a renderer holds while the unit runs (its pair's setups, one job each,
    #: loaded in this order before either compiles; () lets the unit load its own): Dr.Jit
    #: traces every live BSDF and emitter into a render kernel and bakes the scene's
    #: environment emitter in as a literal, so a kernel is reused only where the same
    #: scenes are alive, and an experiment whose every scene was alive compiled each
    #: setup's kernels again with all of them in it
    scenes: tuple = ()


@dataclass(frozen=True)
class Fitted:
    """The reference's parameter that holds a fitted alpha, and what was fitted."""

    parameter: str  # the key in the reference setup's ``params``
    alpha: FittedAlpha


@dataclass(frozen=True)
class SetupPlan:
    """A setup with numbers for its parameters and the keys of its renders."""

    setup: Setup
    parts: tuple[str, ...]  # its converged parts (the first names the image)
    ladders: tuple[str, ...]  # its ladder per seed index
    structure: str = ""  # its structure key (what decides its kernel)

    @property
    def converged(self) -> str:
        return self.parts[0]

    @property
    def weights(self) -> tuple[str, ...]:
        """The keys of the renders that weight the squared biases against this setup: its
        ladders, whose top rungs are renders of their own seeds (no converged part)."""
        return self.ladders


@dataclass(frozen=True)
class FitPlan:
    """A mapped pair's image-space comparison of its mappings, resolved: its cache key,
    the job whose scene (the reference's) it renders at each alpha, the closed-form
    mappings' alphas (:meth:`~mi_local.study.data.mapping_table.MappingTable.closed_forms`;
    ``brdf_fit`` is the pair's own), the spp of its renders and its search's steps."""

    key: str
    job: Job
    alphas: Mapping[str, float]
    spp: int
    iters: int


@dataclass(frozen=True)
class PairPlan:
    pair: Pair  # as declared, with numbers in place of FittedAlpha
    empirical: SetupPlan
    reference: SetupPlan
    fitted: Fitted | None = None
    fit: FitPlan | None = None  # where ``fitted``: its image-space fit


@dataclass(frozen=True)
class Sweep:
    """A group's sweep axis: the swept quantity and its value at each pair, in order."""

    quantity: str
    values: tuple[float | None, ...]


@dataclass(frozen=True)
class GroupPlan:
    group: Group
    seeds: int  # ladder seeds of each pair
    pairs: tuple[PairPlan, ...]
    sweep: Sweep | None = None


@dataclass(frozen=True)
class ExperimentPlan:
    experiment: Experiment  # as declared (its groups: :attr:`groups`)
    budget: Budget
    groups: tuple[GroupPlan, ...]
    jobs: tuple[Job, ...]
    mapping: MappingTable | None = None  # the fitted mapping
    #: (cache key, function) of each render unit of its tables, each once (tables may
    #: share one): :func:`unit_key`
    tables: tuple[tuple[str, Callable], ...] = field(default=())

    @property
    def name(self) -> str:
        return self.experiment.name

    @property
    def parts(self) -> dict[str, tuple[str, ...]]:
        """Each setup's converged key -> the keys of its parts."""
        return {sp.converged: sp.parts for g in self.groups for pp in g.pairs
                for sp in (pp.empirical, pp.reference)}

    @property
    def resolved(self) -> Experiment:
        """The experiment with numbers in place of FittedAlpha (what figures draw)."""
        return replace(self.experiment, groups=[
            replace(g.group, pairs=[p.pair for p in g.pairs]) for g in self.groups])

    @property
    def steps(self) -> int:
        """Progress-bar steps: its renders, BRDF figures, tables, pairs and the section."""
        exp = self.experiment
        return (len(self.jobs) + len(exp.brdf) + len(exp.tables)
                + sum(len(g.pairs) for g in self.groups) + 1)


def _with_numbers(setup: Setup, mapping: MappingTable | None) -> Setup:
    resolved = {}
    for k, v in setup.params.items():
        if isinstance(v, FittedAlpha):
            if mapping is None:
                raise ValueError(f"{setup.label}: FittedAlpha needs a MappingFit in the experiment")
            v = mapping.alpha(v.model, v.distribution, v.p)
        resolved[k] = float(v) if isinstance(v, (int, float)) else v
    return replace(setup, params=resolved)


def _fitted(pair: Pair) -> Fitted | None:
    found = [Fitted(k, v) for k, v in pair.reference.params.items()
             if isinstance(v, FittedAlpha)]
    return found[-1] if found else None


def _fit_plan(name: str, budget: Budget, pair: Pair, empirical: SetupPlan,
              reference: SetupPlan, fitted: Fitted, mapping: MappingTable) -> FitPlan:
    """The image-space fit of a mapped pair, keyed by what determines it."""
    b, a = budget, fitted.alpha
    alphas = mapping.closed_forms(a.model, a.distribution, a.p)
    alphas["brdf_fit"] = float(pair.reference.params[fitted.parameter])  # the pair's own
    key = make_key({"mappings": 6, "reference": reference.converged,
                    "parameter": fitted.parameter, "empirical": empirical.converged,
                    "spp": fit_spp(b), "parts": b.parts, "seed": b.seed,
                    "iters": IMAGE_FIT_ITERS, "alphas": alphas})
    job = Job(reference.converged, pair.reference, reference.structure, 0, 0, "fit", name,
              traverse=traverse_keys(pair.reference))
    return FitPlan(key, job, alphas, fit_spp(b), IMAGE_FIT_ITERS)


def make(exp: Experiment, budget: Budget, mapping: MappingTable | None = None
         ) -> ExperimentPlan:
    """Resolve and plan ``exp`` at ``budget``; ``mapping``: its exponent -> alpha fit
    (:func:`mi_local.study.planning.mapping.table` of the unit
    :func:`~mi_local.study.planning.mapping.fit_unit`), where it declares one."""
    if exp.mapping is not None and mapping is None:
        raise ValueError(f"{exp.name}: its MappingFit must be fitted before planning "
                         "(mi_local.study.planning.mapping.fit_unit)")
    b = budget
    resolved = [[(pair, replace(pair, empirical=_with_numbers(pair.empirical, mapping),
                                reference=_with_numbers(pair.reference, mapping)))
                 for pair in g.pairs] for g in exp.groups]
    converged: dict[str, Job] = {}
    targets: dict[str, set[str]] = {}
    for pairs in resolved:
        for _, pair in pairs:
            keys = []
            for setup in (pair.empirical, pair.reference):
                parts = converged_keys(setup, b)
                skey = make_key(_structure(setup, b))
                for key, seed in zip(parts, part_seeds(b), strict=True):
                    converged.setdefault(key, Job(key, setup, skey, b.part_spp(), seed,
                                                  "converged", exp.name,
                                                  traverse=traverse_keys(setup)))
                targets.setdefault(parts[0], {parts[0]})
                keys.append(parts[0])
            targets[keys[0]].add(keys[1])  # the empirical ladder also meets the physical
    ladders: dict[str, Job] = {}
    groups = []
    batch = 0
    for group, pairs in zip(exp.groups, resolved, strict=True):
        seeds = group.seed_count(b)
        planned = []
        for declared, pair in pairs:
            sides = []
            for setup in (pair.empirical, pair.reference):
                parts = converged_keys(setup, b)
                tk = tuple(sorted(targets[parts[0]]))
                keys = tuple(ladder_key(setup, b, k, tk) for k in range(seeds))
                sides.append(SetupPlan(setup, parts, keys, converged[parts[0]].structure_key))
            for k in range(seeds):
                for side in sides:
                    ladders.setdefault(side.ladders[k], Job(
                        side.ladders[k], side.setup, converged[side.parts[0]].structure_key,
                        b.ladder_max, k, "ladder", exp.name,
                        tuple(sorted(targets[side.converged])), batch,
                        traverse_keys(side.setup)))
                batch += 1
            fitted = _fitted(declared)
            fit = (_fit_plan(exp.name, b, pair, *sides, fitted, mapping)
                   if fitted is not None else None)
            planned.append(PairPlan(pair, *sides, fitted, fit))
        sweep = (Sweep(group.sweep, tuple(p.x for p in group.pairs))
                 if group.sweep is not None else None)
        groups.append(GroupPlan(group, seeds, tuple(planned), sweep))
    first = sorted(converged.values(), key=lambda j: j.structure_key)
    renders = dict.fromkeys(t.renders for t in exp.tables if t.renders is not None)
    return ExperimentPlan(exp, budget, tuple(groups), tuple(first + list(ladders.values())),
                          mapping, tuple((unit_key(fn, b), fn) for fn in renders))
