"""The libLLVM choice made when mi_local is imported (see mi_local/_llvm.py)."""

from __future__ import annotations

import glob
import json
import os
import subprocess
import sys

import numpy as np
import pytest

from mi_local import _llvm

RENDER = r"""
import json, sys
import mi_local, drjit as dr, mitsuba as mi
mi_local.register("llvm_ad_rgb")
d = mi.cornell_box()
d["sensor"]["film"]["width"] = d["sensor"]["film"]["height"] = 32
d["white"]["type"] = "lambert"
img = mi.render(mi.load_dict(d), spp=8, seed=1)
print(json.dumps({"llvm": list(dr.detail.llvm_version()), "path": mi_local.LLVM_PATH,
                  "pixels": mi.TensorXf(img).numpy().ravel().tolist()}))
"""


def run_python(code: str, env_llvm: str | None) -> subprocess.CompletedProcess:
    env = {k: v for k, v in os.environ.items() if k != _llvm.ENV_VAR}
    if env_llvm is not None:
        env[_llvm.ENV_VAR] = env_llvm
    return subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True,
                          timeout=600)


def test_import_selects_a_working_llvm():
    proc = run_python(RENDER, None)
    assert proc.returncode == 0, proc.stderr
    out = json.loads(proc.stdout.strip().splitlines()[-1])
    assert out["llvm"][0] >= _llvm.MIN_LLVM
    assert np.isfinite(out["pixels"]).all()


def _system_llvm(major: int) -> str | None:
    for path in _llvm.system_candidates():
        if _llvm.version_from_name(path) == major:
            return path
    return None


@pytest.mark.skipif(not _llvm.wheel_candidates(), reason="karellen-llvm-core not installed")
@pytest.mark.skipif(_system_llvm(19) is None, reason="no system LLVM 19 (Debian libllvm19)")
def test_wheel_llvm_matches_system_llvm19():
    wheel = run_python(RENDER, _llvm.wheel_candidates()[0])
    system = run_python(RENDER, _system_llvm(19))
    assert wheel.returncode == 0 and system.returncode == 0, (wheel.stderr, system.stderr)
    a, b = (json.loads(p.stdout.strip().splitlines()[-1]) for p in (wheel, system))
    assert a["llvm"][0] != b["llvm"][0] == 19
    np.testing.assert_allclose(a["pixels"], b["pixels"], rtol=1e-6, atol=1e-7)


def test_user_setting_is_kept():
    candidates = [p for p in _llvm.wheel_candidates() + _llvm.system_candidates()
                  if _llvm.version_from_name(p) and _llvm.version_from_name(p) >= 17]
    if not candidates:
        pytest.skip("no LLVM >= 17 on this machine")
    chosen = candidates[-1]
    proc = run_python("import mi_local; print(mi_local.LLVM_PATH)", chosen)
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.strip() == chosen


@pytest.mark.parametrize("kind", ["old", "missing"])
def test_bad_user_setting_is_a_clear_error(kind, tmp_path):
    if kind == "old":
        old = [p for p in glob.glob("/usr/lib/*/libLLVM-1[45].so*") + glob.glob("/usr/lib/libLLVM-1[45].so*")]
        if not old:
            pytest.skip("no LLVM 14/15 on this machine")
        path = old[0]
    else:
        path = str(tmp_path / "libLLVM-99.so")
    proc = run_python("import mi_local", path)
    assert proc.returncode == 1, proc.stderr  # an exception, not an abort (-6)
    assert "LLVMNotFoundError" in proc.stderr and _llvm.ENV_VAR in proc.stderr
    assert "karellen-llvm-core" in proc.stderr


def test_drjit_imported_first_with_old_llvm_is_refused():
    old = glob.glob("/usr/lib/*/libLLVM-15.so*")
    if not old:
        pytest.skip("no LLVM 15 on this machine")
    proc = run_python("import drjit\nimport mi_local", old[0])
    assert proc.returncode == 1 and "Import mi_local before drjit" in proc.stderr, proc.stderr


def test_version_from_name():
    assert _llvm.version_from_name("/usr/lib/x86_64-linux-gnu/libLLVM-19.so") == 19
    assert _llvm.version_from_name("/venv/lib/libLLVM.so.23.1") == 23
    assert _llvm.version_from_name("/usr/lib/libLLVM-15.so.1") == 15
