"""The study runner on a Dask cluster: ``mi-local report --workers N`` or ``--scheduler ADDRESS``.

:class:`ClusterRunner` is the in-process :class:`~mi_local.study.runner.Runner`
with one step moved: the renders. Planning, keys, the reduction into numbers
and the cache stay on the client; what goes to the workers is

* one task per converged **render unit** (setup = scene + parameters, variant,
  spp, seed: a :class:`~mi_local.study.plan.Job`, keyed by its cache key);
* one task per **ladder batch** (a pair's two timed A/B ladders at one seed
  index), so both sides of a timing comparison run on the same worker, in turn.
  It depends on the converged images its rungs are measured against;
* one task per table **render unit** (:attr:`mi_local.study.spec.Table.renders`: the
  gradient fits, the dispersion prism), sent first: the largest units, which
  the client ran alone before.

A worker task is the runner's own ``render`` / ``render_ladders`` on a worker-local
Runner without a cache (scenes stay loaded between tasks, as in-process), so a
distributed run computes the same pixels with the same code: with fixed seeds
its images are bit-identical and its metrics equal; only timings differ. Each
task first runs :func:`mi_local.study.cluster.prepare` and checks that the worker has
the client's library versions (they are part of every cache key).

Results come back to the client, which writes each cache entry once, atomically,
as the futures complete (:func:`distributed.as_completed`), and moves the
progress bar. A worker that dies mid-task loses nothing but that task, which
Dask runs again on another worker (a dead worker's held results are recomputed
from their tasks); nothing a worker does touches the cache. Ctrl-C cancels the
pending futures; what finished is cached. The host and worker that timed each
pair are recorded in its ladders' cache entries and in the pair's ``timed_by``.

Only this module and :mod:`mi_local.study.cluster` import Dask; the in-process
default never does.
"""

from __future__ import annotations

import logging
import os
import socket
from collections import Counter
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass

import numpy as np

from mi_local._cliutil import UsageError
from mi_local.study import cluster
from mi_local.study.cache import RenderCache, make_key
from mi_local.study.plan import ExperimentPlan, Job, PairPlan, converged_keys, unit_key
from mi_local.study.runner import Runner
from mi_local.study.spec import Budget
from mi_local.versions import versions

#: a task that raised is tried this many more times (a killed worker is handled by
#: Dask's rescheduling, up to ``distributed.scheduler.allowed-failures``)
RETRIES = 1
CONNECT_SECONDS = 30  # for the scheduler to answer, and for its first worker

# ------------------------------------------------------------ on a worker

_runners: dict[Budget, Runner] = {}  # worker process: one cache-less Runner per budget
_experiment: dict[Budget, str] = {}  # the experiment whose scenes that Runner holds


def _worker_runner(budget: Budget, experiment: str) -> Runner:
    """This worker's Runner, holding the scenes of ``experiment`` only: the in-process
    runner drops its scenes after each experiment, and so does a worker when the next
    task is another experiment's (scenes of several experiments alive at once broke
    a whitted render: "jit_var_gather_packet(): attempted to gather from an empty
    array", seen in shading_modes after ambient_vs_global's scenes)."""
    runner = _runners.get(budget)
    if runner is None:
        runner = _runners[budget] = Runner(budget, RenderCache(enabled=False), progress=False)
    if _experiment.get(budget) != experiment:
        runner._scenes.clear()
        runner._current.clear()
        _experiment[budget] = experiment
    return runner


def _enter(variant: str, client_versions: dict) -> dict:
    """Set this worker up (idempotent) and say where the task runs."""
    from distributed import get_worker

    worker = get_worker()
    cluster.prepare(variant, cluster.worker_threads(worker))
    mine = versions()
    if mine != client_versions:
        raise cluster.WorkerSetupError(
            f"worker {worker.address} on {socket.gethostname()} has {mine}, the client "
            f"{client_versions}: install the same versions on every host")
    return {"host": socket.gethostname(), "worker": worker.address}


