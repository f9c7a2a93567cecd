"""The capture-like perturbations of the validation set (:mod:`pipelines.perturb`, issue #8)."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest
from scipy.spatial.transform import Rotation

from forcelabel.body import build_body, pin_joint_id
from forcelabel.kinematics import body_configurations
from forcelabel.sequence import validate_sequence
from pipelines import perturb as P
from pipelines.synthetic import random_smooth_motion
from tests.helpers import box_mesh, segment_arrays

HALF_M = 0.1


def world_joints_and_points(arrays: dict) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Joint positions (T, 24, 3), scene-candidate positions (T, Cs, 3) and the whole-body COM
    (T, 3), m, world, by the labeller's own body and Pinocchio forward kinematics."""
    seq = validate_sequence(arrays, "test")
    body = build_body(seq)
    q = body_configurations(seq)
    data = body.model.createData()
    pts = body.scene_points
    joints, points, com = [], [], []
    for qt in q:
        pin.forwardKinematics(body.model, data, qt)
        joints.append([data.oMi[pin_joint_id(j)].translation.copy() for j in range(24)])
        points.append(
            [
                data.oMi[pin_joint_id(int(j))].act(np.asarray(o, float))
                for j, o in zip(pts.joint, pts.offset_m)
            ]
        )
        com.append(pin.centerOfMass(body.model, data, qt).copy())
    return np.array(joints), np.array(points), np.array(com)


def with_box_at_left_palm(num_frames: int = 20) -> dict:
    """Random motion with a cube (half-size 0.1 m, axis-aligned) whose −x face centre is the
    left palm candidate point in every frame."""
    arrays = random_smooth_motion(num_frames, seed=3)
    verts, faces = box_mesh(HALF_M)
    arrays.update(
        obj_verts=verts,
        obj_faces=faces,
        obj_rot=np.tile(np.eye(3), (num_frames, 1, 1)),
        obj_trans=np.zeros((num_frames, 3)),
        obj_mass=np.array(2.0),
    )
    palm = P.palm_points_object_frame(arrays)[0]  # object at the origin: palm in world
    arrays["obj_trans"] = palm + np.array([HALF_M, 0.0, 0.0])
    return arrays


def test_zup_frame_keeps_the_world_motion():
    arrays = random_smooth_motion(15, seed=1)
    arrays.update(segment_arrays(seed=2))
    out = P.zup_frame(arrays)
    # the rest pose's up axis is now z: the spine points along +z, the left hip along +y
    assert out["rest_offsets"][3][2] > 0.09 and out["rest_offsets"][1][1] > 0.06
    for key in ("segment_com", "segment_inertia", "scene_contact_offset", "hand_contact_offset"):
        assert key in out
    j0, p0, c0 = world_joints_and_points(arrays)
    j1, p1, c1 = world_joints_and_points(out)
    np.testing.assert_allclose(j1, j0, rtol=0, atol=1e-9)
    np.testing.assert_allclose(p1, p0, rtol=0, atol=1e-9)
    np.testing.assert_allclose(c1, c0, rtol=0, atol=1e-9)
    assert arrays["rest_offsets"] is not out["rest_offsets"]  # the input is untouched
    np.testing.assert_array_equal(arrays["root_pos"], out["root_pos"])


def test_lift_moves_every_joint_by_8_mm():
    arrays = with_box_at_left_palm(10)
    out = P.lift8(arrays)
    j0, _, _ = world_joints_and_points(arrays)
    j1, _, _ = world_joints_and_points(out)
    np.testing.assert_allclose(j1 - j0, np.broadcast_to([0, 0, 0.008], j0.shape), atol=1e-12)
    np.testing.assert_allclose(out["obj_trans"] - arrays["obj_trans"], [[0, 0, 0.008]] * 10)
    assert "ground_z" not in out
    np.testing.assert_allclose(
        P.lower15(arrays)["root_pos"] - arrays["root_pos"], [[0, 0, -0.015]] * 10, atol=1e-15
    )


def test_slide_moves_the_whole_capture_back_and_forth_over_the_scene():
    """``slide2``: every joint and the object move by the same horizontal offset, at most
    2 cm along each axis, skating at no more than 2π · 2 cm / 4 s per axis."""
    arrays = with_box_at_left_palm(121)  # 4 s at 30 fps
    out = P.perturb("slide2", arrays)
    j0, _, _ = world_joints_and_points(arrays)
    j1, _, _ = world_joints_and_points(out)
    offset = out["obj_trans"] - arrays["obj_trans"]
    np.testing.assert_allclose(j1 - j0, np.broadcast_to(offset[:, None], j0.shape), atol=1e-12)
    assert np.all(offset[:, 2] == 0) and np.abs(offset[:, :2]).max() <= P.SLIDE_M + 1e-12
    assert np.abs(offset[:, 0]).max() > 0.95 * P.SLIDE_M  # a whole period: the full swing
    speed = np.abs(np.diff(offset[:, :2], axis=0)).max() * float(arrays["fps"])
    assert speed <= 2 * np.pi * P.SLIDE_M / P.SLIDE_PERIOD_S
    assert "slide2_jit" in P.NOISY and "slide2" not in P.NEEDS_OBJECT


