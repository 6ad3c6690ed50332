"""Only `mountopt` is installed: model/ and optim/ install as mountopt.model / mountopt.optim,
so nothing in the user's working folder named `model` or `optim` can shadow them."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

PAPER = Path(__file__).resolve().parents[1] / "problems" / "paper_16dof.yaml"


def _python(cwd: Path, *argv: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, *argv], cwd=cwd, capture_output=True, text=True,
                          timeout=300)


def test_no_top_level_model_or_optim_is_installed(tmp_path):
    for name in ("model", "optim"):
        proc = _python(tmp_path, "-c", f"import {name}")
        assert proc.returncode != 0
        assert f"No module named '{name}'" in proc.stderr


def test_a_model_py_and_an_optim_folder_in_the_working_folder_change_nothing(tmp_path):
    (tmp_path / "model.py").write_text("raise RuntimeError('the user model.py was imported')\n")
    (tmp_path / "optim").mkdir()
    (tmp_path / "optim" / "__init__.py").write_text("raise RuntimeError('user optim')\n")
    lib = _python(tmp_path, "-c", "import mountopt.model.modal, mountopt.optim.verify; "
                  "import mountopt.model.modal as m; print(m.__name__)")
    assert lib.returncode == 0, lib.stderr
    assert lib.stdout.strip() == "mountopt.model.modal"
    cli = _python(tmp_path, "-m", "mountopt", "modes", str(PAPER), "--json", "--out",
                  str(tmp_path / "out"))
    assert cli.returncode == 0, cli.stderr
    assert json.loads(cli.stdout)["problem"] == "paper_16dof"


def test_version_is_the_installed_distribution_version(tmp_path):
    from importlib.metadata import version

    proc = _python(tmp_path, "-m", "mountopt", "--version")
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.strip() == f"mountopt {version('mountopt')}"


def test_the_readme_first_run_leaves_the_worked_example_alone(tmp_path, monkeypatch, capsys):
    # the README's install-and-run line and .ci/run run the same command, and it writes
    # outside results/paper_16dof/ (the committed worked example)
    import shlex

    from mountopt.cli import main

    root = Path(__file__).resolve().parents[1]
    readme = (root / "README.md").read_text()
    install = next(line for line in readme.splitlines()
                   if line.startswith("python3 -m venv .venv && "))
    first_run = install.split(" && ")[-1]
    ci = [line.removesuffix(" > /dev/null") for line in (root / ".ci" / "run").read_text()
          .splitlines() if line.startswith(".venv/bin/mountopt ")]
    assert ci == [first_run]
    argv = shlex.split(first_run)
    assert argv[:2] == [".venv/bin/mountopt", "modes"]
    monkeypatch.chdir(tmp_path)
    (tmp_path / "problems").mkdir()
    (tmp_path / "problems" / "paper_16dof.yaml").write_text(PAPER.read_text())
    assert main(argv[1:]) == 0
    written = {p.relative_to(tmp_path).as_posix() for p in (tmp_path / "results").rglob("*")
               if p.is_file()}
    assert written and not any(p.startswith("results/paper_16dof/") for p in written)