def _compile_times(runner: Runner, jobs: Iterable[Job]) -> dict[str, float]:
    return {j.structure_key: runner.compile_seconds[j.structure_key] for j in jobs
            if j.structure_key in runner.compile_seconds}


def render_unit(variant: str, client_versions: dict, budget: Budget, job: Job) -> dict:
    """A worker task: one converged render. ``{"images": {key: (image, meta)}, ...}``."""
    with cluster.RENDER_LOCK:  # one render at a time per worker, with all its threads
        where = _enter(variant, client_versions)
        runner = _worker_runner(budget, job.experiment)
        image, meta = runner.render(job)
        return {"images": {job.key: (image, {**meta, **where})}, "where": where,
                "compile": _compile_times(runner, [job])}


def ladder_unit(variant: str, client_versions: dict, budget: Budget, jobs: Sequence[Job],
                converged: dict) -> dict:
    """A worker task: one batch of timed ladders, rendered A B A B ... on this worker.
    ``converged`` maps each target key to its image's two halves, each an image or a
    :func:`render_unit` result; the ladders meet their mean, as in-process."""
    with cluster.RENDER_LOCK:
        where = _enter(variant, client_versions)
        runner = _worker_runner(budget, jobs[0].experiment)

        def image(v):
            return next(iter(v["images"].values()))[0] if isinstance(v, dict) else v

        images = {k: (0.5 * (image(a).astype(np.float64) + image(b))).astype(np.float32)
                  for k, (a, b) in converged.items()}
        out = runner.render_ladders(jobs, images)
        return {"images": {k: (img, {**meta, **where}) for k, (img, meta) in out.items()},
                "where": where, "compile": _compile_times(runner, jobs)}


def table_unit(variant: str, client_versions: dict, budget: Budget, renders: Callable) -> dict:
    """A worker task: a table's render unit, ``renders(budget)``. The worker drops the
    scenes it holds first, as the in-process runner has when it reaches the tables."""
    with cluster.RENDER_LOCK:
        where = _enter(variant, client_versions)
        for runner in _runners.values():
            runner._scenes.clear()
            runner._current.clear()
        _experiment.clear()
        return {"rendered": renders(budget), "where": where}


# ------------------------------------------------------------ the client


@dataclass
class Connection:
    """A Dask client and, for ``--workers``, the LocalCluster it started."""

    client: object
    local: object | None = None

    def info(self) -> dict:
        """The scheduler and its workers (address, host, threads), for the report header."""
        workers = self.client.scheduler_info(n_workers=-1)["workers"]
        return {"scheduler": self.client.scheduler.address, "local": self.local is not None,
                "workers": [{"address": a, "host": w.get("host"), "threads": w.get("nthreads")}
                            for a, w in sorted(workers.items())]}

    def summary(self) -> dict | None:
        """:meth:`info`, or None where the cluster no longer answers."""
        try:
            return self.info()
        except Exception:  # a broken cluster must not hide the error that broke the run
            return None

    def close(self) -> None:
        self.client.close()
        if self.local is not None:
            self.local.close()


