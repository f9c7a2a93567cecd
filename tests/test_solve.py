"""The force solve on analytic cases: a body standing still, and the output contract."""

from __future__ import annotations

import json

import numpy as np
import pytest

from forcelabel.cli import EXIT_BAD_INPUT, main
from forcelabel.config import Config, SolverConfig
from forcelabel.contact_law import COEFFICIENTS, ContactLawConfig
from forcelabel.contact_points import point_part, point_side
from forcelabel.label_store import array_shapes
from forcelabel.labeling import EXTRA_KEYS, OUTPUT_KEYS, label_sequence
from forcelabel.solve import WindowShape, window_nlp, window_starts
from forcelabel.solve.nlp import frame_parameters, window_shape
from pipelines.synthetic import random_smooth_motion, write_npz
from tests.helpers import one_foot_floating, standing_files
from tests.test_contact_geometry import standing_on_ground

G = 9.81
CFG = Config(solver=SolverConfig(window_frames=20, window_overlap=6))
NLP_CFG = Config(solver=SolverConfig(method="nlp", window_frames=20, window_overlap=6))
"""The windowed IPOPT NLP (``method = "nlp"``), for the tests of its own machinery."""


@pytest.mark.parametrize(
    "T, W, overlap", [(5, 20, 6), (20, 20, 6), (21, 20, 6), (100, 20, 6), (57, 20, 0)]
)
def test_windows_cover_every_frame_with_fixed_length(T, W, overlap):
    starts = window_starts(T, W, overlap)
    covered = np.zeros(T, dtype=bool)
    for s in starts:
        covered[s : s + W] = True
        assert s + min(W, T) <= T
    assert covered.all()
    assert all(b - a <= W - overlap for a, b in zip(starts, starts[1:]))


@pytest.mark.parametrize("smoothed", [(), ("kappa",), ("rho", "mu"), COEFFICIENTS])
def test_window_derivatives_are_casadis_over_the_whole_window(smoothed):
    """Our per-frame objective gradient, constraint Jacobian and Lagrangian Hessian (plus the
    smoothness term's) equal CasADi's own of the window NLP, at a random point with every
    contact group and an object."""
    import casadi as ca

    coupling = np.eye(4, dtype=bool)
    coupling[2, 3] = coupling[3, 2] = True  # the two hand points share a joint, the feet none
    shape = WindowShape(3, 2, 2, True, 1, tuple(coupling.ravel().tolist()))
    cfg = Config(solver=SolverConfig(smooth_coefficients=smoothed))
    nlp, derivatives, _ = window_nlp(shape, cfg)
    x, p = nlp["x"], nlp["p"]
    sigma, lam = ca.MX.sym("sigma"), ca.MX.sym("lam", nlp["g"].numel())
    lagrangian = sigma * nlp["f"] + ca.dot(lam, nlp["g"])
    reference = ca.Function(
        "ref",
        [x, p, sigma, lam],
        [
            ca.triu(ca.hessian(lagrangian, x)[0]),
            nlp["g"],
            ca.jacobian(nlp["g"], x),
            nlp["f"],
            ca.gradient(nlp["f"], x),
        ],
    )
    rng = np.random.default_rng(3)
    values = [rng.uniform(0.2, 2.0, x.numel()), rng.normal(0.0, 0.02, p.numel()), 0.7]
    values.append(rng.normal(0.0, 1.0, lam.numel()))
    theirs_all = [np.array(m) for m in reference(*values)]
    ours = [np.array(derivatives["hess_lag"](*values))]
    ours += [np.array(m) for m in derivatives["jac_g"](*values[:2])]
    ours += [np.array(m) for m in derivatives["grad_f"](*values[:2])]
    for mine, theirs in zip(ours, theirs_all, strict=True):
        assert np.abs(theirs).max() > 1e-3
        np.testing.assert_allclose(mine, theirs, rtol=1e-9, atol=1e-9 * np.abs(theirs).max())


