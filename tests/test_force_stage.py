"""The force-first solve on cases with known forces, built as solve inputs directly (seconds).

Each case is a :class:`forcelabel.solve.ProblemData` written by hand: points on a surface with
the law's inputs, the wrench the root (or the object) needs, and where the forces act. The
answer follows from statics alone, so the solve must find it whatever its weights.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from forcelabel.config import Config, SolverConfig
from forcelabel.contact_law import ContactLawConfig, evaluate
from forcelabel.contact_points import point_part, point_side
from forcelabel.layout import JOINT_DOFS, TAU_ROOT_FORCE, TAU_WIDTH
from forcelabel.solve import ProblemData, solve_coefficients, solve_forces

G = 9.81
MASS = 70.0
W = MASS * G
UP = np.array([0.0, 0.0, 1.0])


def _geometry(distance_m, normal=UP, velocity=(0.0, 0.0, 0.0), source=(0.0, 0.0, -G)):
    """(C, 12) law inputs of points at signed distances ``distance_m`` along ``normal``."""
    distance_m = np.atleast_1d(np.asarray(distance_m, dtype=float))
    rows = [np.r_[d * np.asarray(normal), normal, velocity, source] for d in distance_m]
    return np.array(rows)


def _standing(levers_m, distances_m, root_wrench, frames=3) -> ProblemData:
    """Scene points only, no joints (the joint-torque term is zero), a root that needs
    ``root_wrench`` (torque about the pelvis, force; world)."""
    C = len(levers_m)
    return ProblemData(
        geometry=np.tile(_geometry(distances_m), (frames, 1, 1)),
        lever_root_m=np.tile(np.asarray(levers_m, float), (frames, 1, 1)),
        joint_map=np.zeros((frames, C, 3, JOINT_DOFS)),
        tau_id=np.tile(np.r_[np.zeros(JOINT_DOFS), root_wrench], (frames, 1)),
        obj_wrench=np.zeros((frames, 6)),
        lever_obj_m=np.zeros((frames, 0, 3)),
        weight_N=W,
        obj_weight_N=1.0,
        num_scene=C,
        num_hand=0,
        has_object=False,
    )


def _law_forces(data: ProblemData, coeff: np.ndarray, law: ContactLawConfig) -> np.ndarray:
    geo = data.geometry
    out = np.zeros(geo.shape[:2] + (3,))
    for group, points in data.groups:
        g = geo[:, points]
        out[:, points] = evaluate(
            law, coeff[:, points], g[..., 0:3], g[..., 3:6], g[..., 6:9], g[..., 9:12], group
        )[0]
    return out


def test_two_feet_share_the_load_by_their_centre_of_pressure():
    """Two points 0.2 m apart under a pelvis 0.9 m up; the root needs m g up and the moment of
    a centre of pressure 5 cm towards the second: it carries 3/4 of the weight, the first 1/4."""
    levers = [(-0.1, 0.0, -0.9), (0.1, 0.0, -0.9)]
    torque = np.cross(levers[0], [0, 0, 0.25 * W]) + np.cross(levers[1], [0, 0, 0.75 * W])
    data = _standing(levers, [0.0, 0.0], np.r_[torque, 0.0, 0.0, W])
    result = solve_forces(data, Config())
    assert result.converged
    np.testing.assert_allclose(result.forces_N[:, :, 2], [[0.25 * W, 0.75 * W]] * 3, atol=1e-3 * W)
    np.testing.assert_allclose(result.forces_N[:, :, :2], 0.0, atol=1e-3 * W)


def test_points_closer_than_the_touch_tolerance_share_the_load_evenly():
    """Three points in a row under the pelvis and a root that needs only m g: statics make the
    outer two carry the same and leave the middle one free, for the prior to settle. The
    middle 0.9 mm into the surface and the outer two 1.1 mm above it (closer than the 2 mm
    tolerance, where a capture's depth is noise) carry m g / 3 each. Counted by compression
    (tolerance 0) the deeper middle carries more; 3 mm above the surface (beyond the
    tolerance) it carries less."""
    levers = [(-0.1, 0.0, -0.5), (0.0, 0.0, -0.5), (0.1, 0.0, -0.5)]

    def middle_share(middle_m, tolerance_m=SolverConfig().touch_tolerance_m):
        data = _standing(levers, [0.0011, middle_m, 0.0011], np.r_[0.0, 0.0, 0.0, 0.0, 0.0, W])
        cfg = Config(solver=SolverConfig(touch_tolerance_m=tolerance_m))
        result = solve_forces(data, cfg)
        assert result.converged
        np.testing.assert_allclose(result.forces_N[:, :, 2].sum(axis=1), W, rtol=1e-4)
        return result.forces_N[:, 1, 2].max() / W

    np.testing.assert_allclose(middle_share(-0.0009), 1 / 3, rtol=1e-3)
    assert middle_share(-0.0009, tolerance_m=0.0) > 0.4  # 0.48: compressions 5 mm : 3.9 mm
    assert middle_share(0.003) < 0.25  # 0.15: 2 mm of compression against 3 mm


def test_a_foot_landing_fast_is_unloaded_until_it_reaches_the_buffer():
    """The frame before landing: one sole on the ground, the other 6.5 mm up (beyond d0 =
    5 mm) and approaching at 0.2 m/s, and a root that needs the moment of 0.1 m g under the
    second. The law's damper could push there, but a foot in the air carries nothing: the
    standing one carries m g, the landing one nothing (the lower bounds' 1e-6 × prior: µN),
    and the moment stays in the residual. Inside the buffer (3 mm up, same speed) the second
    carries the 0.1 m g."""
    cfg = Config()
    levers = [(0.0, 0.0, -0.9), (0.2, 0.0, -0.9)]
    down = (0.0, 0.0, -0.2)
    for height, loaded in ((0.0065, False), (0.003, True)):
        geometry = np.stack([_geometry([0.0])[0], _geometry([height], velocity=down)[0]])
        data = _standing(levers, [0.0, 0.0], np.r_[np.cross(levers[1], [0, 0, 0.1 * W]), 0, 0, W])
        data = dataclasses.replace(data, geometry=np.tile(geometry, (3, 1, 1)))
        result = solve_forces(data, cfg)
        assert result.converged
        landing = result.forces_N[:, 1, 2]
        if loaded:
            np.testing.assert_allclose(landing, 0.1 * W, rtol=0.02)
        else:
            assert np.abs(result.forces_N[:, 1]).max() < 1e-3
            np.testing.assert_allclose(result.forces_N[:, 0, 2], W, rtol=1e-3)


def test_extra_rows_settle_what_statics_leave_free():
    """Three points in a row under the pelvis, the centre of pressure on the middle one: the
    load's split between the middle and the two outer ones is free. Rows pulling the first
    point's force to 0.4 m g (the seat oracle's kind, ``extra_rows``) settle it: the third then
    carries 0.4 m g too (the moment), the middle 0.2 m g, and the root stays balanced."""
    levers = [(-0.2, 0.0, -0.9), (0.0, 0.0, -0.9), (0.2, 0.0, -0.9)]
    data = _standing(levers, [0.0, 0.0, 0.0], np.r_[0, 0, 0, 0, 0, W])
    w = 1.0 / W  # weight 1 per body weight², like the seat oracle's
    maps = np.zeros((3, 3, 3, 3))
    maps[:, 0] = w * np.eye(3)
    targets = np.tile(w * np.array([0.0, 0.0, 0.4 * W]), (3, 1))
    result = solve_forces(data, Config(), extra_rows=(maps, targets))
    assert result.converged
    np.testing.assert_allclose(
        result.forces_N[:, :, 2], [[0.4 * W, 0.2 * W, 0.4 * W]] * 3, atol=2e-3 * W
    )
    free = solve_forces(data, Config())  # without them: the law's prior settles the split
    assert abs(free.forces_N[0, 0, 2] - 0.4 * W) > 0.05 * W


def test_a_point_beyond_the_gate_carries_nothing_and_takes_the_canonical_coefficients():
    """Single support: one sole on the ground, the other 5 cm up (beyond d0 + the gate's 2.8
    cm): the first carries m g, the second exactly nothing, with the lower bounds as its
    coefficients (the documented canonical value of a point that makes no force)."""
    cfg = Config()
    data = _standing([(0.0, 0.0, -0.9), (0.2, 0.0, -0.85)], [0.0, 0.05], np.r_[0, 0, 0, 0, 0, W])
    result = solve_forces(data, cfg)
    assert result.converged
    np.testing.assert_allclose(result.forces_N[:, 0], [[0.0, 0.0, W]] * 3, atol=1e-3 * W)
    assert np.abs(result.forces_N[:, 1]).max() < 1e-9
    s = cfg.solver
    canonical = np.asarray(s.coefficient_min) * [s.kappa_prior, s.delta_prior, s.rho_prior, 0.0]
    np.testing.assert_array_equal(result.coeff[:, 1], np.broadcast_to(canonical, (3, 4)))


def test_box_resting_on_the_floor_is_carried_by_its_floor_points():
    """A 10 kg box at rest on four floor points, the hands 0.4 m away: the four carry its
    weight equally (by symmetry), the hands nothing, and the body's root nothing of it."""
    m_o, frames = 10.0, 3
    corners = np.array([(x, y, -0.2) for x in (-0.15, 0.15) for y in (-0.1, 0.1)])
    geometry = np.concatenate([_geometry([0.0]), _geometry([0.4, 0.4]), _geometry([0.0] * 4)])
    data = ProblemData(
        geometry=np.tile(geometry, (frames, 1, 1)),
        lever_root_m=np.tile([(0.0, 0.0, -0.9), (0.3, 0.2, 0.0), (-0.3, 0.2, 0.0)], (frames, 1, 1)),
        joint_map=np.zeros((frames, 3, 3, JOINT_DOFS)),
        tau_id=np.tile(np.r_[np.zeros(TAU_ROOT_FORCE.start), 0.0, 0.0, W], (frames, 1)),
        obj_wrench=np.tile(np.r_[0.0, 0.0, 0.0, 0.0, 0.0, m_o * G], (frames, 1)),
        lever_obj_m=np.tile(np.concatenate([[(0.15, 0.0, 0.0), (-0.15, 0.0, 0.0)], corners]),
                            (frames, 1, 1)),
        weight_N=W,
        obj_weight_N=m_o * G,
        num_scene=1,
        num_hand=2,
        has_object=True,
        num_obj_scene=4,
        hand_side=np.array([0, 1]),
    )  # fmt: skip
    result = solve_forces(data, Config())
    assert result.converged
    np.testing.assert_allclose(result.forces_N[:, 3:, 2], m_o * G / 4, rtol=1e-3)
    assert np.abs(result.forces_N[:, 1:3]).max() < 1e-9
    np.testing.assert_allclose(result.forces_N[:, 0, 2], W, rtol=1e-3)


def _random_problem(seed: int = 7, object_scene_mu=None, frames: int = 4) -> ProblemData:
    """Random geometry for every contact group (touching, sliding, moving away, beyond the
    gate) and random demands."""
    rng = np.random.default_rng(seed)
    T, Cs, Co, Cos = frames, 5, 4, 3
    C, H = Cs + Co + Cos, Cs + Co
    normal = rng.normal(size=(T, C, 3))
    normal /= np.linalg.norm(normal, axis=2, keepdims=True)
    distance = rng.uniform(-0.004, 0.02, (T, C))
    tangent = np.cross(normal, rng.normal(size=(T, C, 3)))
    p_rel = distance[..., None] * normal + 1e-4 * tangent
    velocity = rng.normal(0.0, 0.08, (T, C, 3))
    source = rng.normal(0.0, 3.0, (T, C, 3))
    return ProblemData(
        geometry=np.concatenate([p_rel, normal, velocity, source], axis=2),
        lever_root_m=rng.normal(0.0, 0.5, (T, H, 3)),
        joint_map=rng.normal(0.0, 0.3, (T, H, 3, JOINT_DOFS)),
        tau_id=rng.normal(0.0, 0.2 * W, (T, TAU_WIDTH)),
        obj_wrench=rng.normal(0.0, 30.0, (T, 6)),
        lever_obj_m=rng.normal(0.0, 0.2, (T, Co + Cos, 3)),
        weight_N=W,
        obj_weight_N=50.0,
        num_scene=Cs,
        num_hand=Co,
        has_object=True,
        num_obj_scene=Cos,
        hand_side=np.array([0, 0, 1, 1]),
        object_scene_mu=object_scene_mu,
    )


@pytest.mark.parametrize("model", ["interphys", "physpt"])
def test_the_law_at_the_solved_coefficients_gives_back_the_settled_forces(model):
    """On :func:`_random_problem`: the forces the QP settles are the law's at the
    coefficients it returns (what a label file's A, B reproduce through
    :mod:`forcelabel.contact_law`), the coefficients are in their bounds, and nothing pulls
    (beyond the 1e-4 N the lower bounds κ, δ > 0 make at a point above d0)."""
    data = _random_problem()
    normal = data.geometry[..., 3:6]
    cfg = Config(contact_law=ContactLawConfig(model=model))
    result = solve_forces(data, cfg)
    assert result.converged
    law = _law_forces(data, result.coeff, cfg.contact_law)
    assert np.abs(result.forces_N).max() > 1.0  # some points do push
    np.testing.assert_allclose(law, result.forces_N, atol=1e-6)
    s = cfg.solver
    priors = np.array([s.kappa_prior, s.delta_prior, s.rho_prior, s.mu_prior])
    lower = np.asarray(s.coefficient_min) * priors
    assert np.all(result.coeff >= lower - 1e-9)
    assert np.all(result.coeff[..., :3] <= np.asarray(s.coefficient_max) * priors[:3] + 1e-6)
    assert np.all(result.coeff[..., 3] <= s.mu_max + 1e-9)
    pushes = np.einsum("tci,tci->tc", law, normal if model == "interphys" else UP[None, None])
    assert pushes.min() > -1e-3


def test_a_long_capture_solved_in_blocks_gives_the_same_forces(monkeypatch):
    """A capture longer than ``FRAMES_PER_BLOCK`` is solved block by block (its memory
    bounded); the frames' QPs are independent, so the forces, coefficients and failed frames
    are those of one solve of all frames (here 8 random frames with a known object–scene
    friction and a torque reference, in blocks of 3: a status per block)."""
    import forcelabel.solve.force_stage as FS

    data = _random_problem(seed=3, object_scene_mu=0.4, frames=8)
    reference = np.random.default_rng(1).normal(0.0, 5.0, (8, JOINT_DOFS))
    whole = solve_forces(data, Config(), reference)
    monkeypatch.setattr(FS, "FRAMES_PER_BLOCK", 3)
    blocks = solve_forces(data, Config(), reference)
    assert len(blocks.status) == 3 and len(whole.status) == 1
    np.testing.assert_allclose(blocks.forces_N, whole.forces_N, rtol=0, atol=1e-9)
    np.testing.assert_allclose(blocks.coeff, whole.coeff, rtol=1e-12, atol=1e-12)
    assert blocks.failed_frames == whole.failed_frames and blocks.converged == whole.converged


def test_each_hand_pushes_at_most_its_grip_limit():
    """Two hand points on opposite faces of a box whose equations (wrongly, as capture noise
    would) ask for a torque only unequal pushes can make: the summed push of each hand stays
    at ``max_grip_bw`` of body weight, and the rest is left in the object's residual."""
    T = 2
    geometry = np.concatenate([_geometry([0.0], normal=(-1.0, 0, 0)),
                               _geometry([0.0], normal=(1.0, 0, 0))])  # fmt: skip
    limit = 0.05
    data = ProblemData(
        geometry=np.tile(geometry, (T, 1, 1)),
        lever_root_m=np.tile([(0.2, 0.3, 0.3), (-0.2, 0.3, 0.3)], (T, 1, 1)),
        joint_map=np.zeros((T, 2, 3, JOINT_DOFS)),
        tau_id=np.zeros((T, TAU_WIDTH)),
        obj_wrench=np.tile(np.r_[0.0, 0.0, 500.0, 0.0, 0.0, 0.0], (T, 1)),
        lever_obj_m=np.tile([(-0.15, -0.1, 0.0), (0.15, 0.1, 0.0)], (T, 1, 1)),
        weight_N=W,
        obj_weight_N=40.0,
        num_scene=0,
        num_hand=2,
        has_object=True,
        hand_side=np.array([0, 1]),
    )
    cfg = Config(solver=SolverConfig(max_grip_bw=limit, w_object_torque=1e3))
    result = solve_forces(data, cfg)
    assert result.converged
    normal = np.array([[-1.0, 0, 0], [1.0, 0, 0]])  # the object's, outward: pushes on the hand
    pushes = np.einsum("tci,ci->tc", result.forces_N, normal)
    assert pushes.max() == pytest.approx(limit * W, rel=1e-3)


def test_force_first_and_the_nlp_agree_on_a_person_standing():
    """The two methods on the same 20 standing frames: the same ground force (to 0.1 % of body
    weight) and root residuals below 0.1 % of it (the NLP is the paper's formulation)."""
    from forcelabel.labeling import label_sequence
    from tests.test_contact_geometry import standing_on_ground

    seq, body, _ = standing_on_ground(20)
    first = label_sequence(seq, Config())
    nlp = label_sequence(seq, Config(solver=SolverConfig(method="nlp")))
    weight = body.total_mass_kg * G
    np.testing.assert_allclose(
        first.arrays["lambda_s"].sum(1), nlp.arrays["lambda_s"].sum(1), atol=1e-3 * weight
    )
    for labels in (first, nlp):
        assert labels.quality["root_force_pct_bw_median"] < 0.1 and labels.quality["converged"]
    assert first.meta["solver"]["method"] == "force_first"
    assert first.meta["solver"]["law_misfit_N_max"] < 1e-6


def test_solve_coefficients_dispatches_on_the_method():
    data = _standing([(0.0, 0.0, -0.9)], [0.0], np.r_[0, 0, 0, 0, 0, W], frames=4)
    assert solve_coefficients(data, Config()).method == "force_first"
    nlp = Config(solver=SolverConfig(method="nlp", window_frames=4))
    assert solve_coefficients(data, nlp).method == "nlp"
    with pytest.raises(ValueError, match="method"):
        SolverConfig(method="magic")


def test_force_first_equals_the_straightforward_nlp_on_a_few_frames():
    """The oracle: the straightforward NLP (all 75 rows, τ as variables, the law substituted,
    IPOPT; :mod:`forcelabel.solve.reference`) with the same weights on 4 standing frames.
    Both minimise the same cost over the same law, so their forces agree: the total and each
    foot's to 0.5 % of body weight, every point's to 1 %."""
    from forcelabel.labeling import label_sequence, prepare_stages
    from forcelabel.solve.reference import straightforward_solve
    from tests.test_contact_geometry import standing_on_ground

    seq, body, _ = standing_on_ground(11)
    cfg = Config()
    labels = label_sequence(seq, cfg)
    frames = slice(4, 8)  # away from the ends, where the filter is off-centre
    reference = straightforward_solve(prepare_stages(seq, cfg, None), cfg, 8)
    assert reference.status == "Solve_Succeeded"
    weight = body.total_mass_kg * G
    ours, theirs = labels.arrays["lambda_s"][frames], reference.forces["scene"][frames]
    names = labels.arrays["names_s"]
    np.testing.assert_allclose(ours.sum(1), theirs.sum(1), atol=5e-3 * weight)
    for side in ("left", "right"):
        foot = np.array([point_part(n) == "foot" and point_side(n) == side for n in names])
        np.testing.assert_allclose(ours[:, foot].sum(1), theirs[:, foot].sum(1), atol=5e-3 * weight)
    np.testing.assert_allclose(ours, theirs, atol=1e-2 * weight)


def test_leaning_on_a_wall_is_held_by_the_wall_and_the_foot_friction():
    """A person leaning back against a wall: one sole on the floor (normal +z, its static
    friction along +y, the body's required force), the back on a wall behind (normal +y). The
    root's force along y and z and its moment about x fix the three forces — the floor's
    push, its friction and the wall's push — so the solve must find the ones that made them."""
    levers = np.array([(0.0, 0.25, -0.9), (0.0, -0.15, 0.45)])  # sole, back; from the pelvis
    sole, wall = np.array([0.0, 0.04 * W, W]), np.array([0.0, 0.03 * W, 0.0])
    root = np.r_[np.cross(levers[0], sole) + np.cross(levers[1], wall), sole + wall]
    frames = 3
    geometry = np.concatenate(
        [
            _geometry([0.0], source=(0.0, 0.07 * G, G)),
            _geometry([0.0], normal=(0.0, 1.0, 0.0), source=(0.0, G, 0.0)),  # no wall friction
        ]
    )
    data = ProblemData(
        geometry=np.tile(geometry, (frames, 1, 1)),
        lever_root_m=np.tile(levers, (frames, 1, 1)),
        joint_map=np.zeros((frames, 2, 3, JOINT_DOFS)),
        tau_id=np.tile(np.r_[np.zeros(JOINT_DOFS), root], (frames, 1)),
        obj_wrench=np.zeros((frames, 6)),
        lever_obj_m=np.zeros((frames, 0, 3)),
        weight_N=W,
        obj_weight_N=1.0,
        num_scene=2,
        num_hand=0,
        has_object=False,
    )
    result = solve_forces(data, Config())
    assert result.converged
    np.testing.assert_allclose(result.forces_N[:, 0], [sole] * frames, atol=1e-3 * W)
    np.testing.assert_allclose(result.forces_N[:, 1], [wall] * frames, atol=1e-3 * W)


def _pushed_box(mu_known, velocity_mps=(0.0, 0.1, 0.0), frames=3):
    """A person pushes a 10 kg box along +y at constant speed: the box's motion needs its
    weight up and nothing else, the body's root needs its weight up. One sole (its static
    friction towards +y, the push's reaction), one palm on the box's back face (the box's
    outward normal −y), four floor points under the box sliding at ``velocity_mps``."""
    m_o, mu_true = 10.0, 0.3
    push = mu_true * m_o * G  # the hand's push on the box, N along +y
    levers = np.array([(0.0, 0.0, -0.9), (0.0, 0.4, 0.1)])  # sole, palm; from the pelvis
    sole, palm = np.array([0.0, push, W]), np.array([0.0, -push, 0.0])  # on the human
    root = np.r_[np.cross(levers[0], sole) + np.cross(levers[1], palm), sole + palm]
    corners = np.array([(x, y, -0.2) for x in (-0.15, 0.15) for y in (-0.1, 0.1)])
    geometry = np.concatenate([
        _geometry([0.0], source=(0.0, push / MASS, G)),
        _geometry([0.0], normal=(0.0, -1.0, 0.0), source=(0.0, 0.0, G)),
        _geometry([0.0] * 4, velocity=velocity_mps),
    ])  # fmt: skip
    return ProblemData(
        geometry=np.tile(geometry, (frames, 1, 1)),
        lever_root_m=np.tile(levers, (frames, 1, 1)),
        joint_map=np.zeros((frames, 2, 3, JOINT_DOFS)),
        tau_id=np.tile(np.r_[np.zeros(JOINT_DOFS), root], (frames, 1)),
        obj_wrench=np.tile(np.r_[0.0, 0.0, 0.0, 0.0, 0.0, m_o * G], (frames, 1)),
        lever_obj_m=np.tile(np.concatenate([[(0.0, -0.1, 0.2)], corners]), (frames, 1, 1)),
        weight_N=W,
        obj_weight_N=m_o * G,
        num_scene=1,
        num_hand=1,
        has_object=True,
        num_obj_scene=4,
        hand_side=np.array([0]),
        object_scene_mu=mu_known,
    ), push


def test_a_box_sliding_with_a_known_friction_is_pushed_with_mu_times_its_weight():
    """Coulomb with the given μ: the floor carries the box's weight and gives μ N against
    the slide, the palm pushes exactly that, the sole holds the body against it; the floor
    points' μ coefficient is the given one. Without the friction the push is not
    determined by the equations (a 0.3 and a 0.05 friction explain the same motion)."""
    data, push = _pushed_box(0.3)
    result = solve_forces(data, Config())
    assert result.converged
    floor = result.forces_N[:, 2:].sum(1)
    m_o_g = data.obj_weight_N
    np.testing.assert_allclose(floor, [[0.0, -push, m_o_g]] * 3, atol=1e-3 * m_o_g)
    np.testing.assert_allclose(result.forces_N[:, 1], [[0.0, -push, 0.0]] * 3, atol=1e-3 * m_o_g)
    loaded = np.linalg.norm(result.forces_N[:, 2:], axis=2) > 1.0
    np.testing.assert_allclose(result.coeff[:, 2:, 3][loaded], 0.3, rtol=1e-6)
    law = _law_forces(data, result.coeff, Config().contact_law)
    np.testing.assert_allclose(law, result.forces_N, atol=1e-6)


def test_a_still_box_with_a_known_friction_takes_at_most_mu_n():
    """The same box not sliding (below ``object_scene_slide_mps``) and the same demands: the
    floor's friction may be anything up to μ N, and every floor point keeps within its cone."""
    data, _ = _pushed_box(0.1, velocity_mps=(0.0, 0.002, 0.0))
    result = solve_forces(data, Config())
    assert result.converged
    floor = result.forces_N[:, 2:]
    tangential = np.linalg.norm(floor[..., :2], axis=2)
    assert np.all(tangential <= 0.1 * floor[..., 2] + 1e-6)


def test_a_box_sliding_slowly_takes_between_the_ramp_and_full_coulomb():
    """The pushed box at 1.5 cm/s, halfway between the 1 cm/s threshold and twice it (a speed
    capture noise alone gives a box at rest at a sequence's ends), with a given μ of 1.0
    while the palm pushes 0.3 m g: its floor friction is held between the ramp's 0.5 μ N and
    μ N, against the slide, and not forced to μ N (which would ask the palm for 3.3 × its
    push); no floor point gives static friction; the law gives the forces back."""
    data, push = _pushed_box(1.0, velocity_mps=(0.0, 0.015, 0.0))
    result = solve_forces(data, Config())
    assert result.converged
    floor = result.forces_N[:, 2:].sum(1)
    assert np.all(floor[:, 1] <= 1e-6)  # against the slide (+y)
    friction, normal = np.linalg.norm(floor[:, :2], axis=1), floor[:, 2]
    assert np.all(friction >= 0.499 * normal) and np.all(friction < 0.9 * normal)
    law = _law_forces(data, result.coeff, Config().contact_law)
    np.testing.assert_allclose(law, result.forces_N, atol=1e-6)


def test_a_known_friction_needs_the_force_first_solve():
    data, _ = _pushed_box(0.3)
    with pytest.raises(ValueError, match="force_first"):
        solve_coefficients(data, Config(solver=SolverConfig(method="nlp", window_frames=3)))


def test_a_known_object_scene_friction_holds_coulomb_on_random_geometry():
    """:func:`_random_problem` with μ = 0.4 given: the law still gives back the settled
    forces; every object–scene point's tangential force is at most μ × its normal force, and
    exactly that where it slides; the others keep μ ≤ mu_max."""
    mu = 0.4
    data = _random_problem(object_scene_mu=mu)
    cfg = Config()
    result = solve_forces(data, cfg)
    assert result.converged
    law = _law_forces(data, result.coeff, cfg.contact_law)
    np.testing.assert_allclose(law, result.forces_N, atol=1e-6)
    H = data.num_human
    normal, v = data.geometry[:, H:, 3:6], data.geometry[:, H:, 6:9]
    force = result.forces_N[:, H:]
    push = np.einsum("tci,tci->tc", force, normal)
    tangential = np.linalg.norm(force - push[..., None] * normal, axis=2)
    assert np.all(tangential <= mu * push + 1e-4)  # 1e-4 N: the lower bounds' pull
    v_t = v - np.einsum("tci,tci->tc", v, normal)[..., None] * normal
    slides = (np.linalg.norm(v_t, axis=2) > cfg.contact_law.object_scene_slide_mps) & (push > 1.0)
    assert slides.any()
    np.testing.assert_allclose(tangential[slides], mu * push[slides], rtol=1e-6)
    assert np.all(result.coeff[:, :H, 3] <= cfg.solver.mu_max + 1e-9)



def test_the_sequence_friction_wins_over_the_configuration():
    """``obj_scene_friction`` of the file, else ``[contact_law] object_scene_mu``, else none;
    the source is named for ``meta``; without an object there is nothing to apply it to."""
    from types import SimpleNamespace

    from forcelabel.labeling import object_scene_friction

    def seq(friction, has_object=True):
        return SimpleNamespace(obj=SimpleNamespace(scene_friction=friction) if has_object else None)

    configured = Config(contact_law=ContactLawConfig(object_scene_mu=0.25))
    assert object_scene_friction(seq(0.4), configured) == (0.4, "seq.npz obj_scene_friction")
    assert object_scene_friction(seq(None), configured) == (
        0.25, "config contact_law.object_scene_mu")  # fmt: skip
    assert object_scene_friction(seq(None), Config()) == (None, None)
    assert object_scene_friction(seq(None, has_object=False), configured) == (None, None)
    with pytest.raises(ValueError, match="object_scene_mu"):
        ContactLawConfig(object_scene_mu=-0.1)


def test_a_point_just_beyond_the_buffer_keeps_a_feasible_law_row():
    """Just beyond ``d0`` the law's normal scalar at the lower bounds is ~1e-4 N of pull; where
    only the kinetic variable of such a point is free, its row ``k ≥ m / μ`` must still hold at
    ``v = 0`` (a frame of the box lift with 1.5 mm jitter, simulator seed 2, was infeasible for
    DAQP, qpOASES and OSQP: its ground force 8.6 % BW off)."""
    from forcelabel.solve.force_stage import StageVariables, _law_rows

    zeros = np.zeros((1, 2, 3))
    var = StageVariables(
        columns=np.zeros((1, 2, 3, 3)), base_force=zeros, normal_unit=np.array([[0.0, 30.0]]),
        base_k=np.array([[-4e-5, 2.0]]), split=np.zeros((1, 2, 2)), upper=zeros,
        prior_weight=np.ones((1, 2, 3)),
    )  # fmt: skip
    active = np.array([[[False, False, True], [True, False, True]]])
    rows, lower = _law_rows(var, active, Config(), np.full((1, 2), 2.0))
    assert np.all(rows[0] @ np.zeros(6) >= lower[0])
    assert lower[0, 1] == -2.0  # a pushing point's row is unchanged: k = 2 + 30 y ≥ m / μ
