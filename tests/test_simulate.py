"""MuJoCo ground truth (``pipelines/simulate.py``): the recorded forces move the bodies.

Scenarios (a) squat and sway and (c) box lift run at reduced length (2 s each); the newer
scenarios f–j (arm swing, palm-held box with an off-centre COM, tall box push, seated lean with
a mesh or a voxel seat) run once each at a short length. The checks:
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
    } | {k for k in sim.TRUTH_KEYS if k.startswith("seat_")}  # fmt: skip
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


# --------------------------------------------------------------------------------------------
# Scenarios f (arm swing), g (palm-held box, off-centre COM), h (tall heavy box push), i / j
# (sitting on a seat): each run once, lazily, at a short length
# --------------------------------------------------------------------------------------------

KINEMATIC_TOL_FAST_ROTATION_FRAC_BW = 2e-3
"""Scenario f: the 30 fps law with fast arm rotations. Measured max ≈ 9e-4 (2 s) and 8e-4
(5 s): ball joints are integrated on SO(3), not linearly, so the triangle window is the exact
kernel of the second difference only up to O(ω·dt) ≈ 1 % of the arms' acceleration forces."""


class _Runs(dict):
    def __init__(self, out):
        super().__init__()
        self.out = out

    def __missing__(self, key):
        name, duration_s = key
        self[key] = sim.simulate(name, duration_s, self.out)
        return self[key]


@pytest.fixture(scope="module")
def more_runs(tmp_path_factory):
    return _Runs(tmp_path_factory.mktemp("simulate_more"))


def _assert_newton_and_upright(res, kinematic_tol=KINEMATIC_TOL_FRAC_BW):
    truth = res["truth"]
    check = sim.newton_check(truth)
    assert check["human_max_frac_bw"] < NEWTON_TOL_FRAC_BW
    if "obj_mass" in truth:
        assert check["box_max_frac_weight"] < NEWTON_TOL_FRAC_BW
        assert check["third_law_max_N"] < 1e-9
    k = res["checks"]["kinematic"]
    assert k["human_max_frac_bw"] < kinematic_tol
    if "obj_mass" in truth:
        assert k["box_max_frac_weight"] < KINEMATIC_TOL_FRAC_BW
    # the body does not fall
    z = res["seq"]["root_pos"][:, 2]
    assert np.abs(z - truth["pelvis_height_ref"]).max() < PELVIS_TOL_M
    assert res["stats"]["max_pelvis_height_error_m"] < PELVIS_TOL_M
    assert truth["foot_contact"].all()


def test_arm_swing_f(more_runs):
    res = more_runs["f", 2.0]
    _assert_newton_and_upright(res, KINEMATIC_TOL_FAST_ROTATION_FRAC_BW)
    truth = res["truth"]
    W = float(truth["body_mass"]) * 9.81
    # the arms swing hard: the vertical ground force swings by more than ±5 % BW
    fz = truth["ground_force"][:, 2]
    assert fz.max() - W > 0.05 * W and W - fz.min() > 0.05 * W
    # the shoulders reach close to ±60° fore-aft (about rest x, ahead of the arms-down turn)
    from scipy.spatial.transform import Rotation

    pose = res["seq"]["pose_body"].reshape(-1, 23, 3)
    down = Rotation.from_rotvec([0.0, 0.0, sim.ARM_DOWN_RAD])
    swing = np.degrees((Rotation.from_rotvec(pose[:, 15]) * down).as_rotvec()[:, 0])
    assert swing.max() > 50.0 and swing.min() < -50.0


def test_palm_held_box_g(more_runs):
    res = more_runs["g", 2.0]
    _assert_newton_and_upright(res)
    truth, seq_arrays = res["truth"], res["seq"]
    Wb = float(truth["obj_mass"]) * 9.81
    assert abs(truth["object_force"][:, 2].mean() + Wb) < 0.1 * Wb
    # the COM is 6 cm off the box frame's origin; the inertia is the box's, about that COM
    box = sim.BOX_G
    assert np.linalg.norm(seq_arrays["obj_com"]) == pytest.approx(0.06, abs=1e-12)
    np.testing.assert_array_equal(seq_arrays["obj_com"], box.com_m)
    np.testing.assert_array_equal(seq_arrays["obj_inertia"], box.inertia_kgm2)
    seq = read_sequence(res["paths"]["seq"])
    np.testing.assert_array_equal(seq.obj.com_m, box.com_m)
    # explicit hand candidates: 4 per palm, coplanar, on the box's side faces in frame 0
    import pinocchio as pin

    from forcelabel.body import build_body
    from forcelabel.kinematics import body_configurations

    joints = seq_arrays["hand_contact_joint"]
    assert joints.tolist() == [20] * 4 + [21] * 4
    body = build_body(seq)
    pts = body.hand_points
    assert len(pts) == 8
    data = body.model.createData()
    pin.forwardKinematics(body.model, data, body_configurations(seq)[0])
    R, p = seq_arrays["obj_rot"][0], seq_arrays["obj_trans"][0]
    hx, hy, hz = box.half_size_m
    for i in range(8):
        M = data.oMi[int(pts.joint[i]) + 1]
        u = R.T @ (M.translation + M.rotation @ pts.offset_m[i] - p)  # box frame
        face = hx if pts.joint[i] == 20 else -hx  # left palm on the +x face
        assert abs(u[0] - face) < 0.002
        assert abs(u[1]) < hy and abs(u[2]) < hz