def test_joint_coupling_follows_the_kinematic_tree(standing_labels):
    """Points on different legs move no common joint, so their joint-torque terms don't
    interact (the pattern of ``Q``); points on one leg do, and so do the two palms (the spine)."""
    from forcelabel.labeling import _problem, prepare_stages

    seq = standing_labels[0]
    stages = prepare_stages(seq, CFG, None)
    names = list(stages.scene_in.names)
    data = _problem(stages, seq.num_frames)
    coupling = np.array(window_shape(data, 20).joint_coupling).reshape(len(names), len(names))
    leg = ("foot", "seat")  # the soles and the thigh's back (the buttocks are the pelvis's)
    left = [i for i, n in enumerate(names) if point_side(n) == "left" and point_part(n) in leg]
    right = [i for i, n in enumerate(names) if point_side(n) == "right" and point_part(n) in leg]
    assert len(left) == len(right) == 6
    assert not coupling[np.ix_(left, right)].any()
    assert coupling[np.ix_(left, left)].all() and coupling[np.ix_(right, right)].all()
    assert coupling[names.index("left_palm"), names.index("right_palm")]


@pytest.fixture(scope="module")
def standing_labels():
    seq, body, _ = standing_on_ground(40)
    return seq, body, label_sequence(seq, CFG)


def test_standing_still_is_carried_by_the_soles(standing_labels):
    """Held still on flat ground: the ground carries m g (to 0.1 %), the root residual is below
    0.1 % of body weight, nothing adheres, and points off the ground carry nothing."""
    seq, body, labels = standing_labels
    a = labels.arrays
    weight = body.total_mass_kg * G
    total = a["lambda_s"].sum(axis=1)
    np.testing.assert_allclose(total[:, 2], weight, rtol=1e-3)
    assert np.abs(total[:, :2]).max() < 1e-3 * weight
    assert labels.quality["root_force_pct_bw_median"] < 0.1
    assert labels.quality["min_normal_force_N"] > -1.0
    sole = np.array([point_part(n) == "foot" for n in a["names_s"]])
    assert np.abs(a["lambda_s"][:, ~sole]).max() < 1e-3 * weight
    assert labels.quality["passed"] and labels.meta["solver"]["converged"]
    assert np.all(a["A"][..., 0] > 0) and np.all(a["A"][..., 1] > 0)
    assert np.all(a["A"][..., 2:] >= 0) and np.all(a["A"][..., 3] <= CFG.solver.mu_max + 1e-9)


def test_solve_is_deterministic(standing_labels):
    seq, _, labels = standing_labels
    again = label_sequence(seq, CFG)
    for key in ("A", "lambda_s", "tau"):
        np.testing.assert_array_equal(labels.arrays[key], again.arrays[key])


def test_tau_is_inverse_dynamics_minus_contact(standing_labels):
    """τ + Σ Jᵀλ = M q̈ + C + G exactly: the joint torques are what the contacts leave."""
    from forcelabel.dynamics import body_dynamics
    from forcelabel.kinematics import body_trajectory
    from forcelabel.layout import TAU_ROOT, TAU_ROOT_FORCE, WRENCH_FORCE

    seq, body, labels = standing_labels
    dyn = body_dynamics(body, body_trajectory(seq, body.model))
    root = labels.arrays["tau"][:, TAU_ROOT]
    np.testing.assert_array_equal(root, labels.arrays["residual_root"])
    tau_id_root_force = dyn.tau_id[:, TAU_ROOT_FORCE]
    np.testing.assert_allclose(
        labels.arrays["lambda_s"].sum(axis=1) + root[:, WRENCH_FORCE], tau_id_root_force,
        atol=1e-9,
    )


