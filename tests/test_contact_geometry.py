"""The law's inputs assembled from body points and surfaces, on a standing body."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.optimize import nnls

from forcelabel.body import build_body
from forcelabel.contact_geometry import (
    ContactInputs,
    grasp_gap_m,
    scene_contact_inputs,
    sliding_push_N,
    surface_moved_out,
)
from forcelabel.contact_law import ContactLawConfig
from forcelabel.contact_points import point_part
from forcelabel.dynamics import ROOT_FORCE, ROOT_TORQUE, body_dynamics
from forcelabel.geometry.ground import GroundPlane
from forcelabel.kinematics import body_trajectory
from forcelabel.sequence import validate_sequence
from pipelines.synthetic import standing_motion

G = 9.81


def standing_on_ground(num_frames=15):
    """The nominal body standing still, its lowest sole candidates touching z = 0."""
    seq = validate_sequence(standing_motion(num_frames), "standing")
    body = build_body(seq)
    return seq, body, body_dynamics(body, body_trajectory(seq, body.model))


def test_standing_inputs_are_still_and_on_the_ground():
    seq, body, dyn = standing_on_ground()
    inputs = scene_contact_inputs(body, dyn, GroundPlane(0.0))
    sole = np.array([point_part(n) == "foot" for n in inputs.names])
    assert np.abs(inputs.signed_distance_m[:, sole]).max() < 0.01
    assert inputs.signed_distance_m[:, ~sole].min() > 0.15
    np.testing.assert_allclose(inputs.normal, np.broadcast_to([0, 0, 1.0], inputs.normal.shape))
    assert np.abs(inputs.v_rel_mps).max() < 1e-10
    # the static-friction source is the body's a_com − g: still, it is −g (no tangential part)
    np.testing.assert_allclose(
        inputs.friction_source,
        np.broadcast_to([0, 0, G], inputs.friction_source.shape),
        atol=1e-9,
    )
    np.testing.assert_allclose(inputs.p_rel_m[..., 2], inputs.signed_distance_m, atol=1e-15)


def test_standing_weight_is_carried_by_sole_springs():
    """With stiffnesses κ ≥ 0 (δ = ρ = μ = 0) chosen by non-negative least squares, the six
    root equations hold: the ground forces sum to m g and their moment balances the COM's."""
    seq, body, dyn = standing_on_ground()
    cfg = ContactLawConfig()
    inputs = scene_contact_inputs(body, dyn, GroundPlane(0.0))
    C = len(inputs.names)
    t = 0
    # Force of point c per unit κ: the law is linear in κ when δ = ρ = μ = 0.
    unit = np.zeros((C, C, 4))
    unit[np.arange(C), np.arange(C), 0] = 1.0
    f_unit, _ = unit_forces(inputs, cfg, unit, t)
    root = slice(ROOT_TORQUE.start, ROOT_FORCE.stop)
    A = np.einsum("cik,cmi->km", inputs.jacobian[t][:, :, root], f_unit)  # (6, C)
    kappa, residual = nnls(A, dyn.tau_id[t, root])
    weight = body.total_mass_kg * G
    assert residual < 1e-6 * weight
    coeff = np.zeros((1, C, 4))
    coeff[0, :, 0] = kappa
    f, f_n = inputs.forces(cfg, np.broadcast_to(coeff, (seq.num_frames, C, 4)))
    assert f[t, :, 2].sum() == pytest.approx(weight, rel=1e-6)
    assert np.all(f_n[t] >= 0)
    # Same through the label layout: Jᵀλ reproduces the root entries of M q̈ + C + G.
    gen = np.einsum("cik,ci->k", inputs.jacobian[t], f[t])
    np.testing.assert_allclose(gen[ROOT_FORCE], dyn.tau_id[t, ROOT_FORCE], atol=1e-6 * weight)
    np.testing.assert_allclose(gen[ROOT_TORQUE], dyn.tau_id[t, ROOT_TORQUE], atol=1e-6 * weight)


def unit_forces(inputs, cfg, unit_coeff, t):
    """Forces of every point at frame t for each of C unit-coefficient choices: (C, C, 3)."""
    C = len(inputs.names)
    rep = lambda a: np.broadcast_to(a[t], (C, *a[t].shape))  # noqa: E731
    from forcelabel.contact_law import evaluate

    return evaluate(
        cfg,
        unit_coeff,
        rep(inputs.p_rel_m),
        rep(inputs.normal),
        rep(inputs.v_rel_mps),
        rep(inputs.friction_source),
    )


def test_scene_friction_follows_the_body_not_the_planted_foot():
    """Arms swinging, feet planted: the COM accelerates forward and back, the soles do not.
    The default source is the body's a_com − g (root-force row / mass, the same at every
    point), so a sole's static friction (ρ only) points along the COM's horizontal
    acceleration; the paper's source (the point's own p̈) is zero there: no direction."""
    seq = validate_sequence(
        standing_motion(31, arm_amplitude_rad=1.0, arm_frequency_hz=2.0), "swing"
    )
    body = build_body(seq)
    dyn = body_dynamics(body, body_trajectory(seq, body.model))
    inputs = scene_contact_inputs(body, dyn, GroundPlane(0.0))
    expected = dyn.tau_id[:, ROOT_FORCE] / body.total_mass_kg
    np.testing.assert_allclose(
        inputs.friction_source,
        np.broadcast_to(expected[:, None, :], inputs.friction_source.shape),
        atol=1e-12,
    )
    sole = np.array(["heel" in n or "ball" in n for n in inputs.names])
    t = int(np.argmax(np.linalg.norm(expected[:, :2], axis=1)))
    horizontal = expected[t, :2]
    assert np.linalg.norm(horizontal) > 0.1  # m/s², well above the source's ε (0.05)
    coeff = np.zeros((seq.num_frames, len(inputs.names), 4))
    coeff[..., 2] = 1000.0  # ρ, N/m
    f, _ = inputs.forces(ContactLawConfig(), coeff)
    for c in np.nonzero(sole)[0]:
        cos = f[t, c, :2] @ horizontal / (np.linalg.norm(f[t, c, :2]) * np.linalg.norm(horizontal))
        assert cos > 0.999
    paper = scene_contact_inputs(body, dyn, GroundPlane(0.0), "point_acceleration")
    assert np.abs(paper.friction_source[:, sole, :2]).max() < 1e-6