def test_weighted_box_inertia_is_the_parallel_axis_sum():
    box = sim.BOX_G
    m_w, w = box.weight_kg, np.asarray(box.weight_pos_m)
    c = box.com_m
    np.testing.assert_allclose(c, m_w * w / box.mass_kg)
    uniform = sim.BoxSpec(box.half_size_m, box.mass_kg - m_w)
    # inertia about the box centre, two ways
    about_centre = box.inertia_kgm2 + box.mass_kg * (c @ c * np.eye(3) - np.outer(c, c))
    expected = uniform.inertia_kgm2 + m_w * (w @ w * np.eye(3) - np.outer(w, w))
    np.testing.assert_allclose(about_centre, expected, atol=1e-12)
    # the MuJoCo body carries it
    sm = sim.build_sim_model(sim.nominal_body(), box)
    np.testing.assert_allclose(sm.model.body_ipos[sm.box_body], c, atol=1e-12)
    np.testing.assert_allclose(sm.model.body_inertia[sm.box_body], np.diag(box.inertia_kgm2))


@pytest.mark.slow
def test_tall_box_push_h(more_runs):
    res = more_runs["h", sim.MIN_DURATION_S["h"]]
    _assert_newton_and_upright(res)
    truth, seq_arrays = res["truth"], res["seq"]
    box = sim.BOX_H
    # it slides forward (−y) and does not tip
    y = seq_arrays["obj_trans"][:, 1]
    assert y[0] - y[-1] > 0.12
    tilt = np.degrees(np.arccos(np.clip(seq_arrays["obj_rot"][:, 2, 2], -1.0, 1.0)))
    assert tilt.max() < 0.5
    # the floor carries the box; kinetic friction μ N opposes the slides
    N = box.mass_kg * 9.81
    assert np.abs(truth["box_floor_force"][:, 2] - N).max() < 0.05 * N
    assert truth["box_floor_force"][:, 1].max() == pytest.approx(box.floor_friction * N, rel=0.05)


def test_seated_i(more_runs):
    res = more_runs["i", 2.0]
    _assert_newton_and_upright(res)
    truth, seq_arrays = res["truth"], res["seq"]
    W = float(truth["body_mass"]) * 9.81
    # the seat carries most of the weight, the feet the rest; every seat sphere touches
    seat_z = truth["seat_force"][:, 2]
    assert np.all(seat_z > 0.7 * W)
    assert np.all(truth["ground_force"][:, 2] > 0.05 * W)
    assert abs((seat_z + truth["ground_force"][:, 2]).mean() - W) < 0.02 * W
    assert truth["seat_contact"].all()
    assert np.all(truth["seat_force_parts"][:, :, 2] > 0.0)
    np.testing.assert_allclose(truth["seat_force_parts"].sum(axis=1), truth["seat_force"])
    # ground_force is the feet only
    np.testing.assert_allclose(truth["ground_force_feet"].sum(axis=1), truth["ground_force"])
    # the leaning trunk moves load between the seat and the feet
    assert np.ptp(truth["ground_force"][:, 2]) > 0.03 * W
    # the seat mesh is in the file, its top under the buttock candidates
    seq = read_sequence(res["paths"]["seq"])
    top = seq_arrays["scene_verts"][:, 2].max()
    assert top == pytest.approx(sim.seat_spec(sim.build_sim_model(sim.nominal_body())).top_z_m)
    assert seq.scene is not None and seq.scene.verts_m is not None
    import pinocchio as pin

    from forcelabel.body import build_body
    from forcelabel.kinematics import body_configurations

    body = build_body(seq)
    data = body.model.createData()
    pts = body.scene_points
    pin.forwardKinematics(body.model, data, body_configurations(seq)[0])
    for name in sim.SEAT_PARTS:
        i = pts.names.index(name)
        M = data.oMi[int(pts.joint[i]) + 1]
        assert (M.translation + M.rotation @ pts.offset_m[i])[2] == pytest.approx(top, abs=2e-3)
        if "buttock" in name:  # the buttocks themselves rest on the seat (0.1 mm or so)
            z = (M.translation + M.rotation @ pts.offset_m[i])[2]
            assert z == pytest.approx(top, abs=5e-4)


