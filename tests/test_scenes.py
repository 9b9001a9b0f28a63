"""Every scene in scenes/ loads and renders finite (at a tiny size)."""

from __future__ import annotations

import re
from pathlib import Path

import mitsuba as mi
import numpy as np
import pytest

from mi_local.cli import load_scene

SCENES = sorted((Path(__file__).resolve().parent.parent / "scenes").glob("*.xml"))


def small_overrides(path: Path) -> dict[str, str]:
    """Shrink the scenes that declare res / spp defaults."""
    declared = set(re.findall(r'<default\s+name="(\w+)"', path.read_text()))
    wanted = {"res": "16", "spp": "4", "width": "16", "height": "16"}
    return {k: v for k, v in wanted.items() if k in declared}


def test_there_are_scenes():
    names = {p.stem for p in SCENES}
    assert {"material_preview", "lambert", "phong", "blinnphong"} <= names


@pytest.mark.parametrize("path", SCENES, ids=[p.stem for p in SCENES])
def test_scene_renders_finite(path):
    scene = load_scene(path, small_overrides(path))
    film = scene.sensors()[0].film()
    size = film.crop_size()
    spp = min(4, scene.sensors()[0].sampler().sample_count())
    img = np.array(mi.render(scene, spp=spp))
    assert img.shape[0] == size[1] and img.shape[1] == size[0]
    assert np.isfinite(img).all()
    assert img.max() > 0
