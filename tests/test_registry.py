"""mi_local.register(): variants, names, idempotence."""

import mitsuba as mi

import mi_local


def test_register_returns_names_and_is_idempotent():
    first = mi_local.register()
    second = mi_local.register()
    assert first == second
    assert {"lambert", "phong", "blinnphong"} <= set(first)
    assert len(set(first)) == len(first)
    assert mi.variant() == "llvm_ad_rgb"
    bsdf = mi.load_dict({"type": "phong"})
    assert "Phong" in str(bsdf)


def test_register_with_variant_switches_and_back():
    mi_local.register("scalar_rgb")
    assert mi.variant() == "scalar_rgb"
    assert mi.load_dict({"type": "lambert"}) is not None
    mi_local.register("llvm_ad_rgb")
    assert mi.variant() == "llvm_ad_rgb"


def test_unknown_variant_is_refused():
    import pytest

    with pytest.raises(ValueError, match="no_such_variant"):
        mi_local.register("no_such_variant")
