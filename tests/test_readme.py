"""The README's Python examples run, and its two commands are well formed."""

from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
README = (ROOT / "README.md").read_text()


def test_python_examples_run(tmp_path):
    blocks = re.findall(r"```python\n(.*?)```", README, re.S)
    assert blocks
    for code in blocks:
        proc = subprocess.run([sys.executable, "-c", code], cwd=tmp_path, capture_output=True,
                              text=True, timeout=300)
        assert proc.returncode == 0, proc.stderr


def test_render_example_runs(tmp_path):
    line = next(line for line in re.findall(r"```bash\n(.*?)```", README, re.S)
                if line.startswith("mi-local render")).strip()
    args = line.split()[2:]
    args = [str(ROOT / a) if a.startswith("scenes/") else a for a in args]
    args = [a if a != "64" else "2" for a in args]
    proc = subprocess.run([sys.executable, "-m", "mi_local.cli", "render", *args, "-D", "res=16"],
                          cwd=tmp_path, capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr
    assert (tmp_path / "preview.exr").is_file() and (tmp_path / "preview.png").is_file()


def test_ci_runs_the_readme_test_command():
    marker = README.index("<!-- test-command -->")
    command = README[marker:].split("```bash\n", 1)[1].split("\n", 1)[0]
    assert "pytest" in command and "venv" in command
    ci = (ROOT / ".ci" / "run").read_text()
    assert "test-command" in ci and "main-command" in ci


def test_ci_reads_both_commands_as_written():
    """.ci/run's awk extraction yields exactly the README's two command lines."""
    import subprocess as sp

    for name, needle in (("test-command", "pytest"), ("main-command", "mi-local report")):
        got = sp.run(["awk", "-v", f"marker=<!-- {name} -->",
                      "$0 == marker {getline; getline; print; exit}", str(ROOT / "README.md")],
                     capture_output=True, text=True, check=True).stdout.strip()
        marker = README.index(f"<!-- {name} -->")
        expected = README[marker:].split("```bash\n", 1)[1].split("\n", 1)[0]
        assert got == expected and needle in got


def test_convert_example_runs(tmp_path):
    line = next(line for line in re.findall(r"```bash\n(.*?)```", README, re.S)
                if line.startswith("mi-local convert")).strip()
    args = [str(ROOT / a) if a.startswith("scenes/") else a for a in line.split()[2:]]
    proc = subprocess.run([sys.executable, "-m", "mi_local.cli", "convert", *args, "--no-error"],
                          cwd=tmp_path, capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr
    out = tmp_path / args[args.index("--out") + 1]
    assert (out / "scene.xml").is_file() and (out / "materials.json").is_file()
    assert proc.stdout.splitlines()[0].startswith("plastic: blinnphong -> roughplastic")
