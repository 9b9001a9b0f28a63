"""The study pipeline's stages: the plan is made once and immutable, the runner executes
it, drawing and the report read the results and never write into them."""

from __future__ import annotations

import json
from dataclasses import replace

import numpy as np
import pytest

from mi_local.study.data import results
from mi_local.study.execution.cache import RenderCache
from mi_local.study.spec import BUDGETS

UNIT_CALLS: list[str] = []


def _unit(budget, renderer):
    """A table render unit (a module-level function, as a cluster needs; it is given the
    execution's Renderer)."""
    assert callable(renderer.timed_once) and callable(renderer.differentiable)
    UNIT_CALLS.append(budget.name)
    return np.arange(6, dtype=np.float32), {"n": 1.5, "pair": (1, 2)}


def _table_a(budget, rendered):
    return ["a"], [["x"]], {"n": rendered[1]["n"], "pair": rendered[1]["pair"]}


def _table_b(budget, rendered):
    return ["b"], [["y"]], {"sum": float(rendered[0].sum())}


def test_an_experiment_is_resolved_and_planned_once_into_an_immutable_plan(tmp_path,
                                                                          monkeypatch):
    """Runner.plan fits the mapping (an executor unit) and plan.make puts its numbers in
    place of FittedAlpha; the plan carries the sweep axis and which parameter was fitted,
    cannot be changed, and the runner executes it without resolving anything again."""
    import dataclasses

    from mi_local.study.execution.runner import Runner
    from mi_local.study.planning import mapping, plan
    from mi_local.study.spec import BUDGETS, Experiment, FittedAlpha, Group, MappingFit, Pair, Setup

    b = BUDGETS["tiny"]
    ps = (10.0, 100.0)
    pairs = [Pair(f"p={p:g}", Setup("phong", overrides={"material": {
        "type": "phong", "diffuse_reflectance": 0.0, "specular_reflectance": 1.0,
        "exponent": 100.0}}, params={"exponent": p}),
        Setup("roughconductor", overrides={"material": {
            "type": "roughconductor", "material": "none", "distribution": "beckmann",
            "alpha": 0.1}}, params={"alpha": FittedAlpha("phong", "beckmann", p)}), x=p)
        for p in ps]
    exp = Experiment("planned", "planned", groups=[Group("g", "g", pairs, sweep="p")],
                     mapping=MappingFit(("phong",), ("beckmann",), ps=ps))
    cache = RenderCache(tmp_path)
    with pytest.raises(ValueError, match="planned: its MappingFit must be fitted"):
        plan.make(exp, b)
    runner = Runner(b, cache, progress=False)
    made = runner.plan(exp)
    group = made.groups[0]
    assert group.sweep == plan.Sweep("p", ps) and group.seeds == b.seeds
    for pp, p in zip(group.pairs, ps, strict=True):
        assert pp.fitted == plan.Fitted("alpha", FittedAlpha("phong", "beckmann", p))
        alpha = pp.pair.reference.params["alpha"]
        assert isinstance(alpha, float) and alpha == made.mapping.alpha("phong", "beckmann", p)
        # the plan holds the image-space fit's key and alphas: execute reads them
        assert pp.fit.alphas == {"walter": made.mapping.walter_alpha("phong", p),
                                 "brdf_fit": alpha}
        assert pp.fit.job.structure_key == pp.reference.structure
        assert len(pp.empirical.ladders) == b.seeds
    assert {j.traverse for j in made.jobs} == {(("exponent", "material.exponent"),),
                                               (("alpha", "material.alpha"),)}
    assert len(made.jobs) == len({j.key for j in made.jobs}) == 2 * 2 * b.parts + 2 * 2 * b.seeds
    with pytest.raises(dataclasses.FrozenInstanceError):
        made.jobs[0].spp = 1  # type: ignore[misc]
    with pytest.raises(dataclasses.FrozenInstanceError):
        made.mapping.p = []  # type: ignore[misc]

    def again(*args):
        raise AssertionError("the runner resolved the experiment again")

    monkeypatch.setattr(mapping, "fit_unit", again)
    monkeypatch.setattr(mapping, "run_fit", again)
    monkeypatch.setattr(plan, "make", again)
    for name in ("converged_keys", "render_key", "ladder_key", "unit_key", "_fit_plan"):
        monkeypatch.setattr(plan, name, again)  # execute reads the plan's keys
    section = results.to_json(runner.run(made).result)
    assert section["groups"][0]["sweep"] == "p"
    assert [q["params_reference"]["alpha"] for q in section["groups"][0]["pairs"]] == [
        pp.pair.reference.params["alpha"] for pp in group.pairs]
    assert all(q["mapping"]["parameter"] == "alpha" for q in section["groups"][0]["pairs"])


