"""The solver against a MuJoCo simulation with known forces (issues #4, #8 targets), in CI.

Scenario (a), squat and sway in double support, at 2 s (the shortest plan the simulation
allows): simulated with our exact body, labelled by ``forcelabel``, compared with the truth.
The table's helpers (scenario properties, targets, formatting) run without a simulation.
"""

from __future__ import annotations

import numpy as np
import pytest

from pipelines import perturb as P
from pipelines.validate import (
    SCENARIOS,
    TARGETS,
    compare,
    format_table,
    parse_perturbations,
    torque_target,
    verdict,
)


def test_scenario_table_and_targets():
    assert SCENARIOS["c"].holding and SCENARIOS["d"].push and SCENARIOS["e"].push
    assert parse_perturbations("variants") == list(P.VARIANTS)
    assert torque_target("a", "clean") == 0.3
    assert torque_target("a", "jitter_hi") == 0.5
    assert torque_target("d", "clean") == 0.6
    assert parse_perturbations("all")[0] == "clean"
    with pytest.raises(ValueError):
        parse_perturbations("clean,nope")
    figures = {
        "ground_rmse_pct_bw": 1.0,
        "ground_floor_pct_bw": 0.8,
        "ground_excess_pct_bw": 0.2,
        "hand_rmse_pct_obj": 9.0,
        "hand_floor_pct_obj": 1.0,
        "hand_excess_pct_obj": 8.0,
        "torque_norm_ratio": 0.4,
        "root_median_pct_bw": 0.1,
        "adhesion_N": 0.0,
        "foot_off_pct_bw": 0.0,
        "squeeze_ratio": 0.5,
        "converged": True,
    }
    assert verdict(figures, "c", "clean") == ["hand_excess_pct_obj", "torque_norm_ratio"]
    assert verdict(figures, "d", "clean") == []  # a push: hand reported only, τ ≤ 0.6
    table = format_table(
        {
            "d": {
                "clean": {
                    **figures,
                    "ipopt": ["Solve_Succeeded"],
                    "solve_s": 1.0,
                    "missed": [],
                    "passed": True,
                }
            }
        }  # fmt: skip
    )
    assert "(9.00)" in table and "PASS" in table



def test_a_recording_rate_the_simulator_cannot_make_is_refused(capsys):
    """``--fps`` records the simulations at another rate; 45 fps does not divide the physics
    rate (600 Hz), so the command refuses it before simulating, naming the rates it can."""
    from pipelines.validate import main

    with pytest.raises(SystemExit) as stop:
        main(["a", "--fps", "45"])
    assert stop.value.code == 2
    assert "45 fps: must divide the physics rate" in capsys.readouterr().err


def test_a_simulation_that_fails_is_one_failed_row_and_the_others_run(monkeypatch, capsys):
    """A simulated person the controller cannot balance (``--sim-person``) makes the
    simulator raise; the table shows that scenario as one failed row naming the error, runs
    the others and exits 1. Here every simulation fails, so no case is labelled."""
    from pipelines import validate as V

    def diverges(name, *args):
        raise RuntimeError(f"scenario {name}: simulation diverged at t = 1.988 s")

    monkeypatch.setattr(V, "scenario_data", diverges)
    assert V.main(["ab", "--perturb", "clean", "--sim-person", "mass_kg=58"]) == 1
    out = capsys.readouterr().out
    for name in "ab":
        assert f"{name} simulation" in out
        assert f"FAIL simulation: scenario {name}: simulation diverged at t = 1.988 s" in out
    assert "0/2 cases pass; 2 miss a target" in out


def test_push_cases_given_the_floor_friction_have_targets():
    """Issue #9: a push labelled with the simulator's floor friction has the hand (floor + 5 %
    of the box's weight), ground and exact-kinematics torque targets; a guess 50 % off has
    none."""
    from pipelines.validate import FRICTION_CASES, floor_friction

    assert {"mu_known", "mu_known_jitter_lo", "mu_off50"} <= set(parse_perturbations("all"))
    assert set(FRICTION_CASES) <= set(parse_perturbations("all"))
    assert floor_friction("d") == 0.2 and floor_friction("h") == 0.15
    assert floor_friction("a") is None
    assert torque_target("d", "mu_known") == 0.3
    assert torque_target("d", "mu_known_jitter_lo") == 0.5
    figures = {"hand_excess_pct_obj": 4.0, "ground_excess_pct_bw": 0.6, "torque_norm_ratio": 0.2,
               "converged": True}  # fmt: skip
    assert verdict(figures, "d", "mu_known") == ["ground_excess_pct_bw"]
    assert verdict({**figures, "hand_excess_pct_obj": 6.0}, "h", "mu_known") == [
        "ground_excess_pct_bw", "hand_excess_pct_obj"]  # fmt: skip
    assert verdict({**figures, "torque_norm_ratio": 5.0}, "d", "mu_off50") == []


