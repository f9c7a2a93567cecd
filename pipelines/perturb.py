"""Capture-like perturbations of a ``seq.npz`` (issue #8): what a labeller is given, changed.

Each perturbation is a function ``(seq_arrays: dict, rng: numpy.random.Generator) -> dict``
that returns a **new** dict of ``seq.npz`` arrays (``shared/spec/seq_npz.md``; the input is
never modified, unchanged arrays are shared). The truth of a simulation stays what it was, so
:mod:`pipelines.validate` can measure how much each capture defect costs the labels.
Deterministic perturbations ignore ``rng``.

Frames and units: SI (m, rad, kg); W the z-up world; the rest frame is the one the sequence's
``rest_offsets`` are written in (the simulations use SMPL's: y up, z forward, x the subject's
left); "local" rotations are the axis-angle vectors of ``root_orient`` (rest → W) and
``pose_body`` (child relative to parent) of the spec's forward kinematics.

=================  ==========================================================================
``clean``          the sequence as given
``zup_frame``      the same motion written in a z-up rest frame (x forward, y left):
                   :func:`zup_frame`
``default_body``   no ``segment_*`` arrays (de Leva from ``body_mass``), no candidate arrays
``body_off``       ``segment_*`` arrays of another body: masses, inertias ±20 %, COMs ±1 cm
``lift8``          the whole capture 8 mm up (floating feet); the ground stays
``lower15``        the whole capture 15 mm down (soles under the floor)
``hands_off12``    the grasped faces of the object mesh 12 mm away from the palms
``hands_in10``     the grasped faces 10 mm into the palms (hands inside the object)
``jitter_lo``      i.i.d. noise, 0.5 mm on positions, 0.0015 rad on every rotation
``jitter_hi``      1.5 mm / 0.004 rad
=================  ==========================================================================

:data:`VARIANTS` are held-out-like versions, not in the table: the same defects at other sizes
(``lift4``, ``lift12``, ``lower8``, ``lower25``, ``hands_off6`` … ``hands_off18``, ``hands_in5``,
``hands_in15``, ``hands_in10_off12``: the left palm 10 mm in, the right 12 mm off, ``jitter_mid`` 1
mm / 0.003 rad), defects the table does not have (``slide2``: the capture sliding ±2 cm back and
forth over the scene, skating feet, :func:`slide`; ``grasp_slide8``: the object sliding ±8 mm in and
out of the grasp, :func:`slide_in_grasp`; ``tilt2``: the capture tilted 2° sideways against the
floor and gravity, one sole floating about 5 mm and the other sinking, :func:`tilt`; ``pose_drift``:
capture errors that wander instead of jittering, 3 mm / 0.008 rad correlated over 0.4 s,
:func:`jitter`, the feet floating and sinking by up to about 9 mm each on its own; ``lower40``: the
capture 40 mm under the floor, beyond the ground calibration's 2 cm; ``seat_sink40``: the seated
person 40 mm into the seat, :func:`raise_seat`; ``ankle_roll2``: both ankles rolled 2° the same
way, a foot-orientation error, :func:`roll_ankles`; ``obj_float6``, ``obj_float6_jit``,
``obj_sink20``: the object alone 6 mm over the floor, also with ``jitter_lo``, or 20 mm into it,
:func:`raise_object`) and several at
once (``*_jit``: one defect then ``jitter_lo``; ``all_off``: the default body, 8 mm up, palms 12 mm
off, ``jitter_lo``; ``all_in``: the default body, 15 mm down, palms 10 mm in, ``jitter_lo``).
"""

from __future__ import annotations

from collections import Counter
from collections.abc import Callable

import numpy as np
from scipy.spatial.transform import Rotation

#: The rotation taking SMPL's rest frame (x left, y up, z forward) to the z-up rest frame
#: of :func:`zup_frame` (x forward, y left, z up): ``v_new = REST_TO_ZUP @ v_smpl``.
REST_TO_ZUP = np.array([[0.0, 0.0, 1.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]])

