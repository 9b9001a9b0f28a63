"""The study's units on a Dask cluster: ``mi-local report --workers N`` or ``--scheduler ADDRESS``.

:class:`DaskExecutor` is the in-process :class:`~mi_local.study.execution.execute.Executor`
with one step moved: running the units. Planning, keys, the reduction into
numbers and the cache stay on the client; every unit goes to the workers as soon
as it is submitted (:mod:`mi_local.study.execution.execute` lists the kinds), in this order:

* the BRDF-space mapping fits (before planning) and the tables' render units
  (:attr:`mi_local.study.spec.Table.renders`: the gradient fits, the dispersion prism,
  the stability rows), the longest units, which the client ran alone before;
* one task per converged part (setup = scene + parameters, variant, spp, seed);
* one task per ladder batch (a pair's two timed A/B ladders at one seed index), so
  both sides of a timing comparison run on the same worker, in turn; it depends on
  the converged parts its rungs are measured against;
* one task per mapped pair's image-space fit, depending on both sides' parts.

A task runs the unit's own function on a worker-local
:class:`~mi_local.study.execution.renderer.Renderer` (scenes stay loaded between tasks, as
in-process), so a distributed run computes the same pixels with the same code:
with fixed seeds its images are bit-identical and its metrics equal; only timings
differ. Each task first runs :func:`mi_local.study.execution.cluster.prepare` and checks that
the worker has the client's library versions (they are part of every cache key).

Results come back to the client, which writes each output to the cache once,
atomically, as the futures complete (:func:`distributed.as_completed`), and moves
the progress bar. A worker that dies mid-task loses nothing but that task, which
Dask runs again on another worker (a dead worker's held results are recomputed
from their tasks); nothing a worker does touches the cache. Ctrl-C cancels the
pending futures; what finished is cached. The host and worker that timed each
pair are recorded in its ladders' cache entries and in the pair's ``timed_by``.

Only this module and :mod:`mi_local.study.execution.cluster` import Dask; the in-process
default never does.
"""

from __future__ import annotations

import logging
import os
import socket
import time
from collections.abc import Iterable, Mapping
from dataclasses import dataclass

from mi_local._cliutil import UsageError
from mi_local.study.execution import cluster
from mi_local.study.execution.cache import RenderCache, make_key
from mi_local.study.execution.execute import Executor, Outputs, Progress, Unit
from mi_local.study.execution.renderer import Renderer
from mi_local.study.spec import Budget
from mi_local.versions import versions

#: a task that raised is tried this many more times (a killed worker is handled by
#: Dask's rescheduling, up to ``distributed.scheduler.allowed-failures``)
RETRIES = 1
CONNECT_SECONDS = 30  # for the scheduler to answer, and for its first worker

# ------------------------------------------------------------ on a worker

#: worker process: one Renderer per (budget, freeze)
_renderers: dict[tuple[Budget, bool], Renderer] = {}
#: the kinds whose outputs record where they were made (the timed renders)
WHERE_KINDS = ("converged", "ladder")


def worker_renderer(budget: Budget, freeze: bool = False) -> Renderer:
    """This worker's :class:`~mi_local.study.execution.renderer.Renderer` for ``budget``
    (its untimed renders frozen or not: ``freeze``)."""
    renderer = _renderers.get((budget, freeze))
    if renderer is None:
        renderer = _renderers[budget, freeze] = Renderer(budget, freeze=freeze)
    return renderer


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


