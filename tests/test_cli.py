"""The `mi-local render` command: outputs, metadata and its error paths."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from mi_local import io
from mi_local.cli import main

SCENES = Path(__file__).resolve().parent.parent / "scenes"


def run_cli(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "mi_local.cli", *args], capture_output=True,
                          text=True, timeout=300)


def test_render_writes_exr_with_metadata_and_png(tmp_path):
    out = tmp_path / "preview.exr"
    rc = main(["render", str(SCENES / "material_preview.xml"), "-o", str(out), "--spp", "4",
               "-D", "res=24", "-D", "bsdf=blinnphong", "-q"])
    assert rc == 0
    image, header = io.read_exr(out)
    assert image.shape == (24, 24, 3) and np.isfinite(image).all() and image.mean() > 0
    assert header["spp"] == "4" and header["variant"] == "llvm_ad_rgb"
    assert float(header["render_seconds"]) > 0
    for key in ("version_mitsuba", "version_drjit", "version_mi_local", "version_llvm"):
        assert header[key]
    assert out.with_suffix(".png").stat().st_size > 100
    assert not list(tmp_path.glob(".*"))  # no temporary files left behind


def _write(tmp_path: Path, name: str, text: str) -> str:
    path = tmp_path / name
    path.write_text(text)
    return str(path)


SPHERE = '<scene version="3.0.0"><shape type="sphere">{}</shape></scene>'


@pytest.mark.parametrize("case,content,expect", [
    ("missing", None, ["missing.xml", "not found"]),
    ("malformed", '<scene version="3.0.0"><shape type="sphere"></scene>', ["malformed.xml",
                                                                           "mismatch"]),
    ("unknown", SPHERE.format('<bsdf type="nosuch"/>'), ["unknown.xml", "nosuch"]),
    ("bad_param", SPHERE.format('<bsdf type="phong"><float name="exponent" value="-1"/></bsdf>'),
     ["bad_param.xml", "line", "exponent"]),
    ("typo", SPHERE.format('<bsdf type="phong"><float name="exponnt" value="3"/></bsdf>'),
     ["typo.xml", "exponnt"]),
])
def test_render_errors_are_one_line_with_status_2(tmp_path, case, content, expect):
    path = str(tmp_path / f"{case}.xml") if content is None else _write(tmp_path, f"{case}.xml",
                                                                          content)
    proc = run_cli("render", path, "-o", str(tmp_path / "x.exr"))
    assert proc.returncode == 2, proc.stderr
    lines = [line for line in proc.stderr.splitlines() if line.strip()]
    assert len(lines) == 1 and lines[0].startswith("error: "), proc.stderr
    for word in expect:
        assert word in lines[0], lines[0]
    assert "Traceback" not in proc.stderr


def test_bad_flags(tmp_path):
    scene = str(SCENES / "material_preview.xml")
    for args, word in [(["--spp", "0"], "--spp"), (["--variant", "nope"], "--variant"),
                       (["-D", "oops"], "oops"), (["-D", "unknown_key=1"], "unknown_key"),
                       (["--spp", "x"], "--spp")]:
        proc = run_cli("render", scene, "-o", str(tmp_path / "x.exr"), *args)
        assert proc.returncode == 2, (args, proc.stderr)
        assert word in proc.stderr and "Traceback" not in proc.stderr, proc.stderr


def test_bad_seed_is_refused_naming_the_flag(tmp_path):
    for value, word in (("-1", "outside"), ("abc", "not an integer"), ("2147483648", "outside")):
        proc = run_cli("report", "--seed", value, "--out", str(tmp_path / "r"))
        assert proc.returncode == 2, proc.stderr
        assert "--seed" in proc.stderr and word in proc.stderr, proc.stderr
        assert "Traceback" not in proc.stderr


def test_debug_shows_traceback(tmp_path):
    path = _write(tmp_path, "bad.xml",
                  SPHERE.format('<bsdf type="phong"><float name="exponent" value="-1"/></bsdf>'))
    proc = run_cli("--debug", "render", path)
    assert proc.returncode != 0 and "Traceback" in proc.stderr


def test_experiment_scripts_share_the_error_path(capsys):
    """`python experiments/NAME.py` answers bad input as `mi-local` does (one line, 2)."""
    from mi_local.study.cli import experiment_main

    assert experiment_main("lights.py", ["--budget", "nope"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("error: experiments/lights.py") and "nope" in err[0]
    with pytest.raises(Exception, match="nope"):
        experiment_main("lights.py", ["--budget", "nope", "--debug"])


@pytest.mark.parametrize("channels", [3, 4])
def test_png_bytes_decode_to_the_pixels(tmp_path, channels):
    """io.png_bytes (the previews, the error maps) writes the pixels it is given: decoded
    by matplotlib, as matplotlib's own imsave of them decodes."""
    import matplotlib.image

    rng = np.random.default_rng(0)
    pixels = rng.integers(0, 256, size=(7, 5, channels), dtype=np.uint8)
    path = tmp_path / "a.png"
    path.write_bytes(io.png_bytes(pixels))
    ours = matplotlib.image.imread(path)
    matplotlib.image.imsave(tmp_path / "b.png", pixels)
    theirs = matplotlib.image.imread(tmp_path / "b.png")
    assert ours.shape == (7, 5, channels)
    np.testing.assert_array_equal(np.round(ours * 255).astype(np.uint8), pixels)
    np.testing.assert_array_equal(ours, theirs[..., :channels])


def test_help_and_render_do_not_import_what_they_do_not_use(tmp_path):
    """``mi-local --help`` imports neither drjit, mitsuba nor matplotlib; ``mi-local render``
    no matplotlib, Dask or selenium (the report's figures, cluster and page tests)."""
    probe = ("import sys\nfrom mi_local.cli import build_parser\nbuild_parser()\n"
             "print(sorted(m for m in ('drjit', 'mitsuba', 'matplotlib', 'distributed', "
             "'selenium') if m in sys.modules))")
    out = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True,
                         check=True).stdout
    assert out.strip() == "[]"
    scene = Path(__file__).parents[1] / "scenes" / "phong.xml"
    render = ("import sys\nfrom mi_local.cli import main\n"
              f"assert main(['render', {str(scene)!r}, '-o', {str(tmp_path / 'a.exr')!r}, "
              "'--spp', '1', '-D', 'res=8', '-q']) == 0\n"
              "print(sorted(m for m in ('matplotlib', 'distributed', 'selenium') "
              "if m in sys.modules))")
    out = subprocess.run([sys.executable, "-c", render], capture_output=True, text=True,
                         check=True).stdout
    assert out.strip() == "[]"
    assert (tmp_path / "a.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