JITTER_LO = (0.0005, 0.0015)
"""``jitter_lo``: standard deviations (position m, rotation rad) per component and frame."""
JITTER_HI = (0.0015, 0.004)
"""``jitter_hi``: standard deviations (position m, rotation rad) per component and frame."""
LIFT_M = 0.008
"""``lift8``: the capture is moved this far up, m."""
LOWER_M = 0.015
"""``lower15``: the capture is moved this far down, m."""
SLIDE_M, SLIDE_PERIOD_S = 0.02, 4.0
"""``slide2`` (a variant): the capture slides back and forth by this much (m) with this
period (s) along world x (y: 0.7 × the frequency)."""
GRASP_SLIDE_M, GRASP_SLIDE_PERIOD_S = 0.008, 3.0
"""``grasp_slide8`` (a variant): the object slides this far (m) in and out of the grasp with
this period (s) (:func:`slide_in_grasp`)."""
SEAT_SINK_M = 0.04
"""``seat_sink40`` (a variant): how far the seated person sinks into the seat, m."""
ANKLE_ROLL_RAD = np.radians(2.0)
"""``ankle_roll2`` (a variant): both ankles' roll about the foot's long axis, rad."""
OBJECT_FLOAT_M = 0.006
"""``obj_float6`` (a variant): how far the object alone is registered over the floor, m."""
OBJECT_SINK_M = 0.02
"""``obj_sink20`` (a variant): how far the object alone is registered into the floor, m."""
TILT_RAD = np.radians(2.0)
"""``tilt2`` (a variant): the capture's tilt against the floor and gravity, rad."""
DRIFT = (0.003, 0.008, 0.4)
"""``pose_drift`` (a variant): RMS of the position (m) and rotation (rad) errors, and their
correlation time (s, the std of the Gaussian smoothing the white noise)."""
HANDS_OFF_M = 0.012
"""``hands_off12``: the grasped faces move this far away from the palms, m."""
HANDS_IN_M = 0.010
"""``hands_in10``: the grasped faces move this far into the palms, m."""
PALM_POINTS = ("left_palm", "right_palm")
"""Hand candidate points whose nearest faces are the grasped ones (the simulations' weld
anchors)."""
GRASP_DISTANCE_M = 0.05
"""A palm closer than this to the object's surface (in a frame) grasps its nearest face."""

BODY_KEYS = ("segment_mass", "segment_com", "segment_inertia")
CANDIDATE_KEYS = (
    "scene_contact_joint",
    "scene_contact_offset",
    "hand_contact_joint",
    "hand_contact_offset",
)


def _copy(seq_arrays: dict) -> dict:
    return dict(seq_arrays)


def _root_key(a: dict) -> str:
    """The key holding the pelvis world position: ``root_pos`` or SMPL-style ``trans``."""
    return "root_pos" if "root_pos" in a else "trans"


def _has_object(a: dict) -> bool:
    return "obj_verts" in a


def clean(seq_arrays: dict, rng: np.random.Generator | None = None) -> dict:
    """The sequence unchanged (a shallow copy)."""
    return _copy(seq_arrays)


# --------------------------------------------------------------------------------------------
# Rest frame
# --------------------------------------------------------------------------------------------


def rotate_rest_frame(seq_arrays: dict, Q: np.ndarray, explicit: bool = True) -> dict:
    """The same world motion with every rest-frame quantity rotated by ``Q`` (3, 3, a
    rotation: ``v_new = Q v_old`` for rest-frame vectors).

    ``v_new = Q v`` for ``rest_offsets``, ``segment_com`` and the candidate offsets,
    ``I_new = Q I Qᵀ`` for ``segment_inertia``; each joint's local rotation is conjugated,
    ``L_new = Q L Qᵀ`` (its rotation vector becomes ``Q r``), and the root's becomes
    ``R_new = R Qᵀ``, so every joint position and every segment's world pose is unchanged
    (a joint frame's axes turn by ``Qᵀ``, its torques' components by ``Q``, their norms
    not). With ``explicit`` the ``segment_*`` arrays and the contact candidate arrays are
    always written (the sequence's own, else the body :func:`forcelabel.body.build_body`
    builds — de Leva and the default points), so the labels can differ only through the
    frame; without it only the arrays present are rotated and the labeller's defaults, which
    follow the body's inferred axes (:mod:`forcelabel.rest_frame`), fill in the rest. World
    quantities (positions, the object, the scene) stay.
    """
    Q = np.asarray(Q, dtype=float)
    a = _copy(seq_arrays)
    a["rest_offsets"] = np.asarray(seq_arrays["rest_offsets"], float) @ Q.T
    if explicit:
        from forcelabel.body import build_body
        from forcelabel.sequence import validate_sequence

        body = build_body(validate_sequence(seq_arrays, "rotate_rest_frame"))
        seg = body.segments
        a["segment_mass"] = np.asarray(seg.mass_kg, float).copy()
        a["segment_com"] = np.asarray(seg.com_m, float) @ Q.T
        a["segment_inertia"] = np.einsum("ij,njk,lk->nil", Q, seg.inertia_kgm2, Q)
        candidates = (("scene_contact", body.scene_points), ("hand_contact", body.hand_points))
        for prefix, points in candidates:
            a[f"{prefix}_joint"] = np.asarray(points.joint, dtype=np.int64).copy()
            a[f"{prefix}_offset"] = np.asarray(points.offset_m, float) @ Q.T
    else:
        if "segment_com" in a:
            a["segment_com"] = np.asarray(a["segment_com"], float) @ Q.T
        if "segment_inertia" in a:
            inertia = np.asarray(a["segment_inertia"], float)
            a["segment_inertia"] = np.einsum("ij,njk,lk->nil", Q, inertia, Q)
        for key in ("scene_contact_offset", "hand_contact_offset"):
            if key in a:
                a[key] = np.asarray(a[key], float) @ Q.T
    Qr = Rotation.from_matrix(Q)
    a["root_orient"] = (Rotation.from_rotvec(seq_arrays["root_orient"]) * Qr.inv()).as_rotvec()
    pose = np.asarray(seq_arrays["pose_body"], float)
    a["pose_body"] = (pose.reshape(pose.shape[0], -1, 3) @ Q.T).reshape(pose.shape)
    return a