def test_cli_writes_the_output_contract(tmp_path, capsys):
    path, cfg = standing_files(tmp_path, 20)
    out = tmp_path / "labels.npz"
    assert main(["solve", str(path), "-o", str(out), "--config", str(cfg)]) == 0
    printed = capsys.readouterr().out
    assert "root force" in printed and "PASS" in printed and str(out) in printed
    with np.load(out) as f:
        assert set(f.files) == set(OUTPUT_KEYS) | set(EXTRA_KEYS)
        T, Cs, Co = 20, len(f["names_s"]), len(f["names_o"])
        shapes = array_shapes({"T": T, "Cs": Cs, "Co": Co})
        for key, shape in shapes.items():
            assert f[key].shape == shape, key
        meta = json.loads(str(f["meta"]))
    assert meta["config"]["solver"]["window_frames"] == 20
    assert meta["config"]["contact_law"]["d0_m"] == ContactLawConfig().d0_m
    assert meta["body"]["inertia_source"] == "de_leva" and "forcelabel_version" in meta


def test_cli_solve_bad_input_exit_2(tmp_path, capsys):
    arrays = random_smooth_motion(20)
    del arrays["fps"]
    path = write_npz(tmp_path / "nofps_seq.npz", arrays)
    assert main(["solve", str(path)]) == EXIT_BAD_INPUT
    assert "'fps'" in capsys.readouterr().err


def test_one_built_solver_serves_bodies_of_any_mass():
    """Weights are parameters: a lighter person with the same point counts reuses the solver."""
    from forcelabel.sequence import validate_sequence
    from forcelabel.solve import build_window_solver
    from pipelines.synthetic import standing_motion

    arrays = standing_motion(20)
    label_sequence(validate_sequence(arrays, "heavy"), NLP_CFG)
    before = build_window_solver.cache_info()
    arrays["body_mass"] = np.array(55.0)
    light = label_sequence(validate_sequence(arrays, "light"), NLP_CFG)
    after = build_window_solver.cache_info()
    assert after.misses == before.misses and after.hits > before.hits
    total = light.arrays["lambda_s"].sum(axis=1)[:, 2]
    np.testing.assert_allclose(total, 55.0 * G, rtol=1e-3)


def test_a_window_that_does_not_converge_is_solved_again_with_the_retry_options():
    """First solves capped at 1 iteration cannot converge; the retry (200) does, and the
    sequence is then as converged and as physical as a plain solve."""
    from forcelabel.sequence import validate_sequence
    from pipelines.synthetic import standing_motion

    seq = validate_sequence(standing_motion(20), "standing")
    capped = dict(SolverConfig().ipopt, max_iter=1)
    solver = SolverConfig(
        method="nlp", window_frames=20, ipopt=capped, retry_ipopt={"max_iter": 200}
    )
    labels = label_sequence(seq, Config(solver=solver))
    meta = labels.meta["solver"]
    assert meta["retried_windows"] == [0] and meta["converged"]
    total = labels.arrays["lambda_s"].sum(axis=1)[:, 2]
    np.testing.assert_allclose(total, float(seq.body_mass_kg) * G, rtol=1e-3)
    # Retry options that leave ipopt's as they are would repeat the same solve: no retry.
    same = {"mu_init": capped["mu_init"]}
    without = SolverConfig(method="nlp", window_frames=20, ipopt=capped, retry_ipopt=same)
    assert without.retry_options is None
    meta = label_sequence(seq, Config(solver=without)).meta["solver"]
    assert meta["retried_windows"] == [] and not meta["converged"]


def test_new_frames_start_consistent_with_the_law_and_the_residuals():
    """The warm start of new frames meets every equality: the residuals are what the law's
    forces at the start's coefficients leave."""
    from forcelabel.labeling import _problem, prepare_stages
    from forcelabel.solve import build_window_solver

    seq, _, _ = standing_on_ground(20)
    data = _problem(prepare_stages(seq, CFG, None), seq.num_frames)
    shape = window_shape(data, 20)
    built = build_window_solver(shape, NLP_CFG)
    C, R, nvf = shape.num_points, shape.num_residuals, shape.num_vars_frame
    rng = np.random.default_rng(0)
    v = np.concatenate([rng.uniform(0.5, 1.5, (20, 4 * C)), rng.normal(0, 1, (20, nvf - 4 * C))], 1)
    params = frame_parameters(data, 0, 20)
    g = np.asarray(built.frame_constraints.map(20)(built.consistent(v, params).T, params))
    equalities = g[C:]  # after the normal forces' inequalities
    assert equalities.shape[0] == R
    np.testing.assert_allclose(equalities, 0.0, atol=1e-12)