def _header(report) -> dict:
    """A header as the command line completes it."""
    return {**report.header_info(BUDGETS["tiny"]), "wall_seconds": 1.0, "cache": {
        "root": "c", "hits": 0, "rendered": 1, "damaged_recomputed": 0}}


def test_drawing_reads_the_results_and_never_writes_into_them(tmp_path):
    """figures.draw and replot, and report.write_report, return new data with the
    paths and answers added; what they were given is left as it was."""
    import copy

    from mi_local.experiments import lambert_vs_diffuse
    from mi_local.study.execution.runner import Runner
    from mi_local.study.present import figures, report
    from mi_local.study.spec import BUDGETS

    exp = lambert_vs_diffuse.spec(BUDGETS["tiny"])
    runner = Runner(BUDGETS["tiny"], RenderCache(tmp_path / "cache"), progress=False)
    measured = runner.run(runner.plan(exp))
    before = copy.deepcopy(measured.result)
    drawn = figures.draw(measured, tmp_path / "out")
    assert measured.result == before and before.groups[0].images is None
    assert isinstance(drawn, results.ExperimentResult)
    assert drawn.groups[0].images and drawn.groups[0].figures
    assert drawn.wall_seconds > before.wall_seconds  # the drawing's time added, once
    drawn_before = copy.deepcopy(drawn)
    again = figures.replot(drawn, tmp_path / "out")
    assert drawn == drawn_before and again == drawn
    header = results.build(results.Header, _header(report))
    report.write_report(tmp_path / "out", [drawn], header)
    assert drawn == drawn_before and drawn.answer is None
    written = json.loads((tmp_path / "out" / "results.json").read_text())
    assert written["experiments"][0]["answer"]
    # --relayout reads it back into the same dataclasses
    assert results.build(results.Results, written).experiments[0] == replace(
        drawn, answer=written["experiments"][0]["answer"])


