"""MuJoCo ground truth (``pipelines/simulate.py``): the recorded forces move the bodies.

Scenarios (a) squat and sway and (c) box lift run at reduced length (2 s each). The checks:
Newton's law of the whole body and of the box against the recorded truth, with accelerations
from MuJoCo's own ``cacc`` (to machine precision, far inside the 1 % of body weight asked for)
and from the written 30 fps poses through forcelabel's own body; the written ``seq.npz`` reads
back and describes the simulated body exactly; feet stay flat on the floor in (a); the body
does not fall.
"""

from __future__ import annotations

import numpy as np
import pytest

mujoco = pytest.importorskip("mujoco")

from forcelabel.sequence import read_sequence  # noqa: E402
from pipelines import simulate as sim  # noqa: E402

DURATION_S = 2.0
NEWTON_TOL_FRAC_BW = 1e-2
"""The issue's bound: recorded forces explain m (a_com − g) to 1 % of body weight. Measured:
≈ 1e-15 (an identity of MuJoCo's dynamics once every constraint row is accounted for)."""
KINEMATIC_TOL_FRAC_BW = 1e-3
"""Same law with the COM from 30 fps poses (central differences). Measured ≈ 1e-5: the
triangle window is the kernel of a central second difference under semi-implicit Euler."""
PELVIS_TOL_M = 0.02
"""The pelvis stays within 2 cm of the reference height (measured < 0.5 mm)."""


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    out = tmp_path_factory.mktemp("simulate")
    return {name: sim.simulate(name, DURATION_S, out) for name in ("a", "c")}


@pytest.mark.parametrize("name", ["a", "c"])
def test_newton_whole_body_matches_truth(runs, name):
    truth = runs[name]["truth"]
    check = sim.newton_check(truth)
    assert check["human_max_frac_bw"] < NEWTON_TOL_FRAC_BW
    # the same from the file on disk
    on_disk = dict(np.load(runs[name]["paths"]["truth"]))
    assert sim.newton_check(on_disk)["human_max_frac_bw"] < NEWTON_TOL_FRAC_BW
    # the ground carries the body (and the box) on average
    W = float(truth["body_mass"]) * 9.81
    load = W + (float(truth["obj_mass"]) * 9.81 if "obj_mass" in truth else 0.0)
    assert abs(truth["ground_force"][:, 2].mean() - load) < 0.02 * W


def test_newton_box_and_third_law(runs):
    truth = runs["c"]["truth"]
    check = sim.newton_check(truth)
    assert check["box_max_frac_weight"] < NEWTON_TOL_FRAC_BW
    assert check["third_law_max_N"] < 1e-9
    # held by the hands alone: the object pulls the human down by about its weight
    Wb = float(truth["obj_mass"]) * 9.81
    assert np.all(truth["box_floor_force"] == 0.0)
    assert abs(truth["object_force"][:, 2].mean() + Wb) < 0.1 * Wb


@pytest.mark.parametrize("name", ["a", "c"])
def test_newton_from_30fps_poses(runs, name):
    k = runs[name]["checks"]["kinematic"]
    assert k["human_max_frac_bw"] < KINEMATIC_TOL_FRAC_BW
    if name == "c":
        assert k["box_max_frac_weight"] < KINEMATIC_TOL_FRAC_BW


@pytest.mark.parametrize("name", ["a", "c"])
def test_seq_npz_reads_back_with_the_simulated_body(runs, name):
    res = runs[name]
    seq = read_sequence(res["paths"]["seq"])
    assert seq.num_frames == round(DURATION_S * sim.FPS_HZ) + 1
    assert seq.fps_hz == sim.FPS_HZ
    body = sim.nominal_body()
    np.testing.assert_array_equal(seq.segment_mass_kg, body.segments.mass_kg)
    np.testing.assert_array_equal(seq.segment_com_m, body.segments.com_m)
    np.testing.assert_array_equal(seq.segment_inertia_kgm2, body.segments.inertia_kgm2)
    np.testing.assert_array_equal(seq.rest_offsets_m, body.rest_offsets_m)
    if name == "c":
        obj = seq.obj
        assert obj is not None and obj.mass_kg == sim.BOX_C.mass_kg
        np.testing.assert_allclose(obj.com_m, 0.0)
        assert obj.faces.shape == (12, 3)


