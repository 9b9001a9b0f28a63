"""The Renderer: the one place that loads, compiles, changes and renders scenes.

Every scene the study, the benchmarks, the stability table and ``mi-local convert``
use is loaded here (:func:`load_scene`, :func:`load_setup`), and every render of one
runs through a :class:`Renderer`, in this process or on a Dask worker: untimed
(:meth:`Renderer.once`, :meth:`Renderer.converge`), timed (:meth:`Renderer.timed_pass`,
:meth:`Renderer.timed_once`; the clock of :func:`mi_local.render.timed` stops after
``dr.sync_thread()``), compiled apart (:meth:`Renderer.compile`, whose seconds are
the compile time) or differentiable (:meth:`Renderer.differentiable`, the steps of a
descent: :meth:`Renderer.gradient`).
``tests/test_renderer.py`` fails where another module calls ``mi.load_*``,
``mi.render`` or the rendering helpers of :mod:`mi_local.render`.

**What counts as a scene.** A scene is what has a sensor and is rendered. A plugin
loaded alone to call its ``eval``, ``sample`` or ``pdf`` (the BRDF-space fits and
slices, the stability table's rows) is not one: it compiles no render kernel and has
no image to time. It is loaded here all the same (:func:`load_plugin`, which refuses a
scene), so that every Mitsuba load of the package has one home.

**Frozen renders.** A render's fixed cost at 64 x 64 is mostly Python tracing the
integrator and its plugins again at every ``mi.render`` call. With ``freeze=True`` the
scenes the renderer holds (:meth:`Renderer.scene`) are rendered through one
:class:`mi_local.render.Frozen` launch per scene where the render is not timed:
converged parts and image-space fit renders. A scene's parameters that are not Dr.Jit
arrays (the ``homogeneous`` medium's ``scale``) key its recordings, so a sweep of one
records again where a traced render would compile again; before that, absorbing_glass's
frozen sweep replayed its first scale's medium at every scale. A scene whose recording
fails (``whitted``'s flat and Gouraud shading) is traced, and counted
(:meth:`Renderer.take_freeze`; the report's header ``frozen``). The steps of a
gradient descent (:meth:`Renderer.gradient`: render, loss, adjoint pass) are frozen
alike, one :class:`mi_local.render.FrozenStep` per descent: fit_by_gradient's 250
quick steps traced the integrator twice each. A quick report frozen
and traced (``--threads 1``, so that no atomic addition orders differently) gives the
same bits in every cache entry. Timed renders (the ladders' passes and their warm-up,
the benchmark) and the compile measurement are traced either way, so a render time
means one ``mi.render`` call as a Python user makes it, tracing included, after
``dr.sync_thread()``.
"""

from __future__ import annotations

import contextlib
from collections import OrderedDict
from collections.abc import Callable, Iterable, Mapping, Sequence
from pathlib import Path
from typing import Protocol

import numpy as np

from mi_local import render as clock
from mi_local.study import scenes
from mi_local.study.spec import Budget, Setup

SCENES_KEPT = 12  # loaded scenes kept at once (least recently used go first)
WARM_SEED = 12345  # warm-up renders: untimed, their pixels unused


def load_scene(scene: str | Path | Mapping, overrides: Mapping[str, Mapping] | None = None,
               defines: Mapping[str, object] | None = None, *,
               updates: Mapping[str, Mapping] | None = None):
    """Load a scene file edited by :func:`~mi_local.study.scenes.scene_xml` (relative paths
    resolved from its folder, ``defines`` fill its ``$`` parameters), or a ``mi.load_dict``
    scene dict."""
    import mitsuba as mi

    if isinstance(scene, Mapping):
        if overrides or defines or updates:
            raise ValueError("a scene dict takes no overrides, defines or updates: edit the dict")
        return mi.load_dict(dict(scene))
    folder = scenes.find_scene(scene).parent
    resolver = mi.file_resolver()
    if str(folder) not in [str(p) for p in resolver]:
        resolver.prepend(str(folder))
    return mi.load_string(scenes.scene_xml(scene, overrides, updates=updates),
                          **{k: str(v) for k, v in (defines or {}).items()})


def load_setup(setup: Setup, res: int):
    """The setup's scene, loaded (a scene dict as it is; a file at ``res`` x ``res``)."""
    if isinstance(setup.scene, Mapping):
        return load_scene(setup.scene)
    return load_scene(setup.scene, setup.overrides, {"res": res, **setup.defines})