@pytest.mark.parametrize("name, outward", [("hands_off12", -0.012), ("hands_in10", 0.010)])
def test_hands_perturbations_move_the_touched_face(name, outward):
    arrays = with_box_at_left_palm()
    out = P.PERTURBATIONS[name](arrays, np.random.default_rng(0))
    verts0, verts1 = arrays["obj_verts"], out["obj_verts"]
    touched = verts0[:, 0] < 0  # the −x face (box_mesh: vertex index 4 (x > 0) + ...)
    np.testing.assert_allclose(verts1[touched] - verts0[touched], [[-outward, 0, 0]] * 4)
    np.testing.assert_array_equal(verts1[~touched], verts0[~touched])
    # the palm is now |outward| off the surface (outside for hands_off, inside for hands_in)
    palm = P.palm_points_object_frame(out)[0]
    np.testing.assert_allclose(palm[:, 0] - verts1[touched][0, 0], outward, atol=1e-9)
    # the object's dynamics stay as given
    np.testing.assert_allclose(out["obj_com"], 0.0, atol=1e-12)
    mass_props = validate_sequence(out, "t").obj
    assert mass_props.mass_kg == 2.0 and mass_props.inertia_kgm2 is not None
    for key in ("obj_rot", "obj_trans", "root_pos", "pose_body"):
        np.testing.assert_array_equal(out[key], arrays[key])


def with_box_at_right_palm(num_frames: int = 20) -> dict:
    """:func:`with_box_at_left_palm`'s cube, its +x face centre at the right palm instead."""
    arrays = with_box_at_left_palm(num_frames)
    arrays["obj_trans"] = np.zeros((num_frames, 3))
    palm = P.palm_points_object_frame(arrays)[1]
    arrays["obj_trans"] = palm - np.array([HALF_M, 0.0, 0.0])
    return arrays


def test_each_palm_s_face_moves_by_its_own_amount():
    # hands_in10_off12: the left palm's face 10 mm into it, the right palm's 12 mm away
    perturb = P.VARIANTS["hands_in10_off12"]
    for arrays, palm, side, outward in (
        (with_box_at_left_palm(), 0, -1, 0.010), (with_box_at_right_palm(), 1, 1, -0.012)
    ):  # fmt: skip
        out = perturb(arrays, np.random.default_rng(0))
        verts0, verts1 = arrays["obj_verts"], out["obj_verts"]
        touched = side * verts0[:, 0] > 0
        np.testing.assert_allclose(verts1[touched] - verts0[touched], [[side * outward, 0, 0]] * 4)
        np.testing.assert_array_equal(verts1[~touched], verts0[~touched])
        inside = side * (verts1[touched][0, 0] - P.palm_points_object_frame(out)[palm][:, 0])
        np.testing.assert_allclose(inside, outward, atol=1e-9)  # > 0: the palm is inside


def test_slide_in_grasp_moves_the_object_along_the_grasped_face_s_normal():
    arrays = with_box_at_left_palm(num_frames=91)  # 3 s at 30 fps: one whole period
    out = P.slide_in_grasp(arrays)
    offset = out["obj_trans"] - arrays["obj_trans"]
    np.testing.assert_allclose(offset[:, 1:], 0.0, atol=1e-12)  # along the −x face's normal
    t = np.arange(91) / float(arrays["fps"])
    expected = -P.GRASP_SLIDE_M * np.sin(2 * np.pi * t / P.GRASP_SLIDE_PERIOD_S)
    np.testing.assert_allclose(offset[:, 0], expected, atol=1e-12)
    # the palm goes 8 mm into the box and 8 mm off it; the body and the mesh stay
    depth = P.palm_points_object_frame(out)[0][:, 0] + HALF_M
    assert depth.max() == pytest.approx(P.GRASP_SLIDE_M, abs=2e-4)
    assert depth.min() == pytest.approx(-P.GRASP_SLIDE_M, abs=2e-4)
    for key in ("obj_verts", "obj_rot", "root_pos", "pose_body"):
        np.testing.assert_array_equal(out[key], arrays[key])
    assert {"grasp_slide8", "grasp_slide8_jit", "hands_in10_off12"} <= P.NEEDS_OBJECT
    assert "grasp_slide8_jit" in P.NOISY and "grasp_slide8" not in P.NOISY