def random_rotation(rng: np.random.Generator) -> np.ndarray:
    """A rotation (3, 3) drawn uniformly (Haar measure: a unit quaternion of i.i.d. normal
    components) with ``rng``."""
    q = rng.standard_normal(4)
    return Rotation.from_quat(q / np.linalg.norm(q)).as_matrix()


def zup_frame(seq_arrays: dict, rng: np.random.Generator | None = None) -> dict:
    """The sequence written in a z-up rest frame: x forward, y left, z up
    (:data:`REST_TO_ZUP` applied to SMPL's rest frame, :func:`rotate_rest_frame`).

    The simulations are already in SMPL's frame (y up, z forward, x left), so this is the
    other common convention; world motion, masses and inertias are identical, the labels must
    be too (joint torques up to the rotation of their local axes).
    """
    return rotate_rest_frame(seq_arrays, REST_TO_ZUP)


# --------------------------------------------------------------------------------------------
# Body description
# --------------------------------------------------------------------------------------------


def default_body(seq_arrays: dict, rng: np.random.Generator | None = None) -> dict:
    """Without ``segment_mass`` / ``segment_com`` / ``segment_inertia`` (the labeller then
    uses de Leva's segments for ``body_mass``) and without the ``scene_contact_*`` /
    ``hand_contact_*`` candidate arrays (the built-in point sets)."""
    drop = set(BODY_KEYS) | set(CANDIDATE_KEYS)
    return {k: v for k, v in seq_arrays.items() if k not in drop}


def body_off(seq_arrays: dict, rng: np.random.Generator) -> dict:
    """Explicit ``segment_*`` arrays that are *not* the body that moved, as de Leva's table is
    not a real person: each segment's mass × U(0.8, 1.2) (renormalised to the same total),
    its inertia × that and × U(0.8, 1.2) more, its COM moved by N(0, 1 cm) per axis (rest
    frame). The simulated body's own arrays are the truth; the labeller gets these."""
    a = _copy(seq_arrays)
    if not all(k in a for k in BODY_KEYS):
        return a
    mass = np.asarray(a["segment_mass"], dtype=float)
    factor = rng.uniform(0.8, 1.2, mass.shape)
    new_mass = mass * factor
    new_mass *= mass.sum() / new_mass.sum()
    a["segment_mass"] = new_mass
    a["segment_inertia"] = np.asarray(a["segment_inertia"], dtype=float) * (
        (new_mass / np.maximum(mass, 1e-12)) * rng.uniform(0.8, 1.2, mass.shape)
    )[:, None, None]
    a["segment_com"] = np.asarray(a["segment_com"], dtype=float) + rng.normal(
        0.0, 0.01, np.shape(a["segment_com"])
    )
    return a


# --------------------------------------------------------------------------------------------
# Capture height
# --------------------------------------------------------------------------------------------


def _moved(seq_arrays: dict, offset_m: np.ndarray) -> dict:
    """The whole capture moved by ``offset_m`` (3,) or per frame (T, 3), m, world: the
    pelvis position (``root_pos`` or ``trans``) and ``obj_trans``. The ground and any scene
    stay."""
    a = _copy(seq_arrays)
    key = _root_key(a)
    a[key] = np.asarray(a[key], float) + offset_m
    if "obj_trans" in a:
        a["obj_trans"] = np.asarray(a["obj_trans"], float) + offset_m
    return a


def shift_up(seq_arrays: dict, dz_m: float) -> dict:
    """The whole capture moved by ``dz_m`` (m, world z; < 0 down); the ground and any scene
    stay."""
    return _moved(seq_arrays, np.array([0.0, 0.0, float(dz_m)]))


def raise_seat(seq_arrays: dict, dz_m: float) -> dict:
    """The static scene's mesh or voxel grid (a seat) moved ``dz_m`` up (m, world z); the
    capture and the ground plane stay: a seated person sunk ``dz_m`` into the seat, as into a
    soft cushion, or a seat registered that much too high. Without a scene mesh or grid, the
    arrays as given."""
    a = _copy(seq_arrays)
    if "scene_verts" in a:
        a["scene_verts"] = np.asarray(a["scene_verts"], float) + [0.0, 0.0, float(dz_m)]
    if "scene_origin" in a:
        a["scene_origin"] = np.asarray(a["scene_origin"], float) + [0.0, 0.0, float(dz_m)]
    return a