def test_points_out_of_reach_are_frozen_and_change_nothing(monkeypatch):
    """Standing: the points off the ground (buttocks, backs, thighs, palms: ≥ 15 cm up, far
    beyond the gate's reach of d0 + 2.8 cm) are frozen at their lower bounds, and the forces
    and joint torques equal a solve with every point free to 2e-5 of body weight (N, and N·m
    per 1 m): IPOPT's tol (1e-6, scaled) fixes the feet's flat load split to ~1e-5 of it."""
    from forcelabel.solve import ProblemData

    seq, _, _ = standing_on_ground(40)
    a = label_sequence(seq, NLP_CFG).arrays
    off = np.array([point_part(n) != "foot" for n in a["names_s"]])
    lower = np.array([1e-6 * CFG.solver.kappa_prior, 1e-6 * CFG.solver.delta_prior, 0.0, 0.0])
    np.testing.assert_allclose(a["A"][:, off], np.broadcast_to(lower, a["A"][:, off].shape))
    assert not np.allclose(a["A"][:, ~off], lower)
    monkeypatch.setattr(ProblemData, "out_of_reach", lambda self, *args: np.zeros(0, bool))
    free = label_sequence(seq, NLP_CFG).arrays
    assert not np.allclose(free["A"][:, off], lower)  # the points were free this time
    tol = 2e-5 * float(seq.body_mass_kg) * G
    np.testing.assert_allclose(free["lambda_s"], a["lambda_s"], atol=tol)
    np.testing.assert_allclose(free["tau"], a["tau"], atol=tol)


def test_floating_feet_are_put_back_on_the_ground(tmp_path, capsys):
    """Standing with the whole capture 8 mm too high (more than the 5 mm contact buffer): the
    ground plane moves up to the planted soles (meta ``ground_offset_m`` = 8 mm) and carries
    m g; without the calibration no spring can push from 8 mm and the root is left with most
    of the weight."""
    from forcelabel.contact_law import ContactLawConfig as Law
    from forcelabel.sequence import validate_sequence
    from pipelines.synthetic import standing_motion

    motion = standing_motion(20)
    motion["root_pos"] = motion["root_pos"] + np.array([0.0, 0.0, 0.008])
    seq = validate_sequence(motion, "floating")
    weight = float(seq.body_mass_kg) * G
    labels = label_sequence(seq, CFG)
    assert labels.meta["ground_offset_m"] == pytest.approx(0.008, abs=1e-6)
    path, out = tmp_path / "floating.npz", tmp_path / "labels.npz"
    write_npz(path, motion)
    assert main(["solve", str(path), "-o", str(out)]) == 0
    assert "ground       moved +8.0 mm" in capsys.readouterr().out
    np.testing.assert_allclose(labels.arrays["lambda_s"].sum(axis=1)[:, 2], weight, rtol=1e-3)
    assert labels.quality["root_force_pct_bw_median"] < 0.1
    # both feet rest: no sole is lifted as a whole (its heels keep their height); the sole
    # pitch lowers only the balls and toes, which standing_motion's pose leaves up to 4 mm
    # above the heels' line, and nothing moves with the pitch off
    offsets = labels.arrays["scene_offset_m"]
    names = [str(n) for n in labels.arrays["names_s"]]
    heels = [c for c, n in enumerate(names) if "heel" in n]
    np.testing.assert_allclose(offsets[:, heels], 0.0, atol=1e-4)
    assert 0.001 < offsets.max() < 0.005
    flat = Config(contact_law=Law(rest_pitch_rad=0.0), solver=CFG.solver)
    np.testing.assert_allclose(label_sequence(seq, flat).arrays["scene_offset_m"], 0.0, atol=1e-9)
    off = Config(
        contact_law=Law(ground_calibration_m=0.0, rest_calibration_m=0.0), solver=CFG.solver
    )
    uncalibrated = label_sequence(seq, off)
    assert uncalibrated.meta["ground_offset_m"] == 0.0
    assert uncalibrated.quality["root_force_pct_bw_median"] > 50.0
    # the rest calibration alone: each planted foot's ground moved up to its lowest point, less
    # the touch tolerance (standing_motion's lowest left sole point rests 2 mm higher than the
    # right's: 10 and 8 mm up; its balls and toes, up to 4.3 and 9 mm above the heels, pitched
    # down by up to 5.2 mm), and the feet carry the weight as well
    feet_only = Config(contact_law=Law(ground_calibration_m=0.0), solver=CFG.solver)
    by_feet = label_sequence(seq, feet_only)
    tol = CFG.solver.touch_tolerance_m
    for side, up in (("left", 0.010), ("right", 0.008)):
        sole = [c for c, n in enumerate(by_feet.arrays["names_s"])
                if point_side(str(n)) == side and point_part(str(n)) == "foot"]  # fmt: skip
        moved = by_feet.arrays["scene_offset_m"][:, sole]
        # the lowest point to the tolerance, within 0.2 mm: the line under a toed-out sole
        # may pass through a heel point and the ball, just under the other heel point
        np.testing.assert_allclose(moved.min(axis=1), up - tol, atol=2e-4)
        assert (moved.max(axis=1) < up - tol + 0.0055).all()
    np.testing.assert_allclose(by_feet.arrays["lambda_s"].sum(axis=1)[:, 2], weight, rtol=1e-3)
    assert by_feet.quality["root_force_pct_bw_median"] < 0.1