def run_task(variant: str, client_versions: dict, budget: Budget, unit: Unit,
             inputs: Mapping[str, dict], freeze: bool = False) -> dict:
    """A worker task: ``unit`` on this worker's renderer. ``inputs`` maps each key the
    unit reads to the result of the task that made it (or of a scatter of a cache
    hit): ``{"outputs": {key: (array, meta)}, ...}``. Returns the unit's outputs,
    where it ran and the compile times it measured."""
    with cluster.RENDER_LOCK:  # one task at a time per worker, with all its threads
        where = _enter(variant, client_versions)
        renderer = worker_renderer(budget, freeze)
        for other in _renderers.values():  # one experiment's scenes alive at once
            if other is not renderer:
                other.drop_scenes()
        renderer.enter(unit.experiment, unit.scenes)
        made = unit.fn(renderer, {k: v["outputs"][k] for k, v in inputs.items()}, *unit.args)
        if unit.kind in WHERE_KINDS:
            made = {k: (image, {**meta, **where}) for k, (image, meta) in made.items()}
        return {"outputs": made, "where": where, "compile": renderer.take_compiles(),
                "freeze": renderer.take_freeze()}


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
    worker, present or joining later, gets :class:`mi_local.study.execution.cluster.WorkerSetup`."""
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
                             "--preload mi_local.study.execution.cluster)") from exc
    else:
        threads = threads_per_worker or default_threads(workers)
        local = LocalCluster(n_workers=workers, threads_per_worker=threads, processes=True,
                             dashboard_address=":0", silence_logs=logging.ERROR,
                             preload=["mi_local.study.execution.cluster"],
                             env={cluster.ENV_VARIANT: variant,
                                  cluster.ENV_OWN_GROUP: "1"})
        client = Client(local)
    client.register_plugin(cluster.WorkerSetup(variant))
    return Connection(client, local)


class DaskExecutor(Executor):
    """An :class:`~mi_local.study.execution.execute.Executor` whose units run on a Dask cluster;
    see the module docstring. :meth:`submit` sends what the cache lacks at once;
    :meth:`result` waits for a unit's outputs, taking every other result that
    completes meanwhile."""

    records_where = True

    def __init__(self, budget: Budget, cache: RenderCache, client,
                 progress: Progress | None = None, *, freeze: bool = True):
        super().__init__(budget, cache, progress, freeze=freeze)
        import mitsuba as mi

        self.client = client
        self.variant = mi.variant()
        self.versions = versions()
        self._pending: dict[object, Unit] = {}  # future -> its unit
        self._making: dict[str, object] = {}  # output key -> the future that makes it
        self._scattered: dict[str, object] = {}  # a cache hit sent to the cluster once
        self._completed = None  # distributed.as_completed over the futures
        self.wait_seconds = 0.0  # time the client spent waiting for a result

    # ------------------------------------------------------------ sending

    def submit(self, todo: Iterable[Unit]) -> None:
        """Load the cache hits and send every other unit (in the order given)."""
        from distributed import as_completed

        todo = list(todo)
        super().submit(todo)
        sent = []
        for unit in todo:
            if any(k in self._making for k in unit.outputs):
                self.progress.tick(unit.steps, f"{unit.experiment}: {unit.label} (cached)")
                continue  # met twice: in-process, a cache hit
            hits, rest = self._known(unit)
            if hits and unit.steps:
                self.progress.tick(len(hits), f"{unit.experiment}: {unit.label} (cached)")
            if rest is None:
                continue
            unit = rest
            inputs = {k: self._remote(k) for k in unit.inputs}
            fut = self.client.submit(run_task, self.variant, self.versions, self.budget, unit,
                                     inputs, self.freeze,
                                     key=f"mi-local-{unit.kind}-{make_key(unit.outputs)}",
                                     retries=RETRIES)
            self._pending[fut] = unit
            for key in unit.outputs:
                self._making[key] = fut
            sent.append(fut)
        if self._completed is None:
            self._completed = as_completed(sent)
        else:
            self._completed.update(sent)

    def _remote(self, key: str):
        """What a task reads ``key`` from: the future that makes it, or the cached value,
        scattered once, in a task result's shape."""
        if key in self._making:
            return self._making[key]
        if key not in self._scattered:
            value = self._input(key)
            self._scattered[key] = self.client.scatter({key: {"outputs": {key: value}}},
                                                       hash=False)[key]
        return self._scattered[key]

    # ------------------------------------------------------------ receiving

    def result(self, unit: Unit) -> Outputs:
        """The unit's outputs, once its task (or a cache hit) has them; a unit not
        submitted is sent now. Ctrl-C (or an error) cancels what is still pending."""
        if not all(k in self._held or k in self._making for k in unit.outputs):
            self.submit([unit])
        missing = set(unit.outputs) - self._held.keys()
        try:
            while missing:
                t0 = time.perf_counter()
                fut = next(self._completed, None)
                self.wait_seconds += time.perf_counter() - t0
                if fut is None:  # every future is in, and still some are missing
                    raise RuntimeError(f"the cluster returned no result for {len(missing)} "
                                       f"output(s), e.g. {sorted(missing)[0]}")
                self._receive(fut)
                missing -= self._held.keys()
        except BaseException:
            self.cancel()
            raise
        return {k: self._held[k] for k in unit.outputs}

    def _receive(self, fut) -> None:
        unit = self._pending.pop(fut)
        result = fut.result()  # a task's error is raised here, with its message
        self.progress.say(f"{unit.experiment}: {unit.label} ({result['where']['worker']})")
        self.finish(unit, result["outputs"])
        self.note_compiles(result["compile"])
        self.frozen.merge(result["freeze"])
        for key in unit.outputs:
            self._making.pop(key, None)
        fut.release()

    def release(self, keys: Iterable[str]) -> None:
        keys = list(keys)
        super().release(keys)
        for key in keys:
            if key not in self._held:
                gone = self._scattered.pop(key, None)
                if gone is not None:
                    gone.release()

    def cancel(self) -> None:
        """Cancel every pending future (finished results are already cached)."""
        if self._pending:
            self.client.cancel(list(self._pending))
            self._pending.clear()
            self._making.clear()

    def end_experiment(self) -> None:
        """Nothing here: the workers keep one experiment's scenes and drop them as the
        next experiment's task arrives."""

    def close(self) -> None:
        self.cancel()