def raise_object(seq_arrays: dict, dz_m: float) -> dict:
    """The object alone moved ``dz_m`` up (m, world z; ``obj_trans``); the person, the ground
    and any scene stay: an object registered too high (floating over the floor it stands or
    slides on) or too low (sunk into it); its grasped faces move along with it."""
    a = _copy(seq_arrays)
    a["obj_trans"] = np.asarray(a["obj_trans"], float) + [0.0, 0.0, float(dz_m)]
    return a


def roll_ankles(seq_arrays: dict, angle_rad: float) -> dict:
    """Both ankles rolled by ``angle_rad`` about the foot's long axis (the rest frame's
    forward axis, :func:`forcelabel.rest_frame.rest_frame_axes`), the same way in the world
    (one foot everted, the other inverted): a foot-orientation error of a body-model fit, each
    sole's one edge up and the other into the floor; the rest of the pose stays."""
    from forcelabel.rest_frame import rest_frame_axes
    from forcelabel.skeleton import JOINT_NAMES

    a = _copy(seq_arrays)
    forward = rest_frame_axes(np.asarray(a["rest_offsets"], float))[2]
    pose = np.asarray(a["pose_body"], float).reshape(len(a["pose_body"]), -1, 3).copy()
    for name in ("left_ankle", "right_ankle"):
        j = JOINT_NAMES.index(name) - 1  # pose_body starts at joint 1
        turned = Rotation.from_rotvec(pose[:, j]) * Rotation.from_rotvec(angle_rad * forward)
        pose[:, j] = turned.as_rotvec()
    a["pose_body"] = pose.reshape(len(pose), -1)
    return a


def slide(seq_arrays: dict, amp_m: float = SLIDE_M, period_s: float = SLIDE_PERIOD_S) -> dict:
    """The whole capture slid back and forth over the static scene, a drifting registration:
    ``amp_m sin(2π t / P)`` along world x and ``amp_m sin(0.7 · 2π t / P + 1)`` along y
    (``P = period_s``), so planted feet, a seated pelvis and a resting object skate at up to
    ``2π amp_m / P`` (3.1 cm/s at the defaults) and the COM gains at most
    ``(2π / P)² amp_m`` (0.05 m/s²) of acceleration; the ground and any scene stay."""
    t = np.arange(len(seq_arrays[_root_key(seq_arrays)])) / float(seq_arrays["fps"])
    w = 2.0 * np.pi / period_s
    offset = np.zeros((len(t), 3))
    offset[:, 0], offset[:, 1] = amp_m * np.sin(w * t), amp_m * np.sin(0.7 * w * t + 1.0)
    return _moved(seq_arrays, offset)


def lift8(seq_arrays: dict, rng: np.random.Generator | None = None) -> dict:
    """The capture 8 mm up (:data:`LIFT_M`, :func:`shift_up`): the feet float."""
    return shift_up(seq_arrays, LIFT_M)


def lower15(seq_arrays: dict, rng: np.random.Generator | None = None) -> dict:
    """The capture 15 mm down (:data:`LOWER_M`, :func:`shift_up`): soles under the floor."""
    return shift_up(seq_arrays, -LOWER_M)


# --------------------------------------------------------------------------------------------
# Hands and object surface
# --------------------------------------------------------------------------------------------