def test_relayout_refuses_a_results_json_of_another_shape(tmp_path, capsys):
    from mi_local import cli
    from mi_local.experiments import lambert_vs_diffuse
    from mi_local.study.execution.runner import Runner
    from mi_local.study.present import figures, report
    from mi_local.study.spec import BUDGETS

    runner = Runner(BUDGETS["tiny"], RenderCache(tmp_path / "cache"), progress=False)
    drawn = figures.draw(runner.run(runner.plan(lambert_vs_diffuse.spec(BUDGETS["tiny"]))),
                         tmp_path / "out")
    header = results.build(results.Header, _header(report))
    report.write_report(tmp_path / "out", [drawn], header)
    assert cli.main(["report", "--relayout", "--out", str(tmp_path / "out")]) == 0
    path = tmp_path / "out" / "results.json"
    saved = json.loads(path.read_text())
    saved["experiments"][0]["groups"][0]["pairs"][0]["metrics"]["psnr"] = 30.0
    path.write_text(json.dumps(saved))
    assert cli.main(["report", "--relayout", "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err
    assert "is not a results.json of this version" in err and "psnr" in err, err
    # a results.json of an older schema version (its groups without tags) says so
    saved["experiments"][0]["groups"][0]["pairs"][0]["metrics"].pop("psnr")
    saved["schema_version"] = 2
    path.write_text(json.dumps(saved))
    assert cli.main(["report", "--relayout", "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err
    assert "schema version 2; this version reads 4" in err and "run the report again" in err


def test_compare_results_sees_numbers_and_leaves_timings_out():
    from compare_results import differences

    run = {"header": {"date": "d1", "cache": {"hits": 1}},
           "summary": [{"experiment": "e", "group": "g", "bias_min": 0.5, "time_to_1pct": 2.0}],
           "experiments": [{"name": "e", "groups": [{"pairs": [{
               "metrics": {"relmse": 0.25}, "speed_ratio": {"value": 1.0},
               "convergence": {"time_median": [1.0], "slope_own": -1.0,
                               "slope_own_spp": -0.9}}]}]}]}
    timing = json.loads(json.dumps(run))
    timing["header"].update(date="d2", cache={"hits": 7})
    pair = timing["experiments"][0]["groups"][0]["pairs"][0]
    pair["speed_ratio"]["value"] = 1.5
    pair["convergence"].update(time_median=[3.0], slope_own=-0.5)
    timing["summary"][0]["time_to_1pct"] = 9.0
    assert differences(run, timing) == []
    changed = json.loads(json.dumps(timing))
    changed["experiments"][0]["groups"][0]["pairs"][0]["convergence"]["slope_own_spp"] = -0.8
    changed["summary"][0]["bias_min"] = 0.5000001
    assert len(differences(run, changed)) == 2
    other = {**run, "experiments": run["experiments"] + [{"name": "f", "x": 1.0}]}
    assert differences(run, other) == []  # only the experiments both runs hold


def test_tables_share_their_render_unit_once_and_a_rerun_reads_it_from_the_cache(tmp_path):
    from mi_local.study.execution.runner import Runner
    from mi_local.study.spec import BUDGETS, Experiment, Table

    b = BUDGETS["tiny"]
    exp = Experiment("units", "units", tables=[Table("a", "A", _table_a, renders=_unit),
                                               Table("b", "B", _table_b, renders=_unit)])
    UNIT_CALLS.clear()
    sections = []
    for _ in range(2):  # the second run: a new cache object on the same folder
        runner = Runner(b, RenderCache(tmp_path), progress=False)
        made = runner.plan(exp)
        assert [fn for _, fn in made.tables] == [_unit]
        sections.append(results.to_json(runner.run(made).result)["tables"])
    assert UNIT_CALLS == ["tiny"]
    assert sections[0] == sections[1]
    # the first run, too, reads the unit as the cache gives it back (a tuple is a list)
    assert [t["numbers"] for t in sections[0]] == [{"n": 1.5, "pair": [1, 2]}, {"sum": 15.0}]


def test_the_plan_says_where_each_parameter_goes():
    """A bare name is the material's, a dotted one the traverse key itself; a texture's
    value is found under it, and a key the scene lacks is named with its setup."""
    from mi_local.study import scenes
    from mi_local.study.planning import plan
    from mi_local.study.spec import Setup

    setup = Setup("s", params={"exponent": 10.0, "glass.bsdf.scale": 2.0})
    assert plan.traverse_keys(setup) == (("exponent", "material.exponent"),
                                         ("glass.bsdf.scale", "glass.bsdf.scale"))
    params = {"material.exponent": 1.0, "material.alpha.value": 0.1}
    assert scenes.param_key(params, "material.alpha", "s") == "material.alpha.value"
    assert scenes.param_key(params, "material.exponent", "s") == "material.exponent"
    with pytest.raises(KeyError, match="s: no parameter 'bsdf.scale'"):
        scenes.param_key(params, "bsdf.scale", "s")  # no guessing by suffix


def test_a_ladder_batch_renders_only_the_side_the_cache_lacks(tmp_path):
    """A run killed between a batch's two stores keeps the side that finished: the next
    run renders only the other; every other kind of unit runs whole."""
    from mi_local.experiments import lambert_vs_diffuse
    from mi_local.study.execution import execute
    from mi_local.study.execution.runner import Runner
    from mi_local.study.spec import BUDGETS

    b = BUDGETS["tiny"]
    exp = lambert_vs_diffuse.spec(b)
    exp.brdf = []
    runner = Runner(b, RenderCache(tmp_path), progress=False)
    made = runner.plan(exp)
    runner.run(made)
    batch = next(u for u in execute.units(made) if u.kind == "ladder")
    kept, gone = batch.outputs
    stamp = RenderCache(tmp_path).path(kept).stat().st_mtime_ns
    RenderCache(tmp_path).path(gone).unlink()
    again = Runner(b, RenderCache(tmp_path), progress=False)
    again.run(again.plan(exp))
    assert again.rendered == 1
    assert RenderCache(tmp_path).path(kept).stat().st_mtime_ns == stamp
    assert execute.missing_part(batch, [gone]).outputs == (gone,)
    assert execute.missing_part(batch, [kept, gone]) is batch
    converged = next(u for u in execute.units(made) if u.kind == "converged")
    assert execute.missing_part(converged, converged.outputs) is converged


def test_spent_charges_one_kind_at_a_time_and_files_it_per_experiment():
    """render.Spent (the report benchmark's split): work inside another kind is that
    kind's (a table's renders are the table's), so the kinds never sum past the wall
    time; close() files the seconds under a name and starts again."""
    import time

    from mi_local.render import Spent
    from mi_local.study.execution.bench import format_figures, format_split

    spent = Spent()
    t0 = time.perf_counter()
    with spent.on("table"):
        with spent.on("render"):
            time.sleep(0.02)
    with spent.on("render"):
        time.sleep(0.01)
    wall = time.perf_counter() - t0
    spent.close("exp")
    name, seconds = spent.log[0]
    assert name == "exp" and set(seconds) == {"table", "render"} and spent.seconds == {}
    assert seconds["table"] >= 0.02 and 0.01 <= seconds["render"] < 0.02
    assert sum(seconds.values()) <= wall
    import resource

    assert len(spent.peaks) == 1  # MiB, the process's high-water mark at close()
    assert spent.peaks[0] == pytest.approx(
        resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024, rel=0.05)
    spent.recharge("render", "compile", 0.004)
    assert spent.seconds == {"render": -0.004, "compile": 0.004}
    row = {"experiment": "exp", "wall": 2.0, "render": 0.5, "compile": 0.25, "table": 0.0,
           "figure": 0.25, "other": 1.0, "peak_mib": 300.4}
    table = format_split({"rows": [row], "wall": 3.0, "peak_mib": 512.0})
    assert "| exp | 2.0 | 0.5 | 0.2 | 0.0 | 0.2 | 1.0 | 4.00 | 300 |" in table
    assert "| whole command | 3.0 | 0.5 | 0.2 | 0.0 | 0.2 | 2.0 | 6.00 | 512 |" in table
    # a piece timed on its own (a plot file) is noted whatever kind it was charged to
    with spent.on("figure"), spent.item("a.png"):
        time.sleep(0.02)
    (name, wall, cpu), = spent.items
    assert name == "a.png" and wall >= 0.02 and 0 <= cpu < 0.02  # asleep: no CPU
    figures = format_figures({"figures": [("a.png", 0.1, 0.1), ("b.png", 0.4, 0.2),
                                          ("a.png", 0.2, 0.1)]}, 0.3).splitlines()
    assert figures[2:] == ["| b.png | 0.400 | 0.200 | over |  |",
                           "| a.png | 0.200 | 0.100 |  | twice |",
                           "| a.png | 0.100 | 0.100 |  | twice |"]


def test_compare_seeds_scores_the_seed_to_seed_differences_by_their_ses():
    """tests/compare_seeds.py: replicates drawn with their SEs' noise score rms z about 1;
    SEs twice too wide score about 0.5; a repeated number and a noiseless 0 count no z."""
    import numpy as np
    from compare_seeds import compare

    rng = np.random.default_rng(0)

    def run(values, se):
        pairs = [{"name": f"p{i}", "bias_sq": {"value": v, "se": se, "dof": 30.0,
                                              "low": v - 2 * se, "high": v + 2 * se,
                                              "verdict": "undecided", "margin": 0.001}}
                 for i, v in enumerate(values)]
        pairs.append({"name": "same", "bias_sq": {"value": 0.0, "se": 0.0, "dof": 7.0,
                                                  "low": 0.0, "high": 0.0,
                                                  "verdict": "agrees", "margin": 0.001}})
        return {"experiments": [{"name": "sampling_efficiency",
                                 "groups": [{"name": "g", "pairs": pairs}]}]}

    truth = rng.uniform(0, 1, 400)
    a, b = (truth + rng.normal(0, 0.01, 400) for _ in range(2))
    honest = compare(run(a, 0.01), run(b, 0.01))
    assert honest["n"] == 400 and 0.9 < honest["rms_z"] < 1.1
    assert 0.45 < compare(run(a, 0.02), run(b, 0.02))["rms_z"] < 0.55
    null = compare(run(rng.normal(0, 0.01, 400), 0.01), run(rng.normal(0, 0.01, 400), 0.01))
    assert null["null"]["n"] == 800 and 340 <= null["null"]["below_0"] <= 460


def test_the_tables_own_seeds_move_with_the_run_seed(monkeypatch):
    """--seed shifts the seeds the prism and the gradient fits choose themselves; at
    --seed 0 they are the tables' own (their numbers as they were)."""
    import contextlib
    from dataclasses import replace

    from mi_local.experiments import _dispersion_prism as prism
    from mi_local.experiments import fit_by_gradient
    from mi_local.study.planning.plan import TABLE_SEED_SHIFT, table_seed
    from mi_local.study.spec import BUDGETS

    quick = BUDGETS["quick"]
    assert table_seed(quick, 7) == 7
    assert table_seed(replace(quick, seed=2), 7) == 7 + 2 * TABLE_SEED_SHIFT
    seen = {}
    monkeypatch.setattr(prism, "_run", lambda name, renderer, seed: seen.setdefault(
        "prism", [seed(0), seed(100)]))
    prism.renders(replace(quick, seed=1), None)
    assert seen["prism"] == [TABLE_SEED_SHIFT, 100 + TABLE_SEED_SHIFT]

    class Fake:
        def differentiable(self, scene, params, spp, seed, seed_grad=0):
            return seed, seed_grad

        @contextlib.contextmanager
        def gradient(self, scene, loss, label):
            yield lambda spp, seed, seed_grad, *args: (seed, seed_grad, args)

        def other(self):
            return "delegated"

    shifted = fit_by_gradient._Shifted(Fake(), 3 * TABLE_SEED_SHIFT)
    assert fit_by_gradient._render(shifted, None, 4, 5) == (5 + 3 * TABLE_SEED_SHIFT,
                                                             5 + 7919 + 3 * TABLE_SEED_SHIFT)
    with shifted.gradient(None, None, "fits") as step:
        assert step(4, 5, 6, "target") == (5 + 3 * TABLE_SEED_SHIFT, 6 + 3 * TABLE_SEED_SHIFT,
                                           ("target",))
    assert shifted.other() == "delegated"


def test_the_report_benchmark_alternates_two_installs_and_calls_a_tie(tmp_path):
    """``bench_report.py --against PYTHON``: pairs of cold reports, this install and the
    other alternated, each from an empty folder; the same install on both sides gives
    ratios whose range holds 1 only if they scatter around it, and the verdict says so."""
    import sys

    from mi_local.study.execution.bench import ab_runs, format_pairs

    pairs = ab_runs(2, "tiny", ["ambient_vs_global"], sys.executable, tmp_path)
    assert [p["first"] for p in pairs] == ["this", "other"]
    assert all(p[who]["wall_seconds"] > 0 and p[who]["cpu_seconds"] > 0
               and p[who]["rendered"] > 0 for p in pairs for who in ("this", "other"))
    assert not list(tmp_path.iterdir())  # each run's folder removed after it

    def made(*ratios):
        return [{"first": "this", "this": {"wall_seconds": r, "cpu_seconds": r},
                 "other": {"wall_seconds": 1.0, "cpu_seconds": 1.0}} for r in ratios]

    assert format_pairs(made(0.9, 1.05, 0.97)).endswith("a tie (the range holds 1)")
    assert "median 0.970, range 0.900-1.050" in format_pairs(made(0.9, 1.05, 0.97))
    assert format_pairs(made(0.8, 0.85)).endswith("this one faster in every pair")
    assert format_pairs(made(1.2, 1.1)).endswith("the other faster in every pair")
