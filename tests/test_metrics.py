"""The metrics against values computed by hand on tiny arrays."""

import math

import numpy as np
import pytest

from mi_local import metrics


def test_relmse_pbrt_form():
    ref = np.array([[[0.0, 1.0, 0.99]]])
    x = np.array([[[0.01, 1.1, 0.99]]])
    # (0.01-0)^2/(0.01)^2 = 1; (0.1)^2/(1.01)^2; 0
    expected = (1.0 + 0.01 / 1.01**2 + 0.0) / 3
    assert metrics.relmse(x, ref) == pytest.approx(expected, rel=1e-12)
    assert metrics.relmse(ref, ref) == 0.0


def test_mse_mape_smape():
    ref = np.array([[[1.0, 2.0]], [[0.0, 4.0]]])
    x = np.array([[[2.0, 2.0]], [[1.0, 3.0]]])
    assert metrics.mse(x, ref) == pytest.approx((1 + 0 + 1 + 1) / 4)
    assert metrics.mape(x, ref) == pytest.approx((1 / 1.01 + 0 + 1 / 0.01 + 1 / 4.01) / 4)
    assert metrics.smape(x, ref) == pytest.approx((2 / 3.01 + 0 + 2 / 1.01 + 2 / 7.01) / 4)


def test_mean_difference_and_standard_error():
    ref = np.zeros((2, 2, 1))
    x = np.array([1.0, 2.0, 3.0, 6.0]).reshape(2, 2, 1)
    (mean, se), = metrics.mean_difference(x, ref)
    assert mean == pytest.approx(3.0)
    sd = math.sqrt(((1 - 3) ** 2 + 1 + 0 + 9) / 3)  # sample std, ddof = 1
    assert se == pytest.approx(sd / 2)


def test_flip_identical_is_zero_and_differs_otherwise():
    rng = np.random.default_rng(0)
    a = rng.random((16, 16, 3)).astype(np.float32)
    assert metrics.flip(a, a)[0] == pytest.approx(0.0, abs=1e-6)
    value, fmap = metrics.flip(a * 2, a)
    assert 0 < value <= 1 and fmap.shape == (16, 16)


def test_compare_reports_nonfinite():
    ref = np.ones((2, 2, 3))
    x = ref.copy()
    x[0, 0, 0] = np.nan
    out = metrics.compare(x, ref)
    assert out["nonfinite"] == 1 and math.isnan(out["flip"])


def test_shape_mismatch_is_an_error():
    with pytest.raises(ValueError):
        metrics.relmse(np.zeros((2, 2, 3)), np.zeros((2, 3, 3)))


def test_flip_is_remembered_by_its_inputs(monkeypatch):
    """The same two images give FLIP once (the report asks twice: metrics and viewer);
    a caller changing the returned map changes nothing later, other inputs are new."""
    rng = np.random.default_rng(1)
    a, b = (rng.random((16, 16, 3)).astype(np.float32) for _ in range(2))
    fe = metrics._flip_evaluator()
    calls = []
    evaluate = fe.evaluate
    monkeypatch.setattr(fe, "evaluate", lambda *args, **kw: calls.append(1) or evaluate(*args, **kw))
    metrics._FLIPS.clear()
    v1, m1 = metrics.flip(a, b)
    m1[:] = -1.0
    v2, m2 = metrics.flip(a, b)
    assert len(calls) == 1 and v1 == v2 and (m2 >= 0).all()
    metrics.flip(a, b * 1.5)
    assert len(calls) == 2
    for k in range(metrics.FLIP_MEMO + 3):  # bounded
        metrics.flip(a, b + k)
    assert len(metrics._FLIPS) == metrics.FLIP_MEMO


def test_flip_runs_its_openmp_on_one_thread():
    """flip-evaluator's private libgomp runs one thread (its spin-waits cost 15x the work
    on a loaded machine), and the maps are the same as with several threads."""
    import ctypes
    import glob
    import os

    fe = metrics._flip_evaluator()
    libs = glob.glob(os.path.join(os.path.dirname(fe.__file__), "..", "flip_evaluator.libs",
                                  "libgomp*"))
    if not libs:
        pytest.skip("this flip-evaluator build has no private libgomp")
    gomp = ctypes.CDLL(libs[0])
    assert gomp.omp_get_max_threads() == 1
    rng = np.random.default_rng(2)
    a, b = (rng.random((32, 32, 3)).astype(np.float32) for _ in range(2))
    one = fe.evaluate(b, a, "HDR", applyMagma=False)
    gomp.omp_set_num_threads(2)
    try:
        two = fe.evaluate(b, a, "HDR", applyMagma=False)
    finally:
        gomp.omp_set_num_threads(1)
    assert one[1] == two[1] and np.array_equal(np.asarray(one[0]), np.asarray(two[0]))


def test_flip_states_its_settings():
    """The report states FLIP's pixels per degree and exposure range (issue 30): they are
    what flip-evaluator used, memoized with the map."""
    rng = np.random.default_rng(3)
    a = rng.random((16, 16, 3)).astype(np.float32)
    mean, fmap, settings = metrics.flip_with_settings(a * 2, a)
    assert (mean, fmap.tolist()) == (metrics.flip(a * 2, a)[0], metrics.flip(a * 2, a)[1].tolist())
    assert settings["ppd"] == pytest.approx(67.02, abs=0.01)  # 0.7 m from a 0.7 m 4K screen
    assert settings["start_exposure"] < settings["stop_exposure"] and settings["exposures"] >= 2
    black = np.zeros_like(a)
    assert metrics.flip_with_settings(black, black)[2]["ppd"] is None
