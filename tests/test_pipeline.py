"""The study pipeline's stages: the plan is made once and immutable, the runner executes
it, drawing and the report read the results and never write into them."""

from __future__ import annotations

import json

import pytest

from mi_local.study import brdf
from mi_local.study.cache import RenderCache


def test_an_experiment_is_resolved_and_planned_once_into_an_immutable_plan(tmp_path,
                                                                          monkeypatch):
    """plan.make fits the mapping and puts its numbers in place of FittedAlpha; the plan
    carries the sweep axis and which parameter was fitted, cannot be changed, and the
    runner executes it without resolving anything again."""
    import dataclasses

    from mi_local.study import mapping, plan
    from mi_local.study.runner import Runner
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
    made = plan.make(exp, b, cache)
    group = made.groups[0]
    assert group.sweep == plan.Sweep("p", ps) and group.seeds == b.seeds
    for pp, p in zip(group.pairs, ps, strict=True):
        assert pp.fitted == plan.Fitted("alpha", FittedAlpha("phong", "beckmann", p))
        alpha = pp.pair.reference.params["alpha"]
        assert isinstance(alpha, float) and alpha == brdf.mapping_alpha(
            dict(made.mapping), "phong", "beckmann", p)
        assert len(pp.empirical.ladders) == b.seeds
    assert len(made.jobs) == len({j.key for j in made.jobs}) == 2 * 2 * 2 + 2 * 2 * b.seeds
    with pytest.raises(dataclasses.FrozenInstanceError):
        made.jobs[0].spp = 1  # type: ignore[misc]
    with pytest.raises(TypeError):
        made.mapping["p"] = []  # type: ignore[index]

    def again(*args):
        raise AssertionError("the runner resolved the experiment again")

    monkeypatch.setattr(mapping, "fit", again)
    section = Runner(b, cache, progress=False).run(made).section
    assert section["groups"][0]["sweep"] == "p"
    assert [q["params_reference"]["alpha"] for q in section["groups"][0]["pairs"]] == [
        pp.pair.reference.params["alpha"] for pp in group.pairs]
    assert all(q["mapping"]["parameter"] == "alpha" for q in section["groups"][0]["pairs"])


def test_drawing_reads_the_results_and_never_writes_into_them(tmp_path):
    """figures.draw and replot, and report.write_report, return new data with the
    paths and answers added; what they were given is left as it was."""
    import copy

    from mi_local.experiments import lambert_vs_diffuse
    from mi_local.study import figures, plan, report
    from mi_local.study.runner import Runner
    from mi_local.study.spec import BUDGETS

    exp = lambert_vs_diffuse.spec(BUDGETS["tiny"])
    cache = RenderCache(tmp_path / "cache")
    measured = Runner(BUDGETS["tiny"], cache, progress=False).run(
        plan.make(exp, BUDGETS["tiny"], cache))
    before = copy.deepcopy(measured.section)
    drawn = figures.draw(measured, tmp_path / "out")
    assert measured.section == before and "images" not in before["groups"][0]
    assert drawn["groups"][0]["images"] and drawn["groups"][0]["figures"]
    drawn_before = copy.deepcopy(drawn)
    again = figures.replot(drawn, tmp_path / "out")
    assert drawn == drawn_before and again == drawn
    report.write_report(tmp_path / "out", [drawn], report.header_info("tiny"))
    assert drawn == drawn_before and "answer" not in drawn
    results = json.loads((tmp_path / "out" / "results.json").read_text())
    assert results["experiments"][0]["answer"]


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
