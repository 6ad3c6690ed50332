"""respond's Campbell diagram (campbell.png): the natural frequencies against engine speed
with the declared orders; its marked crossings are `model.response.resonances`."""

from __future__ import annotations

from pathlib import Path

import pytest
from mountopt.model import units
from mountopt.model.excitation import orders
from mountopt.model.modal import solve_modes
from mountopt.model.problem import load_problem
from mountopt.model.response import resonances

from mountopt.cli import main

PROBLEMS = Path(__file__).resolve().parents[1] / "problems"


def test_each_crossing_is_an_order_meeting_an_excited_body_mode():
    problem = load_problem(PROBLEMS / "paper_16dof.yaml")
    modes = solve_modes(problem.system)
    lo, hi = problem.spec.excitation.sweep_rpm
    found = resonances(problem, modes)
    # closed form: order k meets the mode at f where k · rpm / 60 = f, inside the sweep
    expected = sorted((units.hz_to_rpm(f, k), j + 1) for j, (f, body) in enumerate(
        zip(modes.frequencies_hz, modes.dominant_bodies, strict=True)) if body == "engine"
        for k in orders(problem) if lo <= units.hz_to_rpm(f, k) <= hi)
    assert [r["mode"] for r in found] == [mode for _, mode in expected]
    assert [r["rpm"] for r in found] == pytest.approx([rpm for rpm, _ in expected], rel=1e-12)
    for r in found:
        assert r["order"] * r["rpm"] / 60 == pytest.approx(r["frequency_hz"], rel=1e-12)


def test_respond_draws_the_campbell_diagram(tmp_path, capsys):
    out = tmp_path / "out"
    assert main(["respond", str(PROBLEMS / "nvhteam_6dof.yaml"), "--out", str(out)]) == 0
    assert "campbell.png" in capsys.readouterr().out
    assert (out / "nvhteam_6dof" / "campbell.png").read_bytes()[:4] == b"\x89PNG"
