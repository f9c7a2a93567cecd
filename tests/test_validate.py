"""The solver against a MuJoCo simulation with known forces (issue #4 targets), in CI.

Scenario (a), squat and sway in double support, at 2 s (the shortest plan the simulation
allows): simulated with our exact body, labelled by ``forcelabel``, compared with the truth.
"""

from __future__ import annotations

import pytest

pytest.importorskip("mujoco")

from pipelines.validate import TARGETS, run  # noqa: E402


@pytest.mark.slow
def test_squat_and_sway_meets_the_targets():
    figures = run("a", duration_s=2.0)["a"]
    for key, limit in TARGETS.items():
        if key in figures:
            assert figures[key] <= limit, (key, figures[key])
    # Beyond the targets: the labels explain nearly all of the motion, and the joint torques
    # are closer to the truth than their own size.
    assert figures["root_median_pct_bw"] < 0.2
    assert figures["joint_torque_rmse_Nm"] < 0.5 * figures["joint_torque_truth_rms_Nm"]


@pytest.mark.slow
def test_box_lift_meets_the_targets():
    """Scenario (c), a 4 kg box lifted with hands welded to it, 2 s: the hand–object force
    against the truth, the object's own equations, and every window converged."""
    figures = run("c", duration_s=2.0)["c"]
    for key, limit in TARGETS.items():
        if key in figures:
            assert figures[key] <= limit, (key, figures[key])
    assert "hand_rmse_pct_obj" in figures
    assert set(figures["ipopt"]) <= {"Solve_Succeeded", "Solved_To_Acceptable_Level"}