def test_feet_stay_flat_on_the_floor_in_a(runs):
    truth = runs["a"]["truth"]
    assert truth["foot_contact"].all()
    assert truth["foot_contact_instant"].all()
    assert np.all(truth["ground_force_feet"][:, :, 2] > 0.2 * 9.81 * float(truth["body_mass"]))
    # the sole candidate points of the labeller's own body sit on the floor
    import pinocchio as pin

    from forcelabel.body import build_body
    from forcelabel.kinematics import body_configurations

    seq = read_sequence(runs["a"]["paths"]["seq"])
    body = build_body(seq)
    data = body.model.createData()
    pts = body.scene_points
    sole = [i for i, n in enumerate(pts.names) if "heel" in n or "ball" in n]
    for q in body_configurations(seq)[::10]:
        pin.forwardKinematics(body.model, data, q)
        for i in sole:
            M = data.oMi[int(pts.joint[i]) + 1]
            z = (M.translation + M.rotation @ pts.offset_m[i])[2]
            assert -0.003 < z < 0.002


@pytest.mark.parametrize("name", ["a", "c"])
def test_body_does_not_fall(runs, name):
    res = runs[name]
    z = res["seq"]["root_pos"][:, 2]
    z_ref = res["truth"]["pelvis_height_ref"]
    assert np.abs(z - z_ref).max() < PELVIS_TOL_M
    assert res["stats"]["max_pelvis_height_error_m"] < PELVIS_TOL_M


def test_root_is_unactuated_and_joint_torques_are_the_motors():
    sm = sim.build_sim_model(sim.nominal_body(), sim.BOX_C)
    m = sm.model
    assert m.nu == 69
    free = {m.joint("pelvis").id, m.joint("box").id}
    assert not free & set(m.actuator_trnid[:, 0].tolist())
    # motor k drives dof joint_dofs[k] with unit gear
    d = mujoco.MjData(m)
    d.ctrl[:] = np.arange(1, 70)
    mujoco.mj_forward(m, d)
    np.testing.assert_array_equal(d.qfrc_actuator[sm.joint_dofs], np.arange(1, 70))
    assert np.all(d.qfrc_actuator[0:6] == 0.0)
    # the inertials are exactly the body's; the added geoms carry no mass
    body = sm.body
    ids = sm.body_ids
    np.testing.assert_allclose(m.body_mass[ids], body.segments.mass_kg, rtol=1e-12)


def test_foot_boxes_hold_the_sole_candidates_on_their_bottom_faces():
    body = sim.nominal_body()
    feet = sim.foot_boxes(body)
    pts = body.scene_points
    for i, name in enumerate(pts.names):
        side, part = name.split("_")[0], name.split("_")[1]
        if part not in ("heel", "ball", "toe"):
            continue
        fb = feet[f"{side}_{part}"]
        assert fb.segment == pts.joint[i]
        u = fb.rot.T @ (pts.offset_m[i] - fb.pos_m)  # box coordinates
        assert u[1] == pytest.approx(-fb.half_size_m[1], abs=1e-12)  # on the bottom plane
        assert np.all(np.abs(u[[0, 2]]) <= fb.half_size_m[[0, 2]] + 1e-12)  # inside the face
        if part != "toe":  # heel and ball points are bottom corners of their strips
            np.testing.assert_allclose(np.abs(u[[0, 2]]), fb.half_size_m[[0, 2]], atol=1e-12)
    # the sole frame lies in the same plane, inside the candidates' quadrilateral
    for side, (p, R) in sim.sole_frames(body).items():
        for part in ("heel", "ball"):
            offset = R.T @ (p - feet[f"{side}_{part}"].sole_m)
            assert offset[1] == pytest.approx(0.0, abs=1e-12)