def _box_bottom(velocities_mps) -> ContactInputs:
    """One frame of four object–scene points on the floor (0.2 m square), with the given
    (4, 3) velocities m/s."""
    corners = np.array([[0.1, 0.1, 0.0], [-0.1, 0.1, 0.0], [-0.1, -0.1, 0.0], [0.1, -0.1, 0.0]])
    up = np.tile([0.0, 0.0, 1.0], (1, 4, 1))
    zero = np.zeros((1, 4, 3))
    return ContactInputs(
        names=("c0", "c1", "c2", "c3"), points_W=corners[None], nearest_W=corners[None],
        p_rel_m=zero, normal=up, signed_distance_m=np.zeros((1, 4)),
        v_rel_mps=np.asarray(velocities_mps, float)[None], friction_source=zero,
        jacobian=None, group="object_scene",
    )  # fmt: skip


def test_a_sliding_box_is_pushed_with_mu_n_and_a_turning_one_is_not():
    """A 10 kg box held at constant speed (its motion needs m (a − g) = (0, 0, m g)): sliding
    at 5 cm/s along x with μ 0.3, the human pushes μ m g along x; at 1.5 cm/s (between the
    1 cm/s threshold and twice it) half of that; turning about its centre at 0.1 rad/s
    (corners moving 14 mm/s in four directions, the centre still: what pose noise does to a
    box at rest) it does not slide at all."""
    law = ContactLawConfig()
    weight = np.array([[0.0, 0.0, 10.0 * 9.81]])
    for speed, share in ((0.05, 1.0), (0.015, 0.5)):
        push, slides = sliding_push_N(weight, _box_bottom(np.tile([speed, 0, 0], (4, 1))), 0.3, law)
        assert slides[0]
        np.testing.assert_allclose(push[0], [share * 0.3 * 98.1, 0.0, 0.0], atol=1e-9)
    corners = _box_bottom(np.zeros((4, 3))).points_W[0]
    turning = np.cross([0.0, 0.0, 0.1], corners)
    push, slides = sliding_push_N(weight, _box_bottom(turning), 0.3, law)
    assert not slides[0] and not push.any()


def _palms_on_a_side_face(gaps_m) -> ContactInputs:
    """Two hand points (left, right) against a box side face whose outward normal is +x,
    each floating ``gaps_m`` (T, 2) m off it."""
    gaps_m = np.asarray(gaps_m, float)
    T = len(gaps_m)
    normal = np.broadcast_to([1.0, 0.0, 0.0], (T, 2, 3)).copy()
    nearest = np.zeros((T, 2, 3))
    nearest[:, 1, 1] = 0.3  # the right palm 30 cm along the face
    p_rel = normal * gaps_m[..., None]
    return ContactInputs(
        names=("left_palm", "right_palm"), points_W=nearest + p_rel, nearest_W=nearest,
        p_rel_m=p_rel, normal=normal, signed_distance_m=gaps_m.copy(),
        v_rel_mps=np.zeros((T, 2, 3)), friction_source=np.zeros((T, 2, 3)),
        jacobian=None, group="hand",
    )  # fmt: skip


def test_a_hand_floating_off_a_carried_box_is_moved_onto_it():
    T = 10
    gaps = np.column_stack([np.full(T, 0.018), np.full(T, -0.003)])  # left off, right inside
    gaps[0, 0] = 0.2  # one frame far off (not yet reached): left out of the median
    carried = np.ones(T, dtype=bool)
    carried[:2] = False  # on the floor: the 2nd frame's gap does not count either
    gaps[1, 0] = 0.0
    hands = _palms_on_a_side_face(gaps)
    gap = grasp_gap_m(hands, ("left", "right"), carried, 0.02)
    assert gap == {"left": pytest.approx(0.018), "right": 0.0}
    moved = surface_moved_out(hands, np.array([gap["left"], gap["right"]]))
    np.testing.assert_allclose(moved.signed_distance_m[2:, 0], 0.0, atol=1e-15)
    np.testing.assert_allclose(moved.signed_distance_m[:, 1], -0.003)
    # the law's inputs stay one geometry: p̃ = p − x, d = p̃ · n
    np.testing.assert_allclose(moved.p_rel_m, moved.points_W - moved.nearest_W, atol=1e-15)
    np.testing.assert_allclose(
        np.einsum("tci,tci->tc", moved.p_rel_m, moved.normal), moved.signed_distance_m,
        atol=1e-15,
    )  # fmt: skip
    # beyond the limit, or near in fewer than half of the carried frames: not a grasp
    assert grasp_gap_m(hands, ("left", "right"), carried, 0.015)["left"] == 0.0
    far = gaps.copy()
    far[2:7, 0] = 0.05
    assert grasp_gap_m(_palms_on_a_side_face(far), ("left", "right"), carried, 0.02)["left"] == 0.0
    assert grasp_gap_m(hands, ("left", "right"), carried, 0.0) == {"left": 0.0, "right": 0.0}