def load_plugin(spec: Mapping):
    """One plugin (a BSDF, an emitter, a texture) from its ``mi.load_dict`` dict (see
    :func:`~mi_local.study.scenes.plugin_dict`), to evaluate alone; a scene is refused
    (it is loaded by :func:`load_scene`)."""
    import mitsuba as mi

    if spec.get("type") == "scene":
        raise ValueError("load_plugin: a scene dict; load it with load_scene")
    return mi.load_dict(dict(spec))


class FreezeCounts:
    """Untimed renders of held scenes, and gradient steps (:meth:`Renderer.gradient`), by
    path: ``frozen`` (through a recording; ``recorded`` of them traced and recorded it,
    the others replayed it), ``fallback`` (traced after the scene's recording failed)
    and ``failed`` (setup or descent label -> the recording's error)."""

    def __init__(self) -> None:
        self.frozen = 0
        self.recorded = 0
        self.fallback = 0
        self.failed: dict[str, str] = {}

    def add(self, launch: clock.Frozen, label: str | None) -> None:
        self.frozen += launch.replays
        self.recorded += launch.recorded
        self.fallback += launch.fallbacks
        if launch.failed is not None:
            self.failed.setdefault(label or "?", launch.failed)

    def merge(self, other: FreezeCounts) -> None:
        self.frozen += other.frozen
        self.recorded += other.recorded
        self.fallback += other.fallback
        for label, why in other.failed.items():
            self.failed.setdefault(label, why)

    def as_dict(self) -> dict:
        return {"frozen": self.frozen, "recorded": self.recorded, "fallback": self.fallback,
                "failed": dict(self.failed)}


class SceneJob(Protocol):
    """What the renderer reads of a :class:`~mi_local.study.planning.plan.Job`."""

    setup: Setup
    structure_key: str
    experiment: str
    traverse: tuple[tuple[str, str], ...]


def _can_freeze() -> bool:
    import drjit as dr
    import mitsuba as mi

    return dr.is_jit_v(mi.Float)  # a scalar variant has no kernel to record