def test_a_capture_under_the_floor_is_put_back_on_it(tmp_path, capsys):
    """Standing with the whole capture 60 mm under the floor, beyond the deep-penetration
    gate's open range (22 mm) and the 2 cm a floating capture is calibrated by: the ground
    moves down to the planted soles (under the floor the limit is ``sink_calibration_m``),
    and the feet carry m g. Without the ground calibration each planted sole gets the floor
    moved in to it, to the gate's open range (``scene_offset_m`` −38 mm at its lowest point),
    and carries m g as well; with neither, the gate is closed (it passes 3e-7 at 60 mm) and
    the root keeps the weight."""
    from forcelabel.contact_law import ContactLawConfig as Law
    from forcelabel.sequence import validate_sequence
    from pipelines.synthetic import standing_motion

    motion = standing_motion(20)
    motion["root_pos"] = motion["root_pos"] - np.array([0.0, 0.0, 0.060])
    seq = validate_sequence(motion, "sunk")
    weight = float(seq.body_mass_kg) * G
    labels = label_sequence(seq, CFG)
    assert labels.meta["ground_offset_m"] == pytest.approx(-0.060, abs=1e-6)
    np.testing.assert_allclose(labels.arrays["lambda_s"].sum(axis=1)[:, 2], weight, rtol=1e-3)
    assert labels.quality["root_force_pct_bw_median"] < 0.1
    per_part = Config(contact_law=Law(ground_calibration_m=0.0), solver=CFG.solver)
    by_parts = label_sequence(seq, per_part)
    offsets = by_parts.arrays["scene_offset_m"]
    free = per_part.contact_law.d1_m - 4.0 / per_part.contact_law.beta_per_m  # 22 mm
    for side in ("left", "right"):
        sole = [c for c, n in enumerate(by_parts.arrays["names_s"])
                if point_side(str(n)) == side and point_part(str(n)) == "foot"]  # fmt: skip
        assert (offsets[:, sole] < 0).all()  # moved in
    np.testing.assert_allclose(by_parts.arrays["lambda_s"].sum(axis=1)[:, 2], weight, rtol=1e-3)
    assert by_parts.quality["root_force_pct_bw_median"] < 0.1
    assert offsets.min() == pytest.approx(-(0.060 - free), abs=2e-3)  # the lowest point's move
    neither = Config(contact_law=Law(ground_calibration_m=0.0, sink_calibration_m=0.0),
                     solver=CFG.solver)  # fmt: skip
    assert label_sequence(seq, neither).quality["root_force_pct_bw_median"] > 50.0
    path, toml = tmp_path / "sunk.npz", tmp_path / "cfg.toml"
    write_npz(path, motion)
    toml.write_text("[contact_law]\nground_calibration_m = 0.0\n")
    assert main(["solve", str(path), "--config", str(toml), "-o", str(tmp_path / "l.npz")]) == 0
    assert "left foot    scene moved in to it (sunk deep into it) in 100 % of frames" in \
        capsys.readouterr().out  # fmt: skip


