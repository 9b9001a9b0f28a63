"""A unit's scenes (its scope): the renderer holds a pair's two scenes and nothing else
while the pair's units run, so the kernels it compiles are the pair's, and a scope
loaded again launches the kernels it compiled the first time.

Why: Dr.Jit traces every live BSDF and emitter into a render kernel and bakes the
scene's environment emitter in as a literal registry id. With every scene of an
experiment alive, each setup's kernels held all of them, and each scene loaded after
another compiled its kernels again (the quick convert compiled 22 kernels, 12 since).
"""

from __future__ import annotations

from test_renderer import _Job, _kernels

from mi_local import render as clock
from mi_local.study.execution import execute
from mi_local.study.execution.renderer import Renderer
from mi_local.study.spec import BUDGETS, Setup


def _job(material: str, key: str) -> _Job:
    return _Job(Setup(material, overrides={"material": {"type": material}},
                      defines={"max_depth": 3}), key)


def _compiled(work) -> int:
    """Kernels Dr.Jit compiled (or loaded from disk) during ``work()``."""
    before = clock.kernels_compiled()
    work()
    return clock.kernels_compiled() - before


def test_the_renderer_holds_exactly_a_units_scenes():
    r = Renderer(BUDGETS["tiny"], res=8)
    pair = [_job("phong", "a"), _job("roughconductor", "b")]
    r.enter("test", pair)
    assert list(r._scenes) == ["a", "b"]
    held = dict(r._scenes)
    r.enter("test", pair)  # the same scope: nothing reloaded
    assert all(r._scenes[k] is v for k, v in held.items())
    r.enter("test", [_job("lambert", "c")])
    assert list(r._scenes) == ["c"]
    r.enter("test")  # no scope: the unit loads its own, beside what is held
    assert list(r._scenes) == ["c"]


def test_a_scope_loaded_again_reuses_its_kernels():
    """The same scenes loaded again in the same order take the same registry ids: the
    kernels their passes run come from Dr.Jit's cache, and the reload warms nothing
    (the first load measured the compile). Held beside a third scene, the same scenes
    compile anew (a live scene is in every kernel), which is what holding scopes avoids."""
    r = Renderer(BUDGETS["tiny"], res=8)
    pair = [_job("blinnphong", "a"), _job("roughplastic", "b")]

    def warm_held():
        for scene in r._scenes.values():
            r.warm(scene)

    first = _kernels(lambda: r.enter("test", pair))
    assert set(r.take_compiles()) == {"a", "b"}
    r.enter("test", [_job("lambert", "c")])
    r.take_compiles()
    assert _compiled(lambda: r.enter("test", pair)) == 0 and not r.take_compiles()
    assert _compiled(warm_held) == 0 and _kernels(warm_held) <= first
    r.enter("test", [_job("lambert", "c"), *pair])
    assert _compiled(warm_held) > 0


def _scope_order(made) -> list[tuple[str, ...]]:
    """The scopes the plan's units run in, in turn (each load of one once), checking that
    every unit's inputs are made by an earlier unit and that a converged part runs in a
    scope that has its setup."""
    done: set[str] = set()
    order: list[tuple[str, ...]] = []
    for unit in execute.units(made):
        assert set(unit.inputs) <= done, unit.label
        done |= set(unit.outputs)
        if unit.kind == "table":
            continue
        keys = tuple(j.structure_key for j in unit.scenes)
        if unit.kind == "converged":
            assert unit.args[0].structure_key in keys
        if not order or order[-1] != keys:
            order.append(keys)
    return order


def test_units_run_scope_after_scope_and_after_their_inputs():
    """Pairs that differ only in a parameter share one scope, and each scope is loaded
    once: its converged parts, ladders and fits together. A setup shared with a partner
    of another structure is measured against both partners' converged images, so its
    ladders wait for the later scope's parts: that scope is loaded again, once."""
    from mi_local.study.planning import plan as plan_mod
    from mi_local.study.spec import Experiment, Group, Pair

    def setup(label, material, **params):
        return Setup(label, overrides={"material": {"type": material}}, params=params)

    emp, other = setup("phong", "phong"), setup("blinnphong", "blinnphong")
    refs = [setup(f"rc {a}", "roughconductor", alpha=a) for a in (0.1, 0.2)]
    exp = Experiment(name="scopes", title="t", question="q", groups=[
        Group("g", "g", [Pair("p1", emp, refs[0]), Pair("p2", emp, refs[1]),
                         Pair("p3", other, refs[0])])])
    made = plan_mod.make(exp, BUDGETS["tiny"])
    held, of_pair = execute.scopes(made)
    pairs = made.groups[0].pairs
    assert of_pair == [0, 0, 1]
    keys = [tuple(j.structure_key for j in scope) for scope in held]
    assert keys == [(pairs[i].empirical.structure, pairs[i].reference.structure)
                    for i in (0, 2)]
    assert _scope_order(made) == keys

    shared = Experiment(name="shared", title="t", question="q", groups=[
        Group("g", "g", [Pair("p1", emp, refs[0]),
                         Pair("p2", emp, setup("plastic", "roughplastic", alpha=0.1))])])
    made = plan_mod.make(shared, BUDGETS["tiny"])
    keys = [tuple(j.structure_key for j in scope) for scope in execute.scopes(made)[0]]
    assert _scope_order(made) == [keys[0], keys[1], keys[0]]