def test_seated_cases_split_ground_and_seat():
    """Seated (i, j): ``ground`` is the feet's force against the truth's ``ground_force``, the
    ``seat`` split every other scene point's against ``seat_force``, and the ground target
    applies to the total (the Newton floor is the total's too)."""
    assert SCENARIOS["i"].seat and SCENARIOS["j"].seat and not SCENARIOS["a"].seat
    T, m, g = 12, 70.0, 9.81
    W = m * g
    names = np.array(["left_heel_medial", "right_toe", "left_buttock", "right_thigh_back"])
    ground = np.tile([0.0, 0.0, 0.15 * W], (T, 1))
    seat = np.tile([0.0, 0.0, 0.85 * W], (T, 1))
    lam = np.zeros((T, 4, 3))
    lam[:, 0, 2] = lam[:, 1, 2] = 0.1 * W  # feet 20 %: 5 % too much
    lam[:, 2, 2] = lam[:, 3, 2] = 0.4 * W  # seat 80 %: 5 % too little; the total is right
    truth = {
        "body_mass": np.array(m),
        "gravity": np.array([0.0, 0.0, -g]),
        "ground_force": ground,
        "seat_force": seat,
        "joint_torque": np.zeros((T, 69)),
        "foot_contact": np.ones((T, 2), bool),
    }
    labels = {
        "names_s": names,
        "lambda_s": lam,
        "tau": np.zeros((T, 75)),
        "residual_root": np.zeros((T, 6)),
        "normal_force_s": lam[..., 2],
    }
    f = compare(labels, truth)
    assert f["ground_rmse_pct_bw"] == pytest.approx(5.0)
    assert f["seat_split_pct_bw"] == pytest.approx(5.0)
    assert f["total_rmse_pct_bw"] == pytest.approx(0.0, abs=1e-9)
    f.update(ground_floor_pct_bw=0.0, ground_excess_pct_bw=0.0, converged=True)
    assert verdict(f, "i", "clean") == ["seat_split_pct_bw"]
    f.update(ipopt=["Solve_Succeeded"], solve_s=1.0, missed=[], passed=False)
    header, _, row = format_table({"i": {"clean": f}}).splitlines()
    assert "seat" in header.split() and row.split()[1:5] == ["clean", "5.00", "0.00", "5.00"]
    del truth["seat_force"]  # standing: every scene point against ground_force
    assert "seat_split_pct_bw" not in compare(labels, truth)


@pytest.mark.slow
def test_squat_and_sway_meets_the_targets():
    pytest.importorskip("mujoco")
    from pipelines.validate import run

    figures = run("a", duration_s=2.0, perturbations=["clean"])["a"]["clean"]
    assert figures["passed"], figures["missed"]
    for key, limit in TARGETS.items():
        if key in figures:
            assert figures[key] <= limit, (key, figures[key])
    # Beyond the targets: the labels explain nearly all of the motion, and the joint torques
    # are closer to the truth than their own size.
    assert figures["root_median_pct_bw"] < 0.2
    assert figures["joint_torque_rmse_Nm"] < 0.5 * figures["joint_torque_truth_rms_Nm"]


@pytest.mark.slow
def test_box_lift_meets_the_targets(tmp_path):
    """Scenario (c), a 4 kg box lifted with hands welded to it, 2 s, as simulated and as a
    capture would give it (0.5 mm / 0.0015 rad pose jitter; the palms 12 or 18 mm off the box;
    errors that wander, ``pose_drift``, which pitch the planted soles): the hand–object force
    against the truth, the object's own equations, no squeeze, and every frame's solve
    converged. ``pose_drift`` needs the sole pitch (``[contact_law] rest_pitch_rad``): with the
    soles moved as one its τ ratio is 0.60 against the target 0.5 (pitched: 0.13)."""
    pytest.importorskip("mujoco")
    from pipelines import perturb as P
    from pipelines.validate import run, run_case, scenario_data

    cases = run(
        "c", duration_s=2.0, out_dir=tmp_path,
        perturbations=["clean", "jitter_lo", "hands_off12", "pose_drift"],
    )["c"]  # fmt: skip
    # the palms 18 mm off the box (past the table's 12): each hand's grasped surface is
    # moved out to it (``hand_calibration_m``); before that, 74 % of the box's weight off
    seq, truth = scenario_data("c", 2.0, tmp_path)
    cases["hands_off18"] = run_case("c", "clean", P.move_grasped_faces(seq, -0.018), truth)
    clean = cases["clean"]
    assert cases["hands_off18"]["hand_rmse_pct_obj"] < clean["hand_rmse_pct_obj"] + 0.5
    assert cases["hands_off18"]["torque_norm_ratio"] < clean["torque_norm_ratio"] + 0.05
    for perturbation, figures in cases.items():
        assert figures["passed"], (perturbation, figures["missed"])
        assert "hand_rmse_pct_obj" in figures and "squeeze_ratio" in figures
        # the torque oracle (the law's reachable forces closest to the truth's torques) is at
        # least as close as the labels (norm-based ratio: 0.01 of slack)
        assert figures["torque_oracle_ratio"] <= figures["torque_norm_ratio"] + 0.01
        assert set(figures["ipopt"]) <= {"Solve_Succeeded", "Solved_To_Acceptable_Level"}


@pytest.mark.slow
def test_a_pushed_box_registered_over_the_floor_still_stands_on_it(tmp_path):
    """Scenario (d), the 8 kg box pushed along the floor, 4.5 s (its shortest), with the
    object alone registered 6 mm up (``obj_float6``): the object calibration (``[contact_law]
    object_calibration_m``) moves its floor out to it, so the floor carries the box as in the
    clean case. Without it the box stood on nothing and the hands carried its whole weight
    (hand force 102 % of the box's weight off, against 14.5 clean)."""
    pytest.importorskip("mujoco")
    from pipelines.validate import run

    cases = run("d", duration_s=4.5, out_dir=tmp_path, perturbations=["clean", "obj_float6"])["d"]
    clean, floating = cases["clean"], cases["obj_float6"]
    assert floating["hand_rmse_pct_obj"] < clean["hand_rmse_pct_obj"] + 1.0
    assert floating["ground_rmse_pct_bw"] < clean["ground_rmse_pct_bw"] + 0.2
    assert floating["torque_norm_ratio"] < clean["torque_norm_ratio"] + 0.05