def test_a_capture_floating_beyond_the_limit_is_reported_with_its_height(tmp_path, capsys):
    """Standing with the capture 30 mm up, beyond the 2 cm a floating capture is calibrated by
    (feet held off the floor look the same): the labels fail, and ``forcelabel solve`` says
    where the planted points rest (``meta["planted_height_m"]``) and which limit to raise;
    raised to 4 cm, the ground moves up to them and the labels pass."""
    from pipelines.synthetic import standing_motion

    motion = standing_motion(20)
    motion["root_pos"] = motion["root_pos"] + np.array([0.0, 0.0, 0.030])
    path, out, toml = tmp_path / "up.npz", tmp_path / "l.npz", tmp_path / "cfg.toml"
    write_npz(path, motion)
    assert main(["solve", str(path), "-o", str(out)]) == 0
    printed = capsys.readouterr().out
    assert "the planted points rest +30.0 mm from the ground plane, beyond" in printed
    assert "quality      FAIL" in printed
    meta = json.loads(str(np.load(out)["meta"]))
    assert meta["planted_height_m"] == pytest.approx(0.030, abs=1e-6)
    assert meta["ground_offset_m"] == 0.0
    toml.write_text("[contact_law]\nground_calibration_m = 0.04\n")
    assert main(["solve", str(path), "--config", str(toml), "-o", str(out)]) == 0
    printed = capsys.readouterr().out
    assert "ground       moved +30.0 mm" in printed and "quality      PASS" in printed
    assert "beyond the calibration's limits" not in printed