class Renderer:
    """Loads, compiles, changes in place and renders scenes; in this process or on a
    worker. Holds one experiment's scenes at a time (scenes of several experiments alive
    at once broke a whitted render: "jit_var_gather_packet(): attempted to gather from
    an empty array", seen in shading_modes after ambient_vs_global's scenes), and of
    those a unit's scope only where the unit names one (:meth:`hold`: a pair's two
    scenes; Dr.Jit traces every live BSDF and emitter into each render kernel).

    ``budget``: the study's (its ``res`` is the scenes'); ``res`` alone serves the
    benchmark, the stability table and previews. ``freeze``: render held scenes' untimed
    renders through ``dr.freeze`` (see the module docstring)."""

    def __init__(self, budget: Budget | None = None, say: Callable[[str], None] | None = None,
                 *, res: int | None = None, freeze: bool = False):
        self.budget = budget
        self.res = res if res is not None else (budget.res if budget is not None else None)
        self.say = say or (lambda text: None)
        self.freeze = freeze
        self._scenes: OrderedDict[str, object] = OrderedDict()  # structure key -> scene
        self._current: dict[str, dict] = {}  # structure key -> params last applied
        self._launch: dict[int, clock.Frozen] = {}  # id(held scene) -> its frozen launch
        self._labels: dict[int, str] = {}  # id(held scene) -> its setup's label
        #: untimed renders replayed (or recorded) frozen and traced after a failed
        #: recording, and the setups whose recording failed (label -> why), not yet taken
        #: by :meth:`take_freeze`
        self._freeze = FreezeCounts()
        self._experiment: str | None = None
        #: structure key -> (compile seconds, whitted's lighting pass seconds, setup label),
        #: as measured here and not yet taken by :meth:`take_compiles`
        self._compiles: dict[str, tuple[float, float | None, str]] = {}
        self._measured: set[str] = set()  # structure keys whose compile was measured here

    # ------------------------------------------------------------ held scenes

    def enter(self, experiment: str, scenes: Sequence[SceneJob] = ()) -> None:
        """Work for ``experiment`` next: drop another experiment's scenes; hold ``scenes``
        (a unit's scope, :attr:`~mi_local.study.planning.plan.Unit.scenes`) where given."""
        if experiment != self._experiment:
            self.drop_scenes()
            self._experiment = experiment
        if scenes:
            self.hold(scenes)

    def hold(self, jobs: Iterable[SceneJob]) -> None:
        """Hold exactly the scenes of ``jobs`` (one per structure), each loaded, given its
        job's parameters and compiled. Dr.Jit traces every live BSDF and emitter into a
        render kernel (and a scene's environment emitter as a literal), so another set of
        live scenes is another kernel: where the held set differs, all go, and the new
        set is loaded in order before any of it compiles. A set loaded again in the same
        order takes the same registry ids, so its kernels come from Dr.Jit's cache."""
        jobs = list({j.structure_key: j for j in jobs}.values())
        if set(self._scenes) == {j.structure_key for j in jobs}:
            return
        self._drop()
        loaded = [(job, self._load(job)) for job in jobs]
        for job, scene in loaded:
            self._compiled(job, scene)

    def drop_scenes(self) -> None:
        self._drop()
        self._experiment = None

    def _drop(self) -> None:
        self._scenes.clear()
        self._current.clear()
        for key in list(self._launch):
            self._retire(key)  # a recording holds its scene's variables

    def _retire(self, scene_id: int) -> None:
        launch = self._launch.pop(scene_id, None)
        label = self._labels.pop(scene_id, None)
        if launch is not None:
            self._freeze.add(launch, label)

    def take_freeze(self) -> FreezeCounts:
        """The frozen and fallback render counts since the last call (held scenes'
        included)."""
        out = FreezeCounts()
        out.merge(self._freeze)
        for scene_id, launch in self._launch.items():
            out.add(launch, self._labels.get(scene_id))
            launch.replays = launch.recorded = launch.fallbacks = 0
        self._freeze = FreezeCounts()
        return out

    def take_compiles(self) -> dict[str, tuple[float, float | None, str]]:
        out, self._compiles = self._compiles, {}
        return out

    def load(self, setup: Setup):
        """The setup's scene at this renderer's resolution, not held (for a look at its
        geometry, or a benchmark that holds its own)."""
        return load_setup(setup, self.res)

    def scene(self, job: SceneJob):
        """The job's scene: held, or loaded, given the job's parameters and compiled
        (the compile seconds kept for :meth:`take_compiles`)."""
        scene = self._scenes.get(job.structure_key)
        if scene is not None:
            self._scenes.move_to_end(job.structure_key)
            return scene
        while len(self._scenes) >= SCENES_KEPT:  # bounded memory
            gone, old = self._scenes.popitem(last=False)
            self._current.pop(gone, None)
            self._retire(id(old))
        scene = self._load(job)
        self._compiled(job, scene)
        return scene

    def _load(self, job: SceneJob):
        """Load and hold the job's scene with its parameters, not compiled yet."""
        self.say(f"{job.experiment}: loading {job.setup.label}")
        scene = self.load(job.setup)
        self._scenes[job.structure_key] = scene
        self._current[job.structure_key] = {}
        if self.freeze and _can_freeze():
            self._launch[id(scene)] = clock.Frozen()
            self._labels[id(scene)] = job.setup.label
        self.apply(job, scene)
        return scene

    def _compiled(self, job: SceneJob, scene) -> None:
        """Trace and compile a loaded scene before a timed render; keep the seconds. A
        structure measured before is not warmed again on a reload (its ladder warms the
        kernels it times, :func:`~mi_local.study.execution.execute.ladder_unit`)."""
        if job.structure_key in self._measured:
            return
        self._measured.add(job.structure_key)
        seconds = self.compile(scene)
        # whitted's per-vertex lighting pass (inside every render), reported apart as well
        lighting = getattr(scene.integrator(), "vertex_pass_seconds", None) or None
        self._compiles[job.structure_key] = (seconds, lighting, job.setup.label)

    def apply(self, job: SceneJob, scene) -> bool:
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

    def ready(self, job: SceneJob):
        """The job's scene, loaded, compiled and with the job's parameters."""
        scene = self.scene(job)
        self.apply(job, scene)
        return scene

    # ------------------------------------------------------------ renders

    def _untimed(self, scene) -> clock.Launch:
        """A held scene's frozen launch where there is one, else the traced one."""
        return self._launch.get(id(scene), clock.traced)

    def pass_spps(self) -> tuple[int, ...]:
        """The spp of the timed passes this renderer runs: the budget's ladder passes
        (1 spp without a budget)."""
        return tuple(self.budget.passes()) if self.budget is not None else (1,)

    def compile(self, scene, seed: int = WARM_SEED, spps: Iterable[int] | None = None
                ) -> float:
        """Trace and compile the kernels of ``scene``'s passes of ``spps`` (default:
        :meth:`pass_spps`), two traced renders each, untimed as renders; their compile
        seconds (:func:`mi_local.render.warm_up`)."""
        return clock.warm_up(scene, seed, spps=self.pass_spps() if spps is None else spps)

    def warm(self, scene, seed: int = WARM_SEED) -> None:
        """One traced render per kernel of the timed passes (:func:`mi_local.render.
        kernel_spps`), untimed: compiled again where a parameter that is not a Dr.Jit
        array changed, and traced, not replayed, where the untimed renders were frozen."""
        for spp in clock.kernel_spps(self.pass_spps()):
            clock.render_once(scene, spp, seed)

    def once(self, scene, spp: int, seed: int, sensor: int = 0) -> np.ndarray:
        """One untimed render (frozen where the scene is held)."""
        return clock.render_once(scene, spp, seed, sensor, self._untimed(scene))

    def converge(self, scene, spp: int, seed: int, max_pass_spp: int | None = None
                 ) -> clock.RenderResult:
        """``spp`` in passes of at most ``max_pass_spp`` (frozen where the scene is held:
        its ``seconds`` are those of the frozen path)."""
        return clock.render(scene, spp, seed, max_pass_spp=max_pass_spp,
                            launch=self._untimed(scene))

    def timed_once(self, scene, spp: int, seed: int, sensor: int = 0
                   ) -> tuple[np.ndarray, float]:
        """(image, seconds) of one traced render."""
        return clock.timed_once(scene, spp, seed, sensor)

    def timed_pass(self, scene, spp: int, seed: int, min_seconds: float
                   ) -> tuple[np.ndarray, float, int, float]:
        """A traced pass repeated to ``min_seconds`` (:func:`mi_local.render.timed_pass`)."""
        return clock.timed_pass(scene, spp, seed, min_seconds)

    def calibrate(self, scene, spp: int) -> tuple[np.ndarray, float, float]:
        """(image, warm render seconds, compile seconds): :func:`mi_local.render.timed_render`."""
        return clock.timed_render(scene, spp)

    @contextlib.contextmanager
    def variant(self, name: str):
        """Work in variant ``name`` (the prism's ``llvm_ad_spectral``: a table's render unit
        never switches it itself), then back in the one it found."""
        import mitsuba as mi

        import mi_local

        previous = mi.variant()
        mi_local.register(name)
        try:
            yield self
        finally:
            mi_local.register(previous)

    def differentiable(self, scene, params, spp: int, seed: int, seed_grad: int = 0):
        """A differentiable ``mi.render`` with ``params`` (traced, not evaluated): the
        caller's ``dr.backward`` or ``dr.forward_to`` follows, timed by the caller with
        :func:`mi_local.render.timed`."""
        import mitsuba as mi

        return mi.render(scene, params, spp=spp, seed=seed, seed_grad=seed_grad)

    @contextlib.contextmanager
    def gradient(self, scene, loss: clock.Loss, label: str = "gradient steps"):
        """The steps of a gradient descent on ``scene``: yields ``step(spp, seed, seed_grad,
        *args) -> image``, which renders with the scene's parameters and backpropagates
        ``loss(image, *args)`` (:func:`mi_local.render.traced_step`; untimed). Frozen
        where this renderer freezes (one :class:`mi_local.render.FrozenStep`, dropped
        with the block, its steps counted by :meth:`take_freeze` under ``label``)."""
        launch = clock.FrozenStep(loss) if self.freeze and _can_freeze() else None

        def step(spp: int, seed: int, seed_grad: int, *args):
            if launch is None:
                return clock.traced_step(scene, loss, spp, seed, seed_grad, *args)
            return launch(scene, spp, seed, seed_grad, *args)

        try:
            yield step
        finally:
            if launch is not None:
                self._freeze.add(launch, label)
