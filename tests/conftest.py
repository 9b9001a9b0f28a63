"""Shared fixtures: every test runs under a registered mi_local (llvm_ad_rgb).

Import order does not matter here: the startup hook installed with mi_local
(mi_local_llvm.pth) chose drjit's libLLVM before this file ran (test_llvm.py checks it).
"""

import os
import sys

import mitsuba as mi
import pytest

import mi_local

sys.path.insert(0, os.path.dirname(__file__))
mi_local.register("llvm_ad_rgb")  # test modules use mi.* types at import time


@pytest.fixture(autouse=True)
def variant():
    """Each test starts in llvm_ad_rgb with all plugins registered, and ends in it: a
    module's fixtures are set up before this one, so a test that switched to scalar_rgb
    would otherwise leave them its variant (test_study's report, right after
    test_gradients_bsdf's scalar test, failed so)."""
    mi_local.register("llvm_ad_rgb")
    yield mi.variant()
    mi_local.register("llvm_ad_rgb")