def test_default_body_removes_the_body_and_candidate_keys():
    arrays = random_smooth_motion(5)
    arrays.update(segment_arrays())
    arrays = P.zup_frame(arrays)  # writes explicit candidates too
    out = P.default_body(arrays)
    for key in (*P.BODY_KEYS, *P.CANDIDATE_KEYS):
        assert key in arrays and key not in out
    assert "body_mass" in out
    validate_sequence(out, "default_body")


def test_body_off_gives_another_body_of_the_same_mass():
    arrays = random_smooth_motion(5)
    arrays.update(segment_arrays())
    out = P.body_off(arrays, np.random.default_rng(3))
    np.testing.assert_allclose(out["segment_mass"].sum(), arrays["segment_mass"].sum(), rtol=1e-12)
    ratio = out["segment_mass"] / arrays["segment_mass"]
    assert 0.6 < ratio.min() < 0.97 and 1.03 < ratio.max() < 1.5  # ±20 %, renormalised
    moved = np.linalg.norm(out["segment_com"] - arrays["segment_com"], axis=1)
    assert 0.002 < np.median(moved) < 0.05  # N(0, 1 cm) per axis
    validate_sequence(out, "body_off")  # inertias still valid


def _rotation_noise(before: np.ndarray, after: np.ndarray) -> np.ndarray:
    """``log(R_beforeᵀ R_after)`` (..., 3) of rotation vectors."""
    r0 = Rotation.from_rotvec(before.reshape(-1, 3))
    r1 = Rotation.from_rotvec(after.reshape(-1, 3))
    return (r0.inv() * r1).as_rotvec()


@pytest.mark.parametrize("name, sigma", [("jitter_lo", P.JITTER_LO), ("jitter_hi", P.JITTER_HI)])
def test_jitter_has_the_stated_std(name, sigma):
    sigma_m, sigma_rad = sigma
    arrays = random_smooth_motion(300, seed=4)
    T = 300
    arrays.update(
        obj_verts=box_mesh()[0],
        obj_faces=box_mesh()[1],
        obj_rot=Rotation.from_rotvec(np.linspace(0, 1, T)[:, None] * [0.3, 0.2, 0.1]).as_matrix(),
        obj_trans=np.linspace(0, 1, T)[:, None] * [1.0, 0.5, 0.2],
        obj_mass=np.array(2.0),
    )
    out = P.perturb(name, arrays, seed=7)
    samples = {
        "root_pos": out["root_pos"] - arrays["root_pos"],  # 900 samples
        "obj_trans": out["obj_trans"] - arrays["obj_trans"],
        "root_orient": _rotation_noise(arrays["root_orient"], out["root_orient"]),
        "pose_body": _rotation_noise(arrays["pose_body"], out["pose_body"]),  # 20 700
        "obj_rot": (
            Rotation.from_matrix(arrays["obj_rot"]).inv() * Rotation.from_matrix(out["obj_rot"])
        ).as_rotvec(),
    }
    for key, x in samples.items():
        s = sigma_m if key in ("root_pos", "obj_trans") else sigma_rad
        x = x.ravel()
        # the sample std of N normal draws has a relative sd of 1/sqrt(2N) (2.4 % at N = 900):
        # 5 of those, and a mean within 5 standard errors of zero
        tol = 5.0 / np.sqrt(2 * x.size)
        assert abs(x.std() / s - 1.0) < tol, (key, x.std(), s)
        assert abs(x.mean()) < 5.0 * s / np.sqrt(x.size), key
    # seeded and deterministic; another seed, other noise
    again = P.perturb(name, arrays, seed=7)
    for key in ("root_pos", "root_orient", "pose_body", "obj_trans", "obj_rot"):
        np.testing.assert_array_equal(again[key], out[key])
    assert not np.array_equal(P.perturb(name, arrays, seed=8)["root_pos"], out["root_pos"])


def test_every_perturbation_returns_a_valid_new_dict():
    arrays = with_box_at_left_palm(12)
    keep = {k: np.copy(v) for k, v in arrays.items()}
    for name in (*P.PERTURBATIONS, *P.VARIANTS):
        out = P.perturb(name, arrays, seed=1)
        assert out is not arrays
        validate_sequence(out, name)
    for key, value in keep.items():
        np.testing.assert_array_equal(arrays[key], value)


def test_the_variants_are_the_table_s_defects_at_other_sizes_and_together():
    arrays = with_box_at_left_palm(12)
    lifted = P.perturb("lift12", arrays)
    np.testing.assert_allclose(lifted["root_pos"][:, 2] - arrays["root_pos"][:, 2], 0.012)
    both = P.perturb("lift8_jit", arrays, seed=3)
    rise = both["root_pos"][:, 2] - arrays["root_pos"][:, 2]
    assert abs(rise.mean() - P.LIFT_M) < 1e-3 and rise.std() > 1e-4  # lifted, then jittered
    assert {"hands_off18", "all_off", "all_in"} <= P.NEEDS_OBJECT
    assert "lift12" not in P.NEEDS_OBJECT and "lift12" not in P.NOISY
    assert {"jitter_mid", "lift8_jit", "all_off"} <= P.NOISY


