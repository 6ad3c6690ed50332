"""SI once: the excitation, the seat-rail point, the damping and the load cases are converted
when a problem is loaded (`Problem.inputs`), and a problem at a new design keeps them."""

from pathlib import Path

import numpy as np
import pytest
import yaml
from mountopt.model.problem import from_dict, load_problem
from mountopt.model.response import dsr_idle
from mountopt.optim.design import design_problem
from mountopt.optim.verify import design_problem_at

PROBLEMS = Path(__file__).resolve().parents[1] / "problems"
G = 9.80665  # standard gravity (m/s²), the conversion of accel_g


def test_the_paper_cases_inputs_in_si():
    problem = load_problem(PROBLEMS / "paper_16dof.yaml")
    data = yaml.safe_load((PROBLEMS / "paper_16dof.yaml").read_text())
    seat = problem.inputs.seat_rail
    # dsr.point_mm of the file, in metres
    assert seat.point_m == pytest.approx(np.array(data["dsr"]["point_mm"]) / 1000, abs=1e-15)
    assert (seat.body, seat.direction) == (data["dsr"]["body"], data["dsr"]["direction"])
    ex = problem.inputs.excitation
    assert (ex.idle_rpm, ex.order) == (data["excitation"]["idle_rpm"],
                                       data["excitation"]["order"])
    wrench = problem.inputs.load_cases.wrenches
    mass = data["bodies"]["engine"]["mass_kg"]
    # braking: the engine's inertial force m·g·a (a in g), no moment at its CG
    assert wrench["braking_0.8g"] == pytest.approx([mass * G * 0.8, 0, -mass * G, 0, 0, 0])
    # torque reaction: 90 N·m × 13 × 0.9 about the unit crank axis (0, 1, 0)
    assert wrench["torque_1st_gear"][3:] == pytest.approx([0, 90 * 13 * 0.9, 0])


def test_a_problem_at_a_new_design_keeps_its_inputs():
    dp = design_problem(load_problem(PROBLEMS / "paper_16dof.yaml"))
    at = design_problem_at(dp, dp.start * 1.3)
    assert at.inputs is dp.problem.inputs  # not rebuilt per evaluation
    assert at.system is not dp.problem.system
    # the DSR at the new design is that of a problem loaded with those rates (independent:
    # the file's data with the rates written in N/mm, validated and converted afresh)
    data = yaml.safe_load((PROBLEMS / "paper_16dof.yaml").read_text())
    for name, rates in dp.rates(dp.start * 1.3).items():
        data["elements"][name]["rates_n_per_mm"] = [float(r) / 1000 for r in rates]
    fresh = from_dict(data, "paper_16dof.yaml")
    assert dsr_idle(at)["dsr_acceleration_mm_s2"] == pytest.approx(
        dsr_idle(fresh)["dsr_acceleration_mm_s2"], rel=1e-12)


def test_a_problem_with_another_spec_or_other_bodies_builds_its_own_inputs():
    import dataclasses

    problem = load_problem(PROBLEMS / "paper_16dof.yaml")
    ex = problem.spec.excitation.model_copy(update={"idle_rpm": 900.0})
    faster = dataclasses.replace(problem, spec=problem.spec.model_copy(update={"excitation": ex}))
    assert faster.inputs.excitation.idle_rpm == 900.0
    heavier = [dataclasses.replace(b, mass=b.mass * 1.1) if b.name == "engine" else b
               for b in problem.system.bodies]
    system = dataclasses.replace(problem.system, bodies=tuple(heavier))
    moved = dataclasses.replace(problem, system=system)
    # the engine's inertial load grows with its mass: m·g per g of the 1 g case
    assert moved.inputs.load_cases.wrenches["1g_down"][2] == pytest.approx(
        1.1 * problem.inputs.load_cases.wrenches["1g_down"][2])


def test_an_excitation_without_forces_is_an_error_where_they_are_used_not_at_load():
    data = yaml.safe_load((PROBLEMS / "paper_16dof.yaml").read_text())
    del data["excitation"]["engine"]
    problem = from_dict(data, "no_forces.yaml")  # modes and the load cases still run on it
    assert not problem.inputs.excitation.declares_forces
    assert problem.inputs.load_cases.wrenches
    with pytest.raises(ValueError, match=r"no_forces.yaml: excitation: "):
        dsr_idle(problem)
