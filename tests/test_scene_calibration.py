"""The ground calibration moves the whole static scene (plane, mesh, voxel grid) by the
capture's height error, read from the planted points that rest on the ground plane.

A still, seated synthetic body (hips and knees at 90°, feet on the floor, buttocks on a box
seat given as a mesh or as a tight occupancy grid), lifted or lowered as a whole: the feet are
its lowest planted points, so the calibration finds the shift, and the seat must move with the
floor so that it stays under the buttocks (moving the plane alone left it ``dz`` away, beyond
the contact law's ``d0`` for the validator's ``lift8``).
"""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from forcelabel.config import Config
from forcelabel.contact_geometry import ground_offset_within, planted_ground_height_m
from forcelabel.contact_points import point_part
from forcelabel.geometry import GroundPlane, Scene, TriangleMesh, VoxelGrid
from forcelabel.geometry.scene import Translated
from forcelabel.labeling import prepare_stages
from forcelabel.rest_frame import rest_frame_axes
from forcelabel.sequence import validate_sequence
from pipelines.synthetic import Y_UP_TO_Z_UP, random_smooth_motion

T = 24
H = 0.02  # m, voxel edge of the grid seat
HALF_WIDTH_M = 0.25


def _box_mesh(lo: np.ndarray, hi: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Closed axis-aligned box, outward (counter-clockwise seen from outside) triangles."""
    verts = np.array(
        [[x, y, z] for x in (lo[0], hi[0]) for y in (lo[1], hi[1]) for z in (lo[2], hi[2])]
    )
    quads = [(0, 1, 3, 2), (4, 6, 7, 5), (0, 4, 5, 1), (2, 3, 7, 6), (0, 2, 6, 4), (1, 5, 7, 3)]
    faces = [f for a, b, c, d in quads for f in ((a, b, c), (a, c, d))]
    return verts, np.array(faces)


def _upright_rotvec(rest_offsets: np.ndarray) -> np.ndarray:
    """The body upright by its own axes (within 0.4° of SMPL's, :mod:`forcelabel.rest_frame`):
    its left along x_W and its up along z_W, so left and right candidates are at one height."""
    return Rotation.from_matrix(Y_UP_TO_Z_UP @ rest_frame_axes(rest_offsets)).as_rotvec()


def seated_arrays(seat: str) -> dict:
    """``seq.npz`` arrays of a still seated body: the lowest sole point at z = 0, a box seat
    (``"mesh"`` or ``"voxels"``, a grid with every cell occupied) with its top at the
    buttocks' height, under the buttocks only (the thighs' candidates are in front of it)."""
    a = random_smooth_motion(T)
    a["root_orient"] = np.tile(_upright_rotvec(a["rest_offsets"]), (T, 1))
    pose = np.zeros((T, 69))
    pose[:, [0, 3]] = -np.pi / 2  # hips (joints 1, 2) flexed: thighs forward
    pose[:, [9, 12]] = np.pi / 2  # knees (joints 4, 5): shanks down
    a["pose_body"] = pose
    a["root_pos"] = np.tile([0.0, 0.0, 1.0], (T, 1))
    st = prepare_stages(validate_sequence(a, "seated_probe"), Config(), None)
    names = list(st.scene_in.names)
    p = st.scene_in.points_W[0]
    soles = [i for i, n in enumerate(names) if point_part(n) == "foot"]
    a["root_pos"] = a["root_pos"] - [0.0, 0.0, p[soles, 2].min()]
    butt = p[[names.index("left_buttock"), names.index("right_buttock")]]
    top = butt[:, 2].mean() - p[soles, 2].min()
    y = butt[:, 1].mean()
    lo = np.array([-HALF_WIDTH_M, y - 0.10, 0.0])
    hi = np.array([HALF_WIDTH_M, y + 0.15, top])
    if seat == "mesh":
        a["scene_verts"], a["scene_faces"] = _box_mesh(lo, hi)
    else:
        n = np.round((hi - lo) / H).astype(int)
        a["scene_occupancy"] = np.ones(tuple(n), dtype=bool)
        a["scene_origin"] = np.array([lo[0], lo[1], top - n[2] * H])
        a["scene_voxel_size"] = np.array(H)
    return a


def _stages(arrays: dict, dz: float = 0.0):
    a = dict(arrays)
    a["root_pos"] = a["root_pos"] + [0.0, 0.0, dz]
    return prepare_stages(validate_sequence(a, f"seated_dz{dz}"), Config(), None)


@pytest.mark.parametrize("seat", ["mesh", "voxels"])
@pytest.mark.parametrize("dz", [0.008, -0.015])
def test_a_shifted_capture_keeps_the_seat_under_the_buttocks(seat, dz):
    arrays = seated_arrays(seat)
    clean, shifted = _stages(arrays), _stages(arrays, dz)
    names = list(clean.scene_in.names)
    butt = [names.index("left_buttock"), names.index("right_buttock")]
    tol = 1e-6 if seat == "mesh" else 1e-5  # the grid's field is float32
    assert clean.ground_offset_m == pytest.approx(0.0, abs=1e-9)
    np.testing.assert_allclose(clean.scene_in.signed_distance_m[:, butt], 0.0, atol=tol)
    # the feet are the lowest planted points: the offset is the shift of the capture
    assert shifted.ground_offset_m == pytest.approx(dz, abs=1e-9)
    # and the whole scene moved with it: every point as far from it as before
    np.testing.assert_allclose(
        shifted.scene_in.signed_distance_m, clean.scene_in.signed_distance_m, atol=tol
    )
    np.testing.assert_allclose(shifted.scene_in.signed_distance_m[:, butt], 0.0, atol=tol)
    np.testing.assert_allclose(
        shifted.scene_in.nearest_W - clean.scene_in.nearest_W,
        np.broadcast_to([0, 0, dz], (T, len(names), 3)),
        atol=tol,
    )
    # moving the ground plane alone leaves the seat dz away from the buttocks
    seq = validate_sequence({**arrays, "root_pos": arrays["root_pos"] + [0, 0, dz]}, "seated")
    plane_only = Scene([GroundPlane(dz)] + list(Scene.from_sequence(seq).surfaces[1:]))
    p_butt = shifted.scene_in.points_W[:, butt]
    np.testing.assert_allclose(plane_only.query(p_butt).signed_distance_m, dz, atol=tol)


def test_the_offset_reads_only_points_resting_on_the_ground_plane():
    """A person standing on a 1 cm platform (a scene mesh): the soles rest on it, nearer to it
    than to the plane, so they are no height error of the capture and nothing moves."""
    a = random_smooth_motion(T)
    a["root_orient"] = np.tile(_upright_rotvec(a["rest_offsets"]), (T, 1))
    a["pose_body"] = np.zeros((T, 69))
    a["root_pos"] = np.tile([0.0, 0.0, 1.0], (T, 1))
    st = prepare_stages(validate_sequence(a, "standing_probe"), Config(), None)
    soles = st.scene_in.points_W[0, [i for i, n in enumerate(st.scene_in.names) if "heel" in n]]
    a["root_pos"] = a["root_pos"] - [0.0, 0.0, soles[:, 2].min() - 0.01]  # soles at 1 cm
    a["scene_verts"], a["scene_faces"] = _box_mesh(
        np.array([-1.0, -1.0, 0.0]), np.array([1.0, 1.0, 0.01])
    )
    st = prepare_stages(validate_sequence(a, "on_platform"), Config(), None)
    assert st.ground_offset_m == 0.0
    heel = [i for i, n in enumerate(st.scene_in.names) if "heel" in n]
    assert np.abs(st.scene_in.signed_distance_m[:, heel]).min() == pytest.approx(0.0, abs=1e-6)
    # without the mask the platform would read as a 1 cm float and move the scene into the soles
    p, v = st.scene_in.points_W, np.zeros_like(st.scene_in.points_W)
    offset = ground_offset_within(planted_ground_height_m(p, v, 0.0), 0.02)
    assert offset == pytest.approx(0.01, abs=1e-6)
    on_ground = Scene.from_sequence(validate_sequence(a, "x")).nearest_surface(p) == 0
    assert ground_offset_within(planted_ground_height_m(p, v, 0.0, on_ground), 0.02) == 0.0


def test_scene_shifted_and_translated_surfaces():
    mesh = TriangleMesh(*_box_mesh(np.array([-0.5, -0.5, 0.0]), np.array([0.5, 0.5, 0.4])))
    grid = VoxelGrid(np.ones((5, 5, 4), bool), np.array([2.0, 0.0, 0.0]), 0.1, outside="free")
    scene = Scene([GroundPlane(0.0), mesh, grid])
    assert scene.shifted(0.0) is scene
    up = scene.shifted(0.01).shifted(-0.004)
    assert isinstance(up.surfaces[0], GroundPlane) and up.surfaces[0].z_m == pytest.approx(0.006)
    assert isinstance(up.surfaces[1], Translated) and up.surfaces[1].surface is mesh
    np.testing.assert_allclose(up.surfaces[1].offset_m, [0.0, 0.0, 0.006])
    pts = np.array([[0.0, 0.0, 0.45], [2.25, 0.25, 0.45], [1.0, 0.0, 0.02], [0.1, 0.1, 0.3]])
    q0, q1 = scene.query(pts), up.query(pts + [0.0, 0.0, 0.006])
    np.testing.assert_allclose(q1.signed_distance_m, q0.signed_distance_m, atol=1e-6)
    np.testing.assert_allclose(q1.x_W, q0.x_W + [0.0, 0.0, 0.006], atol=1e-6)
    np.testing.assert_allclose(q1.n_W, q0.n_W, atol=1e-6)
    np.testing.assert_array_equal(scene.nearest_surface(pts), [1, 2, 0, 1])
    np.testing.assert_array_equal(Scene([GroundPlane()]).nearest_surface(pts), [0, 0, 0, 0])
    with pytest.raises(ValueError, match="no surface"):
        Scene([]).nearest_surface(pts)


def _law(limit_m=0.015, v0_mps=0.05, pitch_rad=0.05, sink_m=0.1):
    """The contact law's rest-calibration settings (the defaults unless given)."""
    from forcelabel.contact_law import ContactLawConfig

    return ContactLawConfig(rest_calibration_m=limit_m, v0_mps=v0_mps, rest_pitch_rad=pitch_rad,
                            sink_calibration_m=sink_m)  # fmt: skip


def _foot_inputs(height_m, speed_mps):
    """ContactInputs of two feet (2 sole points each, the second 1 cm higher) and a knee over
    a ground plane, per frame the feet's lowest points at ``height_m`` (T,) moving along x at
    ``speed_mps`` (T,), the right foot at the same speed and 5 cm higher."""
    from forcelabel.contact_geometry import ContactInputs

    h, v = np.asarray(height_m, float), np.asarray(speed_mps, float)
    z = np.stack([h, h + 0.01, h + 0.05, h + 0.06, h + 0.5], axis=1)  # left ×2, right ×2, knee
    n = len(h)
    points = np.zeros((n, 5, 3))
    points[..., 2] = z
    vel = np.zeros((n, 5, 3))
    vel[..., 0] = v[:, None]
    normal = np.broadcast_to([0.0, 0.0, 1.0], (n, 5, 3)).copy()
    zeros = np.zeros((n, 5, 3))
    return ContactInputs(("a", "b", "c", "d", "knee"), points, zeros, points, normal, z, vel,
                         zeros, None)  # fmt: skip


PARTS = ("foot", "foot", "foot", "foot", "leg")
SIDES = ("left", "left", "right", "right", "left")


def test_resting_groups_are_a_foot_the_buttocks_and_a_thigh():
    """One group per resting part and side, −1 for a hand, the back or a knee."""
    from forcelabel.contact_geometry import resting_groups

    parts = ("foot", "foot", "seat", "seat", "seat", "hand", "back", "foot", "leg")
    sides = ("left", "left", None, None, "left", "left", None, "right", "left")
    groups = resting_groups(parts, sides)
    np.testing.assert_array_equal(groups, [0, 0, 1, 1, 2, -1, -1, 3, -1])


def test_a_planted_floating_foot_is_moved_to_the_touch_tolerance():
    """The gap is the lowest point's height less the tolerance, up to the limit, fading out to
    twice it; a foot moving faster than v0 gets less, at 2 v0 none; every point of the foot
    gets it; the other points stay."""
    from forcelabel.contact_geometry import resting_gaps_m, resting_groups

    tol, limit, v0 = 0.002, 0.015, 0.05
    heights = np.array([0.001, 0.008, 0.017, 0.0245, 0.04, 0.008, 0.008, 0.008])
    speeds = np.array([0.0, 0.0, 0.0, 0.0, 0.0, 0.05, 0.075, 0.1])
    groups = resting_groups(PARTS, SIDES)
    gaps = resting_gaps_m(_foot_inputs(heights, speeds), groups, _law(limit, v0), tol)
    left = [0.0, 0.006, 0.015, 0.0225 * 0.5, 0.0, 0.006, 0.003, 0.0]
    np.testing.assert_allclose(gaps[:, 0], left, atol=1e-12)
    np.testing.assert_array_equal(gaps[:, 1], gaps[:, 0])  # the sole moves as one
    # the right foot is 5 cm higher: beyond twice the limit (3 cm) in every frame
    np.testing.assert_array_equal(gaps[:, 2:4], 0.0)
    np.testing.assert_array_equal(gaps[:, 4], 0.0)  # the knee is in no group
    assert not resting_gaps_m(_foot_inputs(heights, speeds), groups, _law(0.0, v0), tol).any()


def test_the_rest_calibration_keeps_the_distance_continuous_and_increasing():
    """The moved distance ``d − gap`` of a planted foot rises with the measured one: flat at
    the tolerance up to ``tol + limit``, then back to ``d`` by ``tol + 2 limit``."""
    from forcelabel.contact_geometry import resting_gaps_m, resting_groups

    tol, limit = 0.002, 0.015
    d = np.linspace(-0.01, 0.05, 6001)
    inputs = _foot_inputs(d, np.zeros_like(d))
    gaps = resting_gaps_m(inputs, resting_groups(PARTS, SIDES), _law(limit, 0.05), tol)
    moved = d - gaps[:, 0]
    assert np.all(np.diff(moved) >= -1e-15)
    assert np.abs(np.diff(moved)).max() < 3.01 * (d[1] - d[0])  # no jump: slope ≤ 3 in the fade
    inside = (d > tol) & (d <= tol + limit)
    np.testing.assert_allclose(moved[inside], tol, atol=1e-12)
    np.testing.assert_allclose(moved[d >= tol + 2 * limit], d[d >= tol + 2 * limit])


# a sole on the ground plane, along x: two heel points, two ball points, the toe (x, y) m
SOLE_XY = np.array([[-0.10, 0.02], [-0.10, -0.02], [0.05, 0.03], [0.05, -0.03], [0.10, 0.0]])
PITCH = 0.05
"""rad, the default ``[contact_law] rest_pitch_rad``."""


def _sole_inputs(heights_m, heel_speed_mps=0.0):
    """ContactInputs of the five points of :data:`SOLE_XY` at ``heights_m`` (T, 5) above a
    ground plane, the heel points moving up at ``heel_speed_mps``, the rest still."""
    from forcelabel.contact_geometry import ContactInputs

    h = np.atleast_2d(np.asarray(heights_m, float))
    n = len(h)
    points = np.concatenate([np.broadcast_to(SOLE_XY, (n, 5, 2)), h[..., None]], axis=-1)
    vel = np.zeros((n, 5, 3))
    vel[:, :2, 2] = heel_speed_mps
    normal = np.broadcast_to([0.0, 0.0, 1.0], (n, 5, 3)).copy()
    zeros = np.zeros((n, 5, 3))
    return ContactInputs(tuple("abcde"), points, zeros, points, normal, h, vel, zeros, None)


def test_a_pitched_sole_rests_on_heel_and_ball():
    """A planted sole whose heels a pose error lifted 7 mm above the touch tolerance (2.7°
    over the 15 cm from heel to ball), its balls at it and its toe 2 mm above: with ``soles``
    the heels are moved down to the
    tolerance and the balls stay (the line through heel and ball, under the toe); a toe
    below that line keeps its height. The same sole floating 4 mm more rests on the same line
    4 mm lower. A rising heel (twice ``v0``) is not pitched down; without ``soles`` the sole
    moves as one by its lowest point (the balls: no move)."""
    from forcelabel.contact_geometry import resting_gaps_m

    tol, limit, v0 = 0.002, 0.015, 0.05
    groups = np.zeros(5, dtype=np.int64)
    heights = tol + np.array([[0.007, 0.007, 0.0, 0.0, 0.002], [0.011, 0.011, 0.004, 0.004, 0.006]])
    pitched = resting_gaps_m(_sole_inputs(heights), groups, _law(limit, v0), tol, {0})
    # the line through heel (x −0.10, 7 mm) and ball (x 0.05, 0) is at −2.3 mm at the toe
    np.testing.assert_allclose(pitched[0], [0.007, 0.007, 0.0, 0.0, 0.0], atol=1e-12)
    np.testing.assert_allclose(pitched[1], [0.011, 0.011, 0.004, 0.004, 0.004 - 0.007 / 3],
                               atol=1e-12)  # fmt: skip
    moved = heights - pitched
    np.testing.assert_allclose(moved[:, :4], tol, atol=1e-12)  # heels and balls rest
    assert (moved[:, 4] >= tol + 0.002 - 1e-12).all()  # the toe, above the line, stays above
    rising = resting_gaps_m(_sole_inputs(heights, 2 * v0), groups, _law(limit, v0), tol, {0})
    np.testing.assert_allclose(rising, [[0.0] * 5, [0.004] * 5], atol=1e-12)
    flat = resting_gaps_m(_sole_inputs(heights), groups, _law(limit, v0), tol)
    np.testing.assert_allclose(flat, [[0.0] * 5, [0.004] * 5], atol=1e-12)


def test_a_level_sole_or_one_pitched_across_is_not_pitched():
    """The line lies along the sole's long axis only: a level sole, and one rolled 3 mm
    across (its medial points higher: a heel's two points are 4 cm apart across, under the
    span a line needs), move as one by their lowest point."""
    from forcelabel.contact_geometry import resting_gaps_m

    tol = 0.002
    groups = np.zeros(5, dtype=np.int64)
    level = np.full(5, tol + 0.003)
    rolled = tol + 0.003 + 0.003 * (SOLE_XY[:, 1] > 0)
    for heights in (level, rolled):
        gaps = resting_gaps_m(_sole_inputs(heights), groups, _law(), tol, {0})
        np.testing.assert_allclose(gaps, 0.003, atol=1e-12)


def test_a_heel_raised_on_purpose_keeps_its_height():
    """The pitch fades out from ``pitch_rad`` to twice it: heels 11 mm above the balls (4.2°)
    are pitched down by about half (the slope 0.073 against tan 0.05 = 0.050: weight 0.53),
    20 mm (7.6°) not at all; with ``pitch_rad`` 0 nothing is pitched."""
    from forcelabel.contact_geometry import resting_gaps_m

    tol = 0.002
    groups = np.zeros(5, dtype=np.int64)
    heights = tol + np.array([[0.011, 0.011, 0.0, 0.0, 0.0], [0.020, 0.020, 0.0, 0.0, 0.0]])
    gaps = resting_gaps_m(_sole_inputs(heights), groups, _law(), tol, {0})
    weight = 2.0 - (0.011 / 0.15) / np.tan(PITCH)
    np.testing.assert_allclose(gaps[0, :2], weight * 0.011, atol=1e-12)
    np.testing.assert_allclose(gaps[1], 0.0, atol=1e-12)
    np.testing.assert_allclose(gaps[:, 2:], 0.0, atol=1e-12)  # the balls and toe rest
    off = resting_gaps_m(_sole_inputs(heights), groups, _law(pitch_rad=0.0), tol, {0})
    np.testing.assert_allclose(off, 0.0, atol=1e-12)


def test_a_part_sunk_deep_into_the_scene_gets_the_surface_moved_in():
    """A resting part whose lowest point is deeper than the deep-penetration gate's open
    range (``d1 − 4/β`` = 22 mm at the defaults) gets the surface moved in to that depth, as
    one, moving or not, by at most ``sink_calibration_m`` (0.1 m), fading out by twice it;
    shallower sinking is left to the law, and 0 turns it off. The moved distance stays
    continuous and increasing in the measured one."""
    from forcelabel.contact_geometry import resting_gaps_m, resting_groups

    tol, free = 0.002, 0.03 - 4.0 / 500.0
    d = np.linspace(-0.25, 0.0, 2501)
    groups = resting_groups(PARTS, SIDES)
    for speed in (0.0, 1.0):  # m/s: a part sinking into a cushion as it sits down
        gaps = resting_gaps_m(_foot_inputs(d, np.full_like(d, speed)), groups, _law(), tol)
        moved = d - gaps[:, 0]
        np.testing.assert_array_equal(gaps[:, 1], gaps[:, 0])  # the part moves as one
        np.testing.assert_allclose(moved[(d >= -free - 0.1) & (d <= -free)], -free, atol=1e-12)
        np.testing.assert_allclose(gaps[d > -free, 0], 0.0, atol=1e-12)
        np.testing.assert_allclose(moved[d <= -free - 0.2], d[d <= -free - 0.2], atol=1e-12)
        assert np.all(np.diff(moved) >= -1e-15)
    off = resting_gaps_m(_foot_inputs(d, np.zeros_like(d)), groups, _law(sink_m=0.0), tol)
    np.testing.assert_allclose(off[d < 0.0, :2], 0.0, atol=1e-12)  # the left foot, sunk


def _box_bottom_inputs(height_m, vertical_speed_mps, slide_mps=0.3):
    """ContactInputs of a box's four bottom corners over a ground plane: per frame at
    ``height_m`` (T,), one corner 2 mm higher, moving up at ``vertical_speed_mps`` (T,) and
    sliding along x at ``slide_mps`` (a box pushed along the floor)."""
    from forcelabel.contact_geometry import ContactInputs

    h = np.asarray(height_m, float)
    n = len(h)
    z = np.stack([h + 0.002, h, h, h], axis=1)
    points = np.zeros((n, 4, 3))
    points[..., 2] = z
    vel = np.zeros((n, 4, 3))
    vel[..., 0] = slide_mps
    vel[..., 2] = np.asarray(vertical_speed_mps, float)[:, None]
    normal = np.broadcast_to([0.0, 0.0, 1.0], (n, 4, 3)).copy()
    zeros = np.zeros((n, 4, 3))
    return ContactInputs(tuple("abcd"), points, zeros, points, normal, z, vel, zeros, None,
                         "object_scene")  # fmt: skip


def test_an_object_floating_over_the_floor_it_slides_on_gets_the_surface_moved_out():
    """A pushed box 6 mm up (with ±1 mm of noise) is given the median height of its lowest
    corner; one being lifted (rising faster than the planted speed), one resting for fewer
    frames than asked, one beyond the limit and one sunk into the floor get none."""
    from forcelabel.contact_geometry import PLANTED_SPEED_MPS, object_rest_gap_m

    rng = np.random.default_rng(0)
    h = 0.006 + rng.uniform(-0.001, 0.001, 30)
    still = np.zeros(30)
    assert object_rest_gap_m(_box_bottom_inputs(h, still), 0.02, 15) == pytest.approx(
        np.median(h), abs=1e-12
    )
    rising = np.full(30, 1.5 * PLANTED_SPEED_MPS)
    assert object_rest_gap_m(_box_bottom_inputs(h, rising), 0.02, 15) == 0.0
    assert object_rest_gap_m(_box_bottom_inputs(h, still), 0.02, 31) == 0.0
    assert object_rest_gap_m(_box_bottom_inputs(h + 0.02, still), 0.02, 15) == 0.0
    assert object_rest_gap_m(_box_bottom_inputs(-h, still), 0.02, 15) == 0.0
    assert object_rest_gap_m(_box_bottom_inputs(h, still), 0.0, 15) == 0.0
    # half the frames lifted 30 cm: the resting half alone sets it
    lifted = np.where(np.arange(30) < 15, h, 0.3)
    assert object_rest_gap_m(_box_bottom_inputs(lifted, still), 0.02, 15) == pytest.approx(
        np.median(h[:15]), abs=1e-12
    )