def test_one_floating_foot_is_put_back_on_the_ground(tmp_path, capsys):
    """Standing, the capture tilted 2.2° sideways about the right sole (a floor plane
    registered off by that): the left sole floats 8.5 mm, beyond the 5 mm buffer, which the
    ground calibration (the median lowest planted point: the right sole) leaves. The rest
    calibration moves the ground up to the left sole, its lowest point to the touch
    tolerance (with the sole pitch its balls and toe by up to 1 mm more, to the line under
    the sole; with it off the sole moves as one); both feet then carry the body and the
    root's moment is balanced. Without it the right foot carries all of the weight and 51 N·m
    of the moment stays unexplained."""
    from forcelabel.contact_law import ContactLawConfig as Law
    from forcelabel.sequence import validate_sequence

    motion, sole, lowest_left = one_foot_floating(20)
    seq = validate_sequence(motion, "tilted")
    weight = float(seq.body_mass_kg) * G
    labels = label_sequence(seq, CFG)
    expected = lowest_left - labels.meta["ground_offset_m"] - CFG.solver.touch_tolerance_m
    offsets = labels.arrays["scene_offset_m"]
    left = offsets[:, sole["left"]]
    np.testing.assert_allclose(left.min(axis=1), expected, atol=1e-4)
    assert (left.max(axis=1) < expected + 0.0015).all()
    flat = label_sequence(seq, Config(contact_law=Law(rest_pitch_rad=0.0), solver=CFG.solver))
    np.testing.assert_allclose(flat.arrays["scene_offset_m"][:, sole["left"]], expected, atol=1e-4)
    # the right sole rests: its heels keep their height (its balls pitched down by < 2 mm);
    # no seat point moves
    right = offsets[:, sole["right"]]
    np.testing.assert_allclose(right.min(axis=1), 0.0, atol=1e-9)
    assert right.max() < 0.002
    others = np.setdiff1d(np.arange(offsets.shape[1]), sole["left"] + sole["right"])
    np.testing.assert_array_equal(offsets[:, others], 0.0)
    for side in ("left", "right"):
        assert (labels.arrays["lambda_s"][:, sole[side], 2].sum(axis=1) > 0.3 * weight).all()
    assert labels.quality["root_torque_Nm_median"] < 0.1
    assert labels.quality["root_force_pct_bw_median"] < 0.1
    path, out = tmp_path / "tilted.npz", tmp_path / "labels.npz"
    write_npz(path, motion)
    assert main(["solve", str(path), "-o", str(out)]) == 0
    printed = capsys.readouterr().out
    assert f"left foot    scene moved out to it (floating or pitched while planted) in 100 % " \
           f"of frames, at most {1000 * left.max():.1f} mm" in printed  # fmt: skip
    assert "right foot   scene moved out" in printed  # its balls and toe, 1.4 mm
    off = Config(contact_law=Law(rest_calibration_m=0.0), solver=CFG.solver)
    uncalibrated = label_sequence(seq, off)
    np.testing.assert_array_equal(uncalibrated.arrays["scene_offset_m"], 0.0)
    assert np.abs(uncalibrated.arrays["lambda_s"][:, sole["left"]]).max() < 1e-3 * weight
    assert uncalibrated.quality["root_torque_Nm_median"] > 10.0


def test_ground_offset_only_from_planted_points_within_the_limit():
    from forcelabel.contact_geometry import ground_offset_within, planted_ground_height_m

    def planted_ground_offset_m(points, velocity, ground_z, limit):
        return ground_offset_within(planted_ground_height_m(points, velocity, ground_z), limit)

    T, C = 10, 3
    points = np.zeros((T, C, 3))
    points[..., 2] = [0.004, 0.30, 0.90]  # a sole 4 mm up, a knee, a hand
    still = np.zeros((T, C, 3))
    assert planted_ground_offset_m(points, still, 0.0, 0.02) == pytest.approx(0.004)
    moving = still.copy()
    moving[:, 0, 0] = 0.5  # the sole slides: the lowest slow point is the knee, 0.3 m up
    assert planted_ground_offset_m(points, moving, 0.0, 0.02) == 0.0  # beyond the limit
    assert planted_ground_offset_m(points, moving + 1.0, 0.0, 0.02) == 0.0  # nothing slow
    assert planted_ground_offset_m(points, still, 0.01, 0.02) == pytest.approx(-0.006)


def test_hand_squeeze_sums_the_pushes_and_scales_the_limit_with_the_object():
    """Issue #8's squeeze limit by hand: pushes of 10 and 5 N and a 3 N pull (counted as 0)
    make 15 N; a 2 kg object at rest under 9.81 m/s² allows 3 · 2 · 9.81 + 20 = 78.86 N,
    accelerating at 5 m/s² 3 · 2 · 14.81 + 20 = 108.86 N."""
    from forcelabel.labeling import hand_squeeze

    normal = np.array([[10.0, 5.0, -3.0], [0.0, 0.0, 0.0]])
    acc = np.array([[0.0, 0.0, 0.0], [3.0, 0.0, 4.0]])
    squeeze, limit = hand_squeeze(normal, 2.0, acc, 9.81)
    np.testing.assert_allclose(squeeze, [15.0, 0.0], rtol=0, atol=1e-12)
    np.testing.assert_allclose(limit, [78.86, 108.86], rtol=0, atol=1e-9)