def test_classical_com_acceleration_matches_mujoco():
    sm = sim.build_sim_model(sim.nominal_body())
    m = sm.model
    d = mujoco.MjData(m)
    rng = np.random.default_rng(0)
    d.qpos[:] = sim.rest_posture(sm)
    d.qpos[2] = 2.0  # in the air: no contact
    d.qvel[:] = rng.normal(0.0, 1.0, m.nv)
    d.ctrl[:] = rng.normal(0.0, 5.0, m.nu)
    mujoco.mj_forward(m, d)
    mujoco.mj_rnePostConstraint(m, d)
    ours = sim.classical_com_acceleration(m, d, sm.body_ids)
    res = np.zeros(6)
    for k, b in enumerate(sm.body_ids):
        mujoco.mj_objectAcceleration(m, d, mujoco.mjtObj.mjOBJ_BODY, int(b), res, 0)
        np.testing.assert_allclose(ours[k], res[3:6] + m.opt.gravity, atol=1e-9)
    # free fall with internal torques only: the COM accelerates with g
    a_com = m.body_mass[sm.body_ids] @ ours / m.body_mass[sm.body_ids].sum()
    np.testing.assert_allclose(a_com, m.opt.gravity, atol=1e-9)


def test_triangle_window_is_the_second_difference_kernel():
    w = sim._triangle_weights()
    assert w.sum() == pytest.approx(1.0)
    # x_{n+1} = x_n + dt v_{n+1}, v_{n+1} = v_n + dt a_n  ⇒  Δ²x / h² = Σ w a
    rng = np.random.default_rng(1)
    K = sim.STEPS_PER_FRAME
    a = rng.normal(size=4 * K)
    dt = sim.PHYSICS_DT_S
    x = np.zeros(4 * K + 1)
    v = 0.0
    for n in range(4 * K):
        v += dt * a[n]
        x[n + 1] = x[n] + dt * v
    n0 = 2 * K
    d2 = (x[n0 + K] - 2 * x[n0] + x[n0 - K]) / (K * dt) ** 2
    assert d2 == pytest.approx(w @ a[n0 - K + 1 : n0 + K], rel=1e-10)


def test_rejects_unknown_scenario_and_too_short_plans():
    sm = sim.build_sim_model(sim.nominal_body())
    with pytest.raises(ValueError, match="unknown scenario"):
        sim.scenario(sm, "z")
    with pytest.raises(ValueError, match="too fast"):
        sim.scenario(sm, "b", 1.0)


def test_cli_writes_both_files(tmp_path, capsys):
    assert sim.main(["a", "--out", str(tmp_path), "--duration", "2"]) == 0
    folder = tmp_path / "a_squat_sway"
    seq = read_sequence(folder / "seq.npz")
    assert seq.num_frames == 61
    truth = np.load(folder / "truth.npz")
    assert set(sim.TRUTH_KEYS) - {"object_force_hands"} <= set(truth.files) | {
        "box_hand_force", "box_floor_force", "box_floor_moment", "box_acc"
    }  # fmt: skip
    assert truth["joint_torque"].shape == (61, 69)
    assert "squat_sway" in capsys.readouterr().out


def test_box_mesh_is_a_closed_outward_solid_with_the_stated_inertia():
    trimesh = pytest.importorskip("trimesh")
    for box in (sim.BOX_C, sim.BOX_D):
        verts, faces = box.mesh()
        mesh = trimesh.Trimesh(verts, faces, process=False)
        assert mesh.is_watertight and mesh.is_winding_consistent
        assert mesh.volume == pytest.approx(np.prod(2 * np.asarray(box.half_size_m)))
        np.testing.assert_allclose(mesh.center_mass, 0.0, atol=1e-12)
        inertia = mesh.moment_inertia * box.mass_kg / mesh.volume  # trimesh: unit density
        np.testing.assert_allclose(inertia, box.inertia_kgm2, atol=1e-12)