def default_threads(workers: int) -> int:
    """Threads per worker of ``--workers N`` without ``--threads-per-worker``: this
    machine's cores shared out, at least one."""
    return max(1, (os.cpu_count() or 1) // workers)


def connect(workers: int | None = None, threads_per_worker: int | None = None,
            scheduler: str | None = None, variant: str | None = None) -> Connection:
    """A client of the scheduler at ``scheduler``, or of a new LocalCluster of ``workers``
    processes with ``threads_per_worker`` threads each (default: cores // workers). Every
    worker, present or joining later, gets :class:`mi_local.study.cluster.WorkerSetup`."""
    import mitsuba as mi
    from distributed import Client, LocalCluster

    variant = variant or mi.variant()
    local = None
    if scheduler:
        try:
            client = Client(scheduler, timeout=CONNECT_SECONDS)
        except (OSError, TimeoutError) as exc:
            raise UsageError(f"--scheduler {scheduler}: cannot connect ({exc})") from exc
        try:
            client.wait_for_workers(1, timeout=CONNECT_SECONDS)
        except (OSError, TimeoutError) as exc:
            client.close()
            raise UsageError(f"--scheduler {scheduler}: no worker joined within "
                             f"{CONNECT_SECONDS} s (start one with: dask worker {scheduler} "
                             "--preload mi_local.study.cluster)") from exc
    else:
        threads = threads_per_worker or default_threads(workers)
        local = LocalCluster(n_workers=workers, threads_per_worker=threads, processes=True,
                             dashboard_address=":0", silence_logs=logging.ERROR,
                             preload=["mi_local.study.cluster"],
                             env={cluster.ENV_VARIANT: variant,
                                  cluster.ENV_OWN_GROUP: "1"})
        client = Client(local)
    client.register_plugin(cluster.WorkerSetup(variant))
    return Connection(client, local)


class ClusterRunner(Runner):
    """A :class:`Runner` whose renders run on a Dask cluster; see the module docstring.

    Call :meth:`submit` with every job of the run first (it loads the cache hits and
    sends the rest); :meth:`run` then waits for an experiment's results and reduces
    them exactly as the in-process runner does."""

    def __init__(self, budget: Budget, cache: RenderCache, client, progress: bool = True,
                 log: Callable[[str], None] | None = None):
        super().__init__(budget, cache, progress=progress, log=log)
        import mitsuba as mi

        self.client = client
        self.variant = mi.variant()
        self.versions = versions()
        self._done: dict[str, tuple[np.ndarray, dict]] = {}  # key -> (image, meta)
        self._uses: Counter[str] = Counter()  # key -> experiments still to use it
        self._futures: dict[object, tuple[Job, ...]] = {}  # pending future -> its jobs
        self._sent: dict[str, object] = {}  # converged key -> its future
        self._completed = None  # distributed.as_completed over the futures
        self._keys: dict[str, list[str]] = {}  # experiment -> its jobs' keys
        self._units: dict[str, object] = {}  # a table render unit's cache key -> its future

    # ------------------------------------------------------------ sending

    def submit(self, jobs: Sequence[Job], units: Sequence[Callable] = ()) -> None:
        """Send the tables' render ``units`` the cache lacks (first: they are the longest),
        load the cache hits and send every other render unit and ladder batch."""
        from distributed import as_completed

        args = (self.variant, self.versions, self.budget)
        for renders in units:
            key = unit_key(renders, self.budget)
            if key not in self._units and not self.cache.contains(key):
                self._units[key] = self.client.submit(
                    table_unit, *args, renders, key=f"mi-local-unit-{key}", retries=RETRIES)
        batches: dict[tuple[str, int], list[Job]] = {}
        for job in jobs:
            self._keys.setdefault(job.experiment, []).append(job.key)
            self._uses[job.key] += 1
            if self._uses[job.key] > 1 or self._hit(job):
                self.tick(job, cached=True)  # a key met twice: in-process, a cache hit
            elif job.role == "converged":
                fut = self.client.submit(render_unit, *args, job, key=f"mi-local-render-{job.key}",
                                         retries=RETRIES)
                self._sent[job.key] = fut
                self._futures[fut] = (job,)
            else:
                batches.setdefault((job.experiment, job.batch), []).append(job)
        scattered: dict[str, object] = {}
        halves = {k[0]: k for k in (converged_keys(j.setup, self.budget)
                                    for j in jobs if j.role == "converged")}

        def remote(k: str):
            if k in self._sent:
                return self._sent[k]
            if k not in scattered:  # a cache hit: sent to the cluster once
                scattered[k] = self.client.scatter(self._done[k][0], hash=False)
            return scattered[k]

        for todo in batches.values():
            converged = {t: [remote(k) for k in halves[t]]
                         for t in sorted({t for j in todo for t in j.targets})}
            key = make_key({"ladders": [j.key for j in todo]})
            fut = self.client.submit(ladder_unit, *args, todo, converged,
                                     key=f"mi-local-ladders-{key}", retries=RETRIES)
            self._futures[fut] = tuple(todo)
        self._completed = as_completed(list(self._futures))

    def _hit(self, job: Job) -> bool:
        hit = self.cache.load(job.key)
        if hit is not None:
            self._done[job.key] = hit
        return hit is not None

    # ------------------------------------------------------------ receiving

    def wait_for(self, keys: Iterable[str]) -> None:
        """Take completed futures (any experiment's) until ``keys`` are all done; each result
        is stored in the cache once. Ctrl-C (or an error) cancels what is still pending."""
        missing = set(keys) - self._done.keys()
        try:
            while missing:
                fut = next(self._completed, None)
                if fut is None:  # every future is in, and still some are missing
                    raise RuntimeError(f"the cluster returned no result for {len(missing)} "
                                       f"render(s), e.g. {sorted(missing)[0]}")
                self._receive(fut)
                missing -= self._done.keys()
        except BaseException:
            self.cancel()
            raise

    def _receive(self, fut) -> None:
        jobs = self._futures.pop(fut)
        result = fut.result()  # a task's error is raised here, with its message
        for job in jobs:
            image, meta = result["images"][job.key]
            self.cache.store(job.key, image, meta)
            self._done[job.key] = image, meta
            self.rendered += 1
            self._set_desc(f"{job.experiment}: {job.setup.label} ({result['where']['worker']})")
            self.tick(job, cached=False)
        for skey, seconds in result["compile"].items():
            if skey not in self.compile_seconds:
                self.compile_seconds[skey] = seconds
                key = make_key({"compile": skey})
                if not self.cache.contains(key):
                    self.cache.store(key, np.zeros(1, np.float32), {
                        "compile_seconds": seconds, "setup": jobs[0].setup.label})
        self._sent.pop(jobs[0].key, None)
        fut.release()

    def cancel(self) -> None:
        """Cancel every pending future (finished results are already cached)."""
        pending = [*self._futures, *self._units.values()]
        if pending:
            self.client.cancel(pending)
            self._futures.clear()
            self._units.clear()

    # ------------------------------------------------------------ the runner's steps

    def render(self, job: Job) -> tuple[np.ndarray, dict]:
        got = self._done.get(job.key)
        return got if got is not None else super().render(job)

    def table_renders(self, renders: Callable) -> tuple[np.ndarray, dict]:
        """A table's render unit: the worker's result, stored in the cache once (or, not
        sent, a cache hit or a run here)."""
        fut = self._units.pop(unit_key(renders, self.budget), None)
        if fut is None:
            return super().table_renders(renders)
        self._set_desc(f"waiting for {renders.__qualname__}")
        try:
            result = fut.result()
        except BaseException:
            self.cancel()
            raise
        return self.cache.once(unit_key(renders, self.budget), lambda: result["rendered"])

    def render_ladders(self, jobs, converged):
        if all(j.key in self._done for j in jobs):
            return {j.key: self._done[j.key] for j in jobs}
        return super().render_ladders(jobs, converged)

    def run(self, plan: ExperimentPlan):
        keys = self._keys.get(plan.name, [])
        self.wait_for(keys)
        measured = super().run(plan)
        for key in keys:  # bounded memory: keep what a later experiment still needs
            self._uses[key] -= 1
            if self._uses[key] <= 0:
                self._done.pop(key, None)
        return measured

    def _reduce_pair(self, pp: PairPlan, images, *args, **kwargs):
        numbers, *rest = super()._reduce_pair(pp, images, *args, **kwargs)
        timed_by = []
        for k, (emp, ref) in enumerate(zip(pp.empirical.ladders, pp.reference.ladders,
                                           strict=True)):
            e, r = images.get(emp), images.get(ref)
            if e is None or r is None:
                continue
            timed_by.append({"seed": k, "empirical": _where(e[1]), "reference": _where(r[1])})
        numbers["timed_by"] = timed_by
        return (numbers, *rest)


def _where(meta: dict) -> dict:
    """Who timed a ladder (nulls: in-process, by an earlier run without a cluster)."""
    return {"host": meta.get("host"), "worker": meta.get("worker")}