def test_tilt_rotates_the_whole_capture_about_a_ground_point():
    """``tilt2``: every joint, candidate point and the object rotate rigidly by 2° about the
    world y axis through the pelvis's mean ground point (distances between them kept); the
    scene and gravity stay."""
    arrays = with_box_at_left_palm(10)
    out = P.tilt2(arrays)
    j0, p0, _ = world_joints_and_points(arrays)
    j1, p1, _ = world_joints_and_points(out)
    Q = Rotation.from_rotvec([0.0, P.TILT_RAD, 0.0])
    centre = np.r_[arrays["root_pos"][:, :2].mean(axis=0), 0.0]
    for before, after in ((j0, j1), (p0, p1)):
        expected = Q.apply((before - centre).reshape(-1, 3)).reshape(before.shape) + centre
        np.testing.assert_allclose(after, expected, atol=1e-9)
    np.testing.assert_allclose(out["obj_trans"], Q.apply(arrays["obj_trans"] - centre) + centre)
    np.testing.assert_allclose(out["obj_rot"], Q.as_matrix() @ arrays["obj_rot"], atol=1e-12)
    assert "ground_z" not in out and "gravity" not in out or np.array_equal(
        out.get("gravity"), arrays.get("gravity")
    )


def test_drift_is_correlated_noise_of_the_stated_rms():
    """``pose_drift``: the errors have the RMS of :data:`DRIFT` (exactly: rescaled per array)
    and wander: neighbouring frames' errors correlate (≈ exp(−1/(4 σ²)) for a Gaussian
    smoothing of std σ = 12 frames: 0.998), unlike :func:`jitter`'s."""
    arrays = random_smooth_motion(300, seed=4)
    arrays.update(obj_verts=box_mesh()[0], obj_faces=box_mesh()[1],
                  obj_rot=np.tile(np.eye(3), (300, 1, 1)), obj_trans=np.zeros((300, 3)),
                  obj_mass=np.array(2.0))  # fmt: skip
    out = P.perturb("pose_drift", arrays, seed=7)
    sigma_m, sigma_rad, _ = P.DRIFT
    errors = {
        "root_pos": (out["root_pos"] - arrays["root_pos"], sigma_m),
        "obj_trans": (out["obj_trans"] - arrays["obj_trans"], sigma_m),
        "pose_body": (_rotation_noise(arrays["pose_body"], out["pose_body"]).reshape(300, -1),
                      sigma_rad),
    }  # fmt: skip
    for key, (x, sigma) in errors.items():
        assert np.sqrt(np.mean(x**2)) == pytest.approx(sigma, rel=0.05), key
        lag1 = np.mean(x[1:] * x[:-1]) / np.mean(x**2)
        assert lag1 > 0.99, (key, lag1)
    jittered = P.perturb("jitter_lo", arrays, seed=7)["root_pos"] - arrays["root_pos"]
    assert abs(np.mean(jittered[1:] * jittered[:-1]) / np.mean(jittered**2)) < 0.2
    np.testing.assert_array_equal(P.perturb("pose_drift", arrays, seed=7)["root_pos"],
                                  out["root_pos"])  # fmt: skip


def test_raise_seat_moves_only_the_scene_mesh_or_grid():
    """``seat_sink40``: the scene mesh or voxel grid 40 mm up, the capture and the ground plane
    where they were (the seated person 40 mm into the seat); without a scene, no change."""
    arrays = with_box_at_left_palm(12)
    verts = np.array([[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 0.4]])
    meshed = dict(arrays, scene_verts=verts, scene_faces=np.array([[0, 1, 2], [0, 1, 3]]))
    gridded = dict(arrays, scene_occupancy=np.ones((2, 2, 2), bool),
                   scene_origin=np.array([0.0, 0.0, 0.1]), scene_voxel_size=np.array(0.2))
    for seq, key in ((meshed, "scene_verts"), (gridded, "scene_origin")):
        out = P.perturb("seat_sink40", seq)
        moved = np.asarray(out[key]) - np.asarray(seq[key])
        np.testing.assert_allclose(moved[..., 2], P.SEAT_SINK_M)
        np.testing.assert_allclose(moved[..., :2], 0.0)
        np.testing.assert_array_equal(out["root_pos"], seq["root_pos"])
    plain = P.perturb("seat_sink40", arrays)
    for key, value in arrays.items():
        np.testing.assert_array_equal(plain[key], value)
    assert "seat_sink40" in P.NEEDS_SCENE and "lower40" not in P.NEEDS_SCENE