def _face_planes(verts: np.ndarray, faces: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Per triangle its unit outward normal (F, 3) and plane offset ``n · v`` (F,), mesh
    frame (the mesh's winding: counter-clockwise seen from outside)."""
    a, b, c = (verts[faces[:, i]] for i in range(3))
    n = np.cross(b - a, c - a)
    n /= np.linalg.norm(n, axis=1, keepdims=True)
    return n, np.einsum("fi,fi->f", n, a)


def coplanar_faces(verts: np.ndarray, faces: np.ndarray, face: int, tol: float = 1e-6):
    """Indices of the triangles in the plane of triangle ``face`` with its orientation (a flat
    face of a polyhedron, e.g. the two triangles of a box side)."""
    n, d = _face_planes(verts, faces)
    same = (np.einsum("fi,i->f", n, n[face]) > 1.0 - tol) & (np.abs(d - d[face]) < tol)
    return np.flatnonzero(same)


def palm_points_object_frame(seq_arrays: dict) -> np.ndarray:
    """Positions (P, T, 3) of the palm-centre candidate points (:data:`PALM_POINTS`) in the
    object's mesh frame (unscaled mesh coordinates: ``(R_WOᵀ (p_W − t_WO)) / s``), from the
    labeller's body and forward kinematics."""
    import pinocchio as pin

    from forcelabel.body import build_body, pin_joint_id
    from forcelabel.kinematics import body_configurations
    from forcelabel.sequence import validate_sequence

    seq = validate_sequence(seq_arrays, "palm_points")
    body = build_body(seq)
    pts = body.hand_points
    if all(name in pts.names for name in PALM_POINTS):
        idx = [pts.names.index(name) for name in PALM_POINTS]
    else:  # explicit candidates: the points nearest each wrist's default palm
        from forcelabel.contact_points import default_hand_points

        ref = default_hand_points(body.rest_offsets_m)
        idx = []
        for name in PALM_POINTS:
            r = ref.names.index(name)
            same = np.flatnonzero(pts.joint == ref.joint[r])
            dist = np.linalg.norm(pts.offset_m[same] - ref.offset_m[r], axis=1)
            idx.append(int(same[np.argmin(dist)]))
    q = body_configurations(seq)
    data = body.model.createData()
    T = q.shape[0]
    out = np.zeros((len(idx), T, 3))
    obj = seq.obj
    for t in range(T):
        pin.forwardKinematics(body.model, data, q[t])
        for i, c in enumerate(idx):
            M = data.oMi[pin_joint_id(int(pts.joint[c]))]
            p_W = M.rotation @ pts.offset_m[c] + M.translation
            out[i, t] = obj.rot[t].T @ (p_W - obj.trans_m[t]) / obj.scale[t]
    return out


def grasped_faces_by_palm(seq_arrays: dict) -> dict[str, tuple[int, np.ndarray]]:
    """Per palm of :data:`PALM_POINTS` that grasps the object: ``(triangle index, its
    coplanar group)`` of the flat face it touches.

    Per frame and palm, the triangle nearest the palm point, counted when within
    :data:`GRASP_DISTANCE_M` of the surface; each palm's most frequent triangle stands for its
    face (palms that never come near the object grasp nothing and have no entry).
    """
    from forcelabel.geometry.mesh import closest_point_on_triangles

    verts = np.asarray(seq_arrays["obj_verts"], float)
    faces = np.asarray(seq_arrays["obj_faces"], np.int64)
    scale = np.asarray(seq_arrays.get("obj_scale", 1.0), float)
    a = verts[faces[:, 0]]
    ab, ac = verts[faces[:, 1]] - a, verts[faces[:, 2]] - a
    dots = (np.einsum("fi,fi->f", ab, ab), np.einsum("fi,fi->f", ab, ac))
    dots += (np.einsum("fi,fi->f", ac, ac),)
    out: dict[str, tuple[int, np.ndarray]] = {}
    reach = GRASP_DISTANCE_M / float(np.median(scale))
    for name, palm in zip(PALM_POINTS, palm_points_object_frame(seq_arrays)):  # (T, 3)
        x, _ = closest_point_on_triangles(palm[:, None, :], a, ab, ac, *dots)
        dist = np.linalg.norm(x - palm[:, None, :], axis=-1)  # (T, F)
        nearest = np.argmin(dist, axis=1)
        near = dist[np.arange(len(palm)), nearest] < reach
        if near.any():
            face = int(Counter(nearest[near].tolist()).most_common(1)[0][0])
            out[name] = (face, coplanar_faces(verts, faces, face))
    return out


def move_grasped_faces(
    seq_arrays: dict, outward_m: float, right_outward_m: float | None = None
) -> dict:
    """The object mesh with every grasped flat face (:func:`grasped_faces_by_palm`) moved
    along its outward normal by ``outward_m`` (m in the world, i.e. ``outward_m / s`` in mesh
    units; > 0 grows the object into the palms, < 0 shrinks it away from them); the right
    palm's face by ``right_outward_m`` when given (one palm in, the other off; a face both
    palms grasp moves once, by the left palm's amount).

    Only the grasped faces' vertices move (for a box: the side shortens or lengthens, the
    adjacent faces stretch), so the object's pose, ``obj_mass``, ``obj_com`` and
    ``obj_inertia`` stay as given (written explicitly from the unperturbed mesh when absent):
    the same dynamics, the surface misplaced relative to the hands — what a mesh fitted a
    centimetre off, or hands tracked a centimetre off, gives. A vertex on two grasped faces
    moves along the sum of their normals. Without an object the sequence is returned as is.
    """
    a = _copy(seq_arrays)
    if not _has_object(a):
        return a
    verts = np.asarray(a["obj_verts"], float)
    faces = np.asarray(a["obj_faces"], np.int64)
    if "obj_com" not in a or "obj_inertia" not in a:
        from forcelabel.object_model import build_object
        from forcelabel.sequence import validate_sequence

        body = build_object(validate_sequence(seq_arrays, "move_grasped_faces").obj)
        a.setdefault("obj_com", body.com_O_m / body.scale)
        a.setdefault("obj_inertia", body.inertia_kgm2)
    scale = float(np.median(np.asarray(a.get("obj_scale", 1.0), float)))
    normals, _ = _face_planes(verts, faces)
    amounts = {"right_palm": outward_m if right_outward_m is None else right_outward_m}
    shift = np.zeros_like(verts)
    moved: list[np.ndarray] = []
    for palm, (face, group) in grasped_faces_by_palm(seq_arrays).items():
        if any(np.array_equal(group, g) for g in moved):
            continue
        moved.append(group)
        for v in np.unique(faces[group]):
            shift[v] += normals[face] * amounts.get(palm, outward_m) / scale
    a["obj_verts"] = verts + shift
    return a


def hands_off12(seq_arrays: dict, rng: np.random.Generator | None = None) -> dict:
    """The grasped faces 12 mm away from the palms (:data:`HANDS_OFF_M`, the object
    shrunk there; :func:`move_grasped_faces`)."""
    return move_grasped_faces(seq_arrays, -HANDS_OFF_M)


def hands_in10(seq_arrays: dict, rng: np.random.Generator | None = None) -> dict:
    """The grasped faces 10 mm into the palms (:data:`HANDS_IN_M`, the object grown there;
    :func:`move_grasped_faces`)."""
    return move_grasped_faces(seq_arrays, HANDS_IN_M)


def slide_in_grasp(
    seq_arrays: dict, amp_m: float = GRASP_SLIDE_M, period_s: float = GRASP_SLIDE_PERIOD_S
) -> dict:
    """The object slid back and forth in the grasp, the body as given: ``obj_trans`` moved by
    ``amp_m sin(2π t / P)`` (``P = period_s``) along the world normal of the left palm's
    grasped face (the right's when only it grasps), so one palm goes into the object while
    the other comes off it, as when object and hands are registered with a drift between
    them; the given object gains at most ``(2π / P)² amp_m`` (0.035 m/s² at the defaults) of
    acceleration the truth does not have. Unchanged when no palm grasps the object."""
    a = _copy(seq_arrays)
    if not _has_object(a):
        return a
    grasps = grasped_faces_by_palm(a)
    if not grasps:
        return a
    face = next(iter(grasps.values()))[0]  # PALM_POINTS order: the left palm's first
    normals, _ = _face_planes(np.asarray(a["obj_verts"], float), np.asarray(a["obj_faces"]))
    normal_W = np.asarray(a["obj_rot"], float) @ normals[face]  # (T, 3)
    t = np.arange(len(normal_W)) / float(a["fps"])
    a["obj_trans"] = np.asarray(a["obj_trans"], float) + (
        amp_m * np.sin(2.0 * np.pi * t / period_s)
    )[:, None] * normal_W
    return a


# --------------------------------------------------------------------------------------------
# Jitter
# --------------------------------------------------------------------------------------------


def _noise(rng: np.random.Generator, shape, sigma: float, correlation_frames: float):
    """Gaussian noise of ``shape`` (frames first): i.i.d. ``N(0, σ²)``, or with
    ``correlation_frames`` > 0 white noise smoothed over frames by a Gaussian of that std and
    rescaled to RMS ``σ``."""
    if correlation_frames <= 0:
        return rng.normal(0.0, sigma, shape)
    from scipy.ndimage import gaussian_filter1d

    smooth = gaussian_filter1d(rng.normal(0.0, 1.0, shape), correlation_frames, axis=0)
    return smooth * (sigma / max(float(np.sqrt(np.mean(smooth**2))), 1e-300))


def _rotated(rotvec: np.ndarray, noise: np.ndarray) -> np.ndarray:
    """``R ← R · exp(n)`` per rotation (rotation vectors (..., 3), ``noise`` the same shape)."""
    turned = Rotation.from_rotvec(rotvec.reshape(-1, 3)) * Rotation.from_rotvec(
        noise.reshape(-1, 3)
    )
    return turned.as_rotvec().reshape(rotvec.shape)


def jitter(
    seq_arrays: dict, rng: np.random.Generator, sigma_m: float, sigma_rad: float,
    correlation_s: float = 0.0,
) -> dict:  # fmt: skip
    """Gaussian capture noise, per frame and component: i.i.d., or with ``correlation_s`` > 0
    errors that wander (each component's noise smoothed over frames by a Gaussian of that std,
    s, and rescaled to RMS ``sigma_m`` / ``sigma_rad``; over a joint chain they add up: with
    :data:`DRIFT` the soles float and sink by up to about 9 mm, each foot on its own).

    Positions (world, m, std ``sigma_m`` per axis): the pelvis (``root_pos`` or ``trans``) and
    ``obj_trans``. Rotations on the manifold, ``R ← R · exp(n)`` with ``n ~ N(0, sigma_rad² I)``
    rad in the rotation's own (child / body) axes: ``root_orient``, every ``pose_body`` joint
    and ``obj_rot``. Deterministic for a given ``rng`` state; the draw order is fixed
    (pelvis position, root, joints, object position, object rotation).
    """
    a = _copy(seq_arrays)
    frames = float(correlation_s) * float(a["fps"]) if correlation_s > 0 else 0.0
    key = _root_key(a)
    pos = np.asarray(a[key], float)
    a[key] = pos + _noise(rng, pos.shape, sigma_m, frames)
    root = np.asarray(a["root_orient"], float)
    a["root_orient"] = _rotated(root, _noise(rng, root.shape, sigma_rad, frames))
    pose = np.asarray(a["pose_body"], float)
    joints = pose.reshape(pose.shape[0], -1, 3)
    a["pose_body"] = _rotated(joints, _noise(rng, joints.shape, sigma_rad, frames)).reshape(
        pose.shape
    )
    if "obj_trans" in a:
        trans = np.asarray(a["obj_trans"], float)
        a["obj_trans"] = trans + _noise(rng, trans.shape, sigma_m, frames)
        noise = Rotation.from_rotvec(_noise(rng, trans.shape, sigma_rad, frames))
        a["obj_rot"] = (Rotation.from_matrix(np.asarray(a["obj_rot"], float)) * noise).as_matrix()
    return a


def tilt(seq_arrays: dict, angle_rad: float, axis_W=(0.0, 1.0, 0.0)) -> dict:
    """The capture rotated by ``angle_rad`` about the horizontal world axis ``axis_W``
    through the pelvis's mean ground point (a floor plane registered that far off): the
    pelvis position and orientation (``root_orient`` maps rest → W, so ``R ← Q R``) and the
    object pose; the scene and gravity stay. About y (the simulations' forward axis; the feet
    are apart along x) one sole rises and the other sinks, by about ``angle`` × half the
    stance width; the body also leans against gravity by the same angle, a motion the truth
    did not have (its centre of mass about ``angle`` × 0.9 m off to one side). The pelvis
    position is rotated as the key holds it: exact for ``root_pos``; SMPL's ``trans`` leaves
    the pelvis's rest offset ``J0`` out, a further shift of ``(Q − I) J0``."""
    a = _copy(seq_arrays)
    Q = Rotation.from_rotvec(float(angle_rad) * np.asarray(axis_W, float))
    key = _root_key(a)
    pos = np.asarray(a[key], float)
    ground = float(a.get("ground_z", 0.0))
    centre = np.array([pos[:, 0].mean(), pos[:, 1].mean(), 0.0 if np.isnan(ground) else ground])
    a[key] = Q.apply(pos - centre) + centre
    a["root_orient"] = (Q * Rotation.from_rotvec(np.asarray(a["root_orient"], float))).as_rotvec()
    if "obj_trans" in a:
        a["obj_trans"] = Q.apply(np.asarray(a["obj_trans"], float) - centre) + centre
        a["obj_rot"] = (Q * Rotation.from_matrix(np.asarray(a["obj_rot"], float))).as_matrix()
    return a


def jitter_lo(seq_arrays: dict, rng: np.random.Generator) -> dict:
    """:func:`jitter` with 0.5 mm / 0.0015 rad (:data:`JITTER_LO`)."""
    return jitter(seq_arrays, rng, *JITTER_LO)


def jitter_hi(seq_arrays: dict, rng: np.random.Generator) -> dict:
    """:func:`jitter` with 1.5 mm / 0.004 rad (:data:`JITTER_HI`)."""
    return jitter(seq_arrays, rng, *JITTER_HI)


PERTURBATIONS: dict[str, Callable[[dict, np.random.Generator], dict]] = {
    "clean": clean,
    "zup_frame": zup_frame,
    "default_body": default_body,
    "body_off": body_off,
    "lift8": lift8,
    "lower15": lower15,
    "hands_off12": hands_off12,
    "hands_in10": hands_in10,
    "jitter_lo": jitter_lo,
    "jitter_hi": jitter_hi,
}
"""Every perturbation by name, in the validator's order."""


def _then(*steps: Callable[[dict, np.random.Generator], dict]):
    """One perturbation applying ``steps`` in order (one generator, drawn in that order)."""

    def combined(seq_arrays: dict, rng: np.random.Generator) -> dict:
        for step in steps:
            seq_arrays = step(seq_arrays, rng)
        return seq_arrays

    return combined


def _shifted(dz_m: float):
    return lambda seq_arrays, rng=None: shift_up(seq_arrays, dz_m)


def _object_raised(dz_m: float):
    return lambda seq_arrays, rng=None: raise_object(seq_arrays, dz_m)


def slide2(seq_arrays: dict, rng: np.random.Generator | None = None) -> dict:
    """:func:`slide` at its defaults (±2 cm, period 4 s)."""
    return slide(seq_arrays)


def grasp_slide8(seq_arrays: dict, rng: np.random.Generator | None = None) -> dict:
    """:func:`slide_in_grasp` at its defaults (±8 mm, period 3 s)."""
    return slide_in_grasp(seq_arrays)


def hands_in10_off12(seq_arrays: dict, rng: np.random.Generator | None = None) -> dict:
    """The left palm's grasped face 10 mm into it, the right palm's 12 mm away from it
    (:func:`move_grasped_faces`)."""
    return move_grasped_faces(seq_arrays, HANDS_IN_M, -HANDS_OFF_M)


def tilt2(seq_arrays: dict, rng: np.random.Generator | None = None) -> dict:
    """:func:`tilt` by :data:`TILT_RAD` about the world's y axis."""
    return tilt(seq_arrays, TILT_RAD)


def pose_drift(seq_arrays: dict, rng: np.random.Generator) -> dict:
    """:func:`jitter` with errors that wander, at :data:`DRIFT`."""
    return jitter(seq_arrays, rng, *DRIFT)


def _faces_moved(outward_m: float):
    return lambda seq_arrays, rng=None: move_grasped_faces(seq_arrays, outward_m)


VARIANTS: dict[str, Callable[[dict, np.random.Generator], dict]] = {
    "lift4": _shifted(0.004),
    "lift12": _shifted(0.012),
    "lower8": _shifted(-0.008),
    "lower25": _shifted(-0.025),
    "hands_off6": _faces_moved(-0.006),
    "hands_off9": _faces_moved(-0.009),
    "hands_off15": _faces_moved(-0.015),
    "hands_off18": _faces_moved(-0.018),
    "hands_in5": _faces_moved(0.005),
    "hands_in15": _faces_moved(0.015),
    "hands_in10_off12": hands_in10_off12,
    "grasp_slide8": grasp_slide8,
    "jitter_mid": lambda seq_arrays, rng: jitter(seq_arrays, rng, 0.001, 0.003),
    "default_body_jit": _then(default_body, jitter_lo),
    "body_off_jit": _then(body_off, jitter_lo),
    "lift8_jit": _then(lift8, jitter_lo),
    "lower15_jit": _then(lower15, jitter_lo),
    "hands_off12_jit": _then(hands_off12, jitter_lo),
    "hands_in10_jit": _then(hands_in10, jitter_lo),
    "slide2": slide2,
    "slide2_jit": _then(slide2, jitter_lo),
    "grasp_slide8_jit": _then(grasp_slide8, jitter_lo),
    "tilt2": tilt2,
    "tilt2_jit": _then(tilt2, jitter_lo),
    "pose_drift": pose_drift,
    "lower40": _shifted(-0.04),
    "ankle_roll2": lambda seq_arrays, rng=None: roll_ankles(seq_arrays, ANKLE_ROLL_RAD),
    "obj_float6": _object_raised(OBJECT_FLOAT_M),
    "obj_float6_jit": _then(_object_raised(OBJECT_FLOAT_M), jitter_lo),
    "obj_sink20": _object_raised(-OBJECT_SINK_M),
    "seat_sink40": lambda seq_arrays, rng=None: raise_seat(seq_arrays, SEAT_SINK_M),
    "all_off": _then(default_body, lift8, hands_off12, jitter_lo),
    "all_in": _then(default_body, lower15, hands_in10, jitter_lo),
}
"""Held-out-like perturbations (other sizes, several at once; see the module docstring):
``python -m pipelines.validate --perturb variants``."""
_HANDS = ("hands_off", "hands_in", "grasp_", "all_", "obj_")
NEEDS_OBJECT = frozenset(n for n in (*PERTURBATIONS, *VARIANTS) if n.startswith(_HANDS))
"""Perturbations that apply only to sequences with an object."""
NEEDS_SCENE = frozenset({"seat_sink40"})
"""Perturbations that apply only to sequences with a scene mesh or voxel grid."""
NOISY = frozenset(
    {"jitter_lo", "jitter_hi", "jitter_mid", "pose_drift"}
    | {n for n in VARIANTS if n.endswith("_jit")}
    | {"all_off", "all_in"}
)  # fmt: skip
"""Perturbations that add noise (the validator's looser joint-torque target)."""


def perturb(name: str, seq_arrays: dict, seed: int = 0) -> dict:
    """``PERTURBATIONS[name]`` (or ``VARIANTS[name]``) applied with
    ``numpy.random.default_rng(seed)``."""
    known = PERTURBATIONS | VARIANTS
    if name not in known:
        raise ValueError(f"unknown perturbation {name!r}; choose from {tuple(known)}")
    return known[name](seq_arrays, np.random.default_rng(seed))
