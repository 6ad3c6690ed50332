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