@pytest.mark.slow
def test_a_sitter_with_relaxed_legs_does_not_brace(more_runs):
    """``reg_leg_torque`` (another simulated person, docs/decisions.md#seated-split): pulling
    the leg torques to zero removes the nominal sitter's brace (seat pushing the body one way,
    floor the feet the other). 2 s measured: seat horizontal RMS 3.68 → 1.11 % BW, leg-torque
    RMS 6.0 → 2.7 N·m; the feet still carry load and the lean still moves it."""
    nominal = more_runs["i", 2.0]["truth"]
    relaxed = sim.simulate("i", 2.0, gains=sim.parse_gains(["reg_leg_torque=1e-4"]))
    _assert_newton_and_upright(relaxed)
    legs = [j - 1 for j in sim.LEG_JOINTS]

    def seat_shear_and_leg_torque(truth):
        shear = np.sqrt(np.mean(np.sum(truth["seat_force"][:, :2] ** 2, axis=1)))  # N
        tau = truth["joint_torque"].reshape(len(truth["time_s"]), -1, 3)  # (T, 23, 3) N·m
        return shear, np.sqrt(np.mean(np.sum(tau[:, legs] ** 2, axis=2)))

    shear_n, legs_n = seat_shear_and_leg_torque(nominal)
    shear_r, legs_r = seat_shear_and_leg_torque(relaxed["truth"])
    assert shear_r < 0.5 * shear_n
    assert legs_r < 0.6 * legs_n
    W = float(nominal["body_mass"]) * 9.81
    ground_z = relaxed["truth"]["ground_force"][:, 2]
    assert np.all(ground_z > 0.05 * W) and np.ptp(ground_z) > 0.03 * W


def test_gains_settings_are_parsed_and_unknown_ones_named():
    assert sim.parse_gains(["reg_leg_torque=1e-4"]).reg_leg_torque == 1e-4
    assert sim.parse_gains([]) == sim.Gains()
    with pytest.raises(ValueError, match="reg_leg_torqe"):
        sim.parse_gains(["reg_leg_torqe=1e-4"])
    with pytest.raises(ValueError, match="not a number"):
        sim.parse_gains(["reg_leg_torque=much"])


def test_another_person_has_its_mass_stature_and_segment_tables():
    """A 58 kg woman at 0.93 × the nominal skeleton: the total mass is hers, every bone is
    0.93 × as long, the mass is shared by de Leva's female table (not the male one's shares),
    and the folder suffix names what differs from the default person."""
    person = sim.parse_person(["mass_kg=58", "scale=0.93", "gender=female"])
    assert person == sim.Person(58.0, 0.93, "female")
    body, nominal = sim.nominal_body(person), sim.nominal_body()
    assert body.total_mass_kg == pytest.approx(58.0)
    np.testing.assert_allclose(body.rest_offsets_m, 0.93 * nominal.rest_offsets_m, rtol=1e-12)
    share = body.segments.mass_kg / 58.0
    assert not np.allclose(share, nominal.segments.mass_kg / 75.0, atol=1e-3)
    assert person.suffix() == "_58kg_x0.93_female" and sim.Person().suffix() == ""
    for bad, what in (("mass=58", "NAME=VALUE"), ("scale=-1", "> 0"), ("gender=x", "gender"),
                      ("mass_kg=heavy", "not a number")):  # fmt: skip
        with pytest.raises(ValueError, match=what):
            sim.parse_person([bad])


@pytest.mark.slow
def test_seated_voxels_j_is_i_with_an_occupancy_grid(more_runs):
    i, j = more_runs["i", 2.0], more_runs["j", 2.0]
    for key in i["truth"]:
        if key not in ("scenario", "description"):
            np.testing.assert_array_equal(i["truth"][key], j["truth"][key])
    s = j["seq"]
    assert "scene_verts" not in s and s["scene_occupancy"].all()
    top = s["scene_origin"][2] + s["scene_occupancy"].shape[2] * float(s["scene_voxel_size"])
    assert top == pytest.approx(i["seq"]["scene_verts"][:, 2].max(), abs=1e-9)
    seq = read_sequence(j["paths"]["seq"])
    assert seq.scene.occupancy is not None
