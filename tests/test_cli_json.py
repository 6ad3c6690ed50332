"""`--json`: stdout holds the JSON payload alone, even when a solver prints its log (IPOPT
with --print-level > 0 prints through CasADi to Python's stdout, C code to file descriptor 1):
the log goes to stderr."""

import json
import subprocess
import sys
from pathlib import Path

import pytest

PROBLEMS = Path(__file__).resolve().parents[1] / "problems"
ROOT = Path(__file__).resolve().parents[1]


def _run(*argv, cwd):
    return subprocess.run([sys.executable, *argv], capture_output=True, text=True, cwd=cwd,
                          timeout=300)


@pytest.mark.slow  # over ~6 s in the default run's measurements
def test_solve_json_with_ipopt_log_is_json(tmp_path):
    proc = _run("-m", "mountopt.cli", "solve", str(PROBLEMS / "nvhteam_6dof.yaml"), "--json",
                "--print-level", "5", "--out", str(tmp_path), cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    payload = json.loads(proc.stdout)  # the whole of stdout
    assert payload["problem"] == "nvhteam_6dof" and payload["status"] == "optimal"
    assert "This is Ipopt" in proc.stderr and "EXIT: Optimal Solution Found." in proc.stderr


def test_json_stdout_sends_python_and_c_output_to_stderr(tmp_path):
    """The helper itself: a write to file descriptor 1 (as C code does) and a print() (as
    CasADi does) both land on stderr; C's buffer is flushed there, not after the JSON."""
    script = tmp_path / "probe.py"
    script.write_text(
        "import ctypes, os\n"
        "from mountopt.common import json_stdout, print_json\n"
        "libc = ctypes.CDLL(None)\n"
        "with json_stdout():\n"
        "    os.write(1, b'fd1 log\\n')\n"
        "    libc.printf(b'C stdio log\\n')  # buffered by libc\n"
        "    print('python log')\n"
        "    print_json({'a': 1})\n"
        "print('after')\n")
    proc = _run(str(script), cwd=ROOT)
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout == '{\n  "a": 1\n}\nafter\n'
    for line in ("fd1 log", "C stdio log", "python log"):
        assert line in proc.stderr


@pytest.mark.slow  # over ~6 s in the default run's measurements
def test_every_command_json_is_on_stdout(tmp_path):
    # schema prints its JSON itself: it must use the JSON channel too, not a plain print
    # (under --json, plain prints go to stderr)
    for argv in (("schema", "--json"), ("modes", str(PROBLEMS / "nvhteam_6dof.yaml"), "--json",
                                        "--out", str(tmp_path))):
        proc = _run("-m", "mountopt.cli", *argv, cwd=tmp_path)  # not the repo: its mountopt/
        assert proc.returncode == 0, proc.stderr
        assert isinstance(json.loads(proc.stdout), dict), argv
