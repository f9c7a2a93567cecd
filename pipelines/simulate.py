"""Simulated ground truth: MuJoCo runs of our own body, with the true forces (dev extra).

A humanoid with exactly the body of a ``seq.npz`` (the MJCF of :func:`forcelabel.mjcf.export_mjcf`:
same skeleton, same segment masses, COMs and inertias) stands on flat feet on a floor and is
driven by joint torques only; the pelvis free joint is **unactuated**, so only contacts (and the
welded box) hold and move the body. The scenarios:

- ``a``  squat and sway in double support;
- ``b``  weight shift onto the right foot, the left foot lifted for about a second and put back;
- ``c``  a 0.3 m, 4 kg box welded to both palms (a perfect grasp), lifted and lowered;
- ``d``  a tall 8 kg box standing on the floor, pushed twice so that it slides forward on the
  floor (Coulomb friction 0.2), the palms (welded) on its back face, fingers up;
- ``e``  the same box held by its sides (palms welded to the ±x faces) pushed forward and
  pulled back: the push is tangential to the palms, a force the contact law cannot make
  (static hand friction points along the box's ``−(a − g)``, kinetic needs sliding), kept to
  measure that limit;
- ``f``  arm swing in double support: both arms swung fore-aft in phase (shoulders ±60°, elbows
  bending up to 40° at the front) at 1 Hz, feet flat, the COM held over the feet (the pelvis
  counter-moves, loading hips and ankles; the IK tracks a time-varying arm posture,
  :attr:`Targets.posture` / ``posture_joints``);
- ``g``  like ``c`` with a 6 kg cube whose COM is 6 cm forward of its frame's origin (a point
  weight inside, :class:`BoxSpec`; ``obj_com`` ≠ 0 and the matching ``obj_inertia`` about the
  COM), held between flat palms on its ±x faces (welded); the ``seq.npz`` carries explicit hand
  candidates, 4 per palm: a 8 × 6 cm rectangle in the palm plane (:func:`palm_rectangle`);
- ``h``  like ``d`` with a tall 20 kg box (0.4 × 0.4 × 1.0 m, floor friction 0.15), pushed
  twice by its back face 0.88 m up (no tipping: μ · 0.88 m = 0.13 m < 0.2 m half depth);
- ``i``  seated on a static box seat (the ``seq.npz`` has it as ``scene_verts`` /
  ``scene_faces``) with two slow ±20° forward/backward trunk leans, feet flat: the buttocks and
  thighs carry most of the weight (≈ 85 %), the feet the rest, the lean moves load between
  them; the truth has the seat's force separately (``seat_force``); ``j``: the same run, the
  seat written as an occupancy grid (``scene_occupancy`` / ``scene_origin`` /
  ``scene_voxel_size``, 2 cm voxels).

Each run writes ``seq.npz`` (the input contract, ``shared/spec/seq_npz.md``, with the exact
``segment_*`` arrays and, for boxes, the object track) and ``truth.npz`` (the forces that moved
the bodies, see :data:`TRUTH_KEYS`).

Frames: W world (z up, gravity −z); B pelvis; the body faces −y_W (the rest frame's forward
+z maps to −y_W under :data:`forcelabel.rest_frame.Y_UP_TO_Z_UP`), its left is +x_W. MuJoCo's free
joint has ``qvel = (v_W, ω_B)`` and generalized force ``(f_W, n_B)``, ``n_B`` the torque about
the joint origin in the body's axes; ball joints use local angular velocity and torque, like
the label layout of :mod:`forcelabel.dynamics`. MuJoCo quaternions are ``(w, x, y, z)``.

Model additions to the exported MJCF (done here by post-processing its XML; the inertials are
untouched): a floor plane at z = 0; per foot two flat 1 cm strips on the ankle segment whose
bottom corners are the four default sole candidate points (heels, balls;
:mod:`forcelabel.contact_points`; :func:`foot_boxes`) and a box on the toe segment whose
bottom face contains the toe-tip point, all massless; explicit
contact pairs floor–foot boxes (friction 1.0) and floor–object (friction 0.2) and no other
contact; three motors per ball joint (gear = unit axis, unlimited), none on the free joint;
for the seat (``i``, ``j``) a world box geom and a 2 cm massless sphere on the pelvis at each
buttock candidate and on each thigh at the thigh-back candidate, its bottom on the seat top
right below the candidate in the seated pose (:func:`seat_spec`), with pairs seat–sphere
(friction 1.0); for box scenarios a free box body and two ``weld`` equality constraints
(wrist ↔ box, anchored
at the palm-centre candidate point). Time step 1/600 s, Euler integrator (there is no damping
to treat implicitly), dense constraint Jacobians, pyramidal friction cones, stiff soft
contacts (``solref = (0.01, 1)``, ``solimp = (0.95, 0.99, 1 mm)``: about 0.2 mm of penetration
under half the body weight per foot); welds ``solref = (0.005, 1)``.

Control (per physics step, a whole-body inverse-dynamics controller,
:class:`WholeBodyController`): desired accelerations ``q̈* = q̈_ref + Kp (q_ref ⊖ q) + Kd
(q̇_ref − q̇)`` of all joints, the pelvis (low gains: it can only be moved through the feet)
and the box; then one equality-constrained least-squares problem in ``(q̈, λ)``: the unactuated
rows of ``M q̈ + h = Sᵀτ + Φ λ + Q`` (pelvis, box) hold, the supporting feet and the welds do
not accelerate (rigid-contact model, ``J q̈ = −J̇ q̇``, with damping and, for welds, drift
feedback), and ``λ`` is pulled towards centred pressure under each foot, no horizontal internal
force, no squeeze of the box and a COM-dependent split of the weight between the feet (weak
mid-stance, strong when one foot is to be unloaded). Seated (``i``, ``j``) the pelvis is
support too: its buttock midpoint does not move and it does not turn except in pitch about the
line through the two buttock points (two point contacts carry no moment about it; a 5-row
wrench multiplier), each thigh gets a force multiplier at its thigh candidate (no constraint of
its own: the pelvis and the feet already fix its height), and the statically indeterminate
seat/feet split is pulled to the feet carrying 0.6 × the lever-rule share of the COM between
the buttocks and the feet (:class:`Gains` ``seat_feet_lever``); the pitch balance then sets the
buttocks' and thighs' shares. In ``d``, ``e`` and ``h`` the floor's force on
the box is not a constraint but a modelled force ``Q``: the box's weight and Coulomb friction
``μ m g`` against the planned slide, at the centre of pressure that balances the push's moment
(``μ h`` ahead of the bottom centre, ``h`` the hands' height; a bilateral box–floor constraint
made the box lift off and rock). ``τ = (M q̈ + h − Φ λ − Q)`` on the ball-joint rows goes to
the motors; MuJoCo then finds every contact and weld force itself. A foot the plan puts down
again counts as support once at least three corners of its sole strips touch. The references
come from a damped Gauss–Newton IK (flat feet on the floor or lifted, COM of human + box over
the support, pelvis height and orientation, palm poses on the box, body points on targets
(the seated buttocks), a posture prior, time-varying and strong on chosen joints in ``f``
(arms) and ``i``/``j`` (spine)) solved at
60 Hz and splined in the tangent space; the box in ``d``/``e``/``h`` and a foot put back down are
planned 0.3 mm into the floor so that they press. Each step runs ``mj_step1``, the controller,
``mj_fwdActuation/Acceleration/Constraint``, ``mj_rnePostConstraint`` (for ``cacc``), the
recording, then ``mj_Euler`` — what ``mj_step`` does, with the recording in between.

Recording rate: 30 fps by default; any 600 Hz / K, K = 1..20 physics steps per frame (30, 40,
50, 60, 75, 100, 120, 150, 200, 300, 600 fps) with ``fps_hz`` / ``--fps`` (issue #14); the
simulation itself does not depend on it, and :func:`record_at` gives one run at several rates.

Truth, per recorded frame k at ``t_k = k / fps`` (the pose in ``seq.npz`` is the state at
``t_k``): every force is the **triangle-weighted average** over the physics steps within
±1/fps of ``t_k`` (weights ``1 − |t − t_k|·fps``, normalised). This is the average that the
central second difference of positions at that rate sees: with MuJoCo's semi-implicit Euler,
``x_{k+1} − 2x_k + x_{k−1} = h² · (triangle average of ẍ)`` holds exactly for every generalized
coordinate integrated linearly (e.g. the pelvis position), so an estimate from the recorded
frames is comparable to it. ``*_instant`` keys hold the value at the step of ``t_k`` itself.
Signs: every force is the force **on** the body named first (``ground_force``: floor on
human; ``object_force``: object on human; ``box_floor_force``: floor on box;
``box_hand_force``: human on box), world frame, N; moments about the world origin, N·m. They
are read from MuJoCo's constraint rows (``efc_J``, ``efc_force``): the generalized force
``J_gᵀ f_g`` of a group of rows, on the free joint's linear dofs, is the total force on that
free body (its Jacobian there is the identity for every point of the body), and on the angular
dofs the moment about the joint origin.

Self-check (:func:`newton_check`): ``m (a_com − g) = ground_force + object_force (+
seat_force)`` for the
human and ``m_box (a_box − g) = box_hand_force + box_floor_force`` for the box, with ``a_com``
and ``a_box`` from MuJoCo's own ``cacc`` (``mj_rnePostConstraint``) at the physics rate,
averaged with the same weights; and (:func:`kinematic_check`) the same law with the COM
acceleration taken from the written 30 fps poses through the labeller's own Pinocchio body.
"""

from __future__ import annotations

import argparse
import time
import xml.etree.ElementTree as ET
from dataclasses import dataclass, field, fields, replace
from pathlib import Path

import mujoco
import numpy as np
from scipy.interpolate import CubicSpline
from scipy.spatial.transform import Rotation

from forcelabel.body import Body, build_body
from forcelabel.mjcf import export_mjcf, mujoco_addresses
from forcelabel.rest_frame import Y_UP_TO_Z_UP
from forcelabel.sequence import validate_sequence
from forcelabel.skeleton import JOINT_NAMES, NUM_JOINTS
from pipelines.synthetic import random_smooth_motion, write_npz

PHYSICS_DT_S = 1.0 / 600.0
"""Physics time step, s."""
FPS_HZ = 30.0
"""Recording rate, frames per second."""
STEPS_PER_FRAME = 20
"""Physics steps per recorded frame at :data:`FPS_HZ` (``1 / (FPS_HZ · PHYSICS_DT_S)``); the
most of any recording rate (the simulation runs this far past the last frame)."""
SETTLE_S = 1.0
"""Time the body stands still under control before the first recorded frame, s."""
IK_RATE_HZ = 60.0
"""Rate at which the reference IK is solved before splining, 1/s."""

SCENARIOS = ("a", "b", "c", "d", "e", "f", "g", "h", "i", "j")
DEFAULT_DURATION_S = {
    "a": 5.0, "b": 5.5, "c": 5.0, "d": 6.0, "e": 6.0, "f": 5.0, "g": 5.0, "h": 6.0,
    "i": 6.0, "j": 6.0,
}  # fmt: skip
"""Default recorded length of each scenario, s."""
MIN_DURATION_S = {
    "a": 2.0, "b": 5.0, "c": 2.0, "d": 4.5, "e": 4.5, "f": 2.0, "g": 2.0, "h": 4.5,
    "i": 2.0, "j": 2.0,
}  # fmt: skip
"""Shortest length each scenario's (time-scaled) plan stays slow enough to balance, s."""
SCENARIO_NAMES = {
    "a": "squat_sway",
    "b": "single_support",
    "c": "box_lift",
    "d": "box_push",
    "e": "box_drag",
    "f": "arm_swing",
    "g": "box_lift_palms",
    "h": "tall_box_push",
    "i": "seated_lean",
    "j": "seated_lean_voxels",
}

FOOT_FRICTION = 1.0
"""Coulomb friction of the feet on the floor."""
CONTACT_SOLREF = (0.01, 1.0)
"""MuJoCo ``solref`` (time constant s, damping ratio) of the foot–floor pairs."""
CONTACT_SOLIMP = (0.95, 0.99, 0.001, 0.5, 2.0)
"""MuJoCo ``solimp`` of every contact pair."""
BOX_CONTACT_SOLREF = (0.01, 1.0)
"""``solref`` of the box–floor pair."""
WELD_SOLREF = (0.005, 1.0)
"""``solref`` of the hand–box welds (stiff)."""
FOOT_BOX_HALF_THICKNESS_M = 0.005
"""Half-thickness of the foot collision boxes, m (their bottom faces are the soles)."""

SIDES = ("left", "right")
ANKLE = {"left": 7, "right": 8}
WRIST = {"left": 20, "right": 21}


# --------------------------------------------------------------------------------------------
# Body and model
# --------------------------------------------------------------------------------------------


SIM_REST_AXES = np.eye(3)
"""The simulated body's left, up, forward in its rest frame: SMPL's x, y, z exactly (the body
is defined there). The labeller infers them from the skeleton instead
(:mod:`forcelabel.rest_frame`): 0.41° from these for the nominal skeleton, so its default
body and points are this body's turned by that much."""


@dataclass(frozen=True)
class Person:
    """The simulated person: total mass ``mass_kg`` (kg), the nominal skeleton scaled by
    ``scale`` (every rest offset; 1 = the nominal 1.7-1.8 m), de Leva's segment tables of
    ``gender`` (``"male"``, ``"female"``). The default is the 75 kg male of the table."""

    mass_kg: float = 75.0
    scale: float = 1.0
    gender: str = "male"

    def suffix(self) -> str:
        """A simulation folder's suffix: ``""`` for the default person, else e.g.
        ``"_58kg_x0.93_female"`` (only what differs)."""
        default, parts = Person(), []
        if self.mass_kg != default.mass_kg:
            parts.append(f"{self.mass_kg:g}kg")
        if self.scale != default.scale:
            parts.append(f"x{self.scale:g}")
        if self.gender != default.gender:
            parts.append(self.gender)
        return "".join(f"_{part}" for part in parts)


def parse_person(settings) -> Person:
    """:class:`Person` with ``NAME=VALUE`` texts (``mass_kg=58``, ``scale=0.93``,
    ``gender=female``) over the defaults; a ValueError names what is wrong."""
    values: dict = {}
    for text, name, value in _name_values(settings, "person", {f.name for f in fields(Person)}):
        if name == "gender":
            if value not in ("male", "female"):
                raise ValueError(f"person {text!r}: gender must be male or female")
            values[name] = value
        elif not _number("person", text, value) > 0.0:
            raise ValueError(f"person {text!r}: must be > 0")
        else:
            values[name] = float(value)
    return replace(Person(), **values)


def nominal_body(person: Person = Person()) -> Body:
    """The synthetic pipeline's body of ``person`` (default: the nominal 75 kg male): de Leva
    segments and the default candidate points on SMPL's exact axes (:data:`SIM_REST_AXES`)."""
    from forcelabel.anthropometry import de_leva_segments
    from forcelabel.body import build_model
    from forcelabel.contact_points import default_hand_points, default_scene_points

    arrays = random_smooth_motion(2)
    arrays["rest_offsets"] = person.scale * np.asarray(arrays["rest_offsets"], dtype=float)
    arrays["body_mass"], arrays["gender"] = np.array(person.mass_kg), np.array(person.gender)
    seq = validate_sequence(arrays, "simulate_nominal")
    off = np.asarray(seq.rest_offsets_m, dtype=float)
    segments = de_leva_segments(off, seq.body_mass_kg, seq.gender, rest_axes=SIM_REST_AXES)
    return Body(
        build_model(off, segments, seq.gravity_mps2),
        off,
        segments,
        default_scene_points(off, rest_axes=SIM_REST_AXES),
        default_hand_points(off, rest_axes=SIM_REST_AXES),
    )


@dataclass(frozen=True)
class BoxSpec:
    """A uniform solid box object.

    Attributes
    ----------
    half_size_m : (3,) m, half extents along the box axes (box frame = world axes at rest,
        origin at the geometric centre).
    mass_kg : kg, total.
    floor_friction : Coulomb friction of the box on the floor.
    weight_kg : kg of ``mass_kg`` concentrated in a point weight inside the box (0: the box
        is a uniform solid); the rest is spread uniformly.
    weight_pos_m : (3,) m, box frame, where that point weight sits.
    """

    half_size_m: tuple[float, float, float]
    mass_kg: float
    floor_friction: float = 0.2
    weight_kg: float = 0.0
    weight_pos_m: tuple[float, float, float] = (0.0, 0.0, 0.0)

    @property
    def com_m(self) -> np.ndarray:
        """(3,) m, box frame: the centre of mass (0 for a uniform box)."""
        return self.weight_kg / self.mass_kg * np.asarray(self.weight_pos_m, dtype=float)

    @property
    def inertia_kgm2(self) -> np.ndarray:
        """(3, 3) kg·m², about the COM, box axes."""
        a, b, c = (2.0 * np.asarray(self.half_size_m)) ** 2
        if self.weight_kg == 0.0:
            return self.mass_kg / 12.0 * np.diag([b + c, a + c, a + b])
        m_s = self.mass_kg - self.weight_kg
        com = self.com_m

        def point(m, r):  # inertia of a point mass m at r from the COM
            return m * (r @ r * np.eye(3) - np.outer(r, r))

        uniform = m_s / 12.0 * np.diag([b + c, a + c, a + b])
        w = np.asarray(self.weight_pos_m, dtype=float)
        return uniform + point(m_s, -com) + point(self.weight_kg, w - com)

    def mesh(self) -> tuple[np.ndarray, np.ndarray]:
        """Closed triangle mesh ``(verts (8, 3) m, faces (12, 3) int)``, box frame, centred
        at 0 (the COM unless the box is weighted).

        Faces are wound counter-clockwise seen from outside (outward normals).
        """
        hx, hy, hz = self.half_size_m
        signs = np.array([[x, y, z] for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)])
        verts = signs * np.array([hx, hy, hz])
        faces = np.array(
            [
                [0, 1, 3], [0, 3, 2],  # -x
                [4, 6, 7], [4, 7, 5],  # +x
                [0, 4, 5], [0, 5, 1],  # -y
                [2, 3, 7], [2, 7, 6],  # +y
                [0, 2, 6], [0, 6, 4],  # -z
                [1, 5, 7], [1, 7, 3],  # +z
            ],
            dtype=np.int64,
        )  # fmt: skip
        return verts, faces


BOX_C = BoxSpec((0.15, 0.15, 0.15), 4.0)
"""Scenario ``c``: a 0.3 m cube of 4 kg."""
BOX_D = BoxSpec((0.2, 0.25, 0.45), 8.0, floor_friction=0.2)
"""Scenarios ``d``, ``e``: a 0.4 × 0.5 × 0.9 m box of 8 kg that slides on the floor (deep
enough that a push at the hands' height does not tip it: the floor's centre of pressure moves
μ · 0.76 m = 0.15 m forward of 0.25 m)."""
BOX_G = BoxSpec((0.15, 0.15, 0.15), 6.0, weight_kg=3.0, weight_pos_m=(0.0, -0.12, 0.0))
"""Scenario ``g``: a 0.3 m cube of 6 kg, half of it a point weight 12 cm forward of the centre,
so that its COM is 6 cm forward (−y) of the box frame's origin."""
BOX_H = BoxSpec((0.2, 0.2, 0.5), 20.0, floor_friction=0.15)
"""Scenario ``h``: a 0.4 × 0.4 × 1.0 m box of 20 kg pushed over the floor by its back face high
up (at 0.88 m the floor's centre of pressure moves μ · 0.88 m = 0.13 m forward, inside the
0.2 m half depth: it does not tip)."""
SEAT_VOXEL_M = 0.02
"""Scenario ``j``: voxel edge of the seat's occupancy grid, m."""
SEAT_LEAN_RAD = np.radians(20.0)
"""Scenarios ``i``, ``j``: amplitude of the forward/backward trunk lean, rad."""
SEAT_FRICTION = 1.0
"""Coulomb friction of the seat contacts (buttocks, thighs)."""
SEAT_SPHERE_RADIUS_M = 0.02
"""Radius of the seat collision spheres on the pelvis and thighs, m."""
SEAT_PELVIS_TILT_RAD = np.radians(15.0)
"""Scenarios ``i``, ``j``: backward tilt of the seated pelvis, rad."""
SEAT_HIP_RAD = np.radians(99.5)
"""Scenarios ``i``, ``j``: thigh flexion from the vertical in the seated posture (the thighs
rise slightly towards the knees so that the buttock and thigh candidates share a height
within ±1.2 mm; the skeleton is not exactly symmetric), rad."""
SEAT_PARTS = ("left_buttock", "right_buttock", "left_thigh_back", "right_thigh_back")
"""The default scene candidate points that rest on the seat (a collision sphere each)."""
SEAT_SEGMENT = {"left_buttock": 0, "right_buttock": 0, "left_thigh_back": 1,
                "right_thigh_back": 2}  # fmt: skip


@dataclass(frozen=True)
class SeatSpec:
    """A static box seat standing on the floor (world frame) and its collision spheres.

    Attributes
    ----------
    center_m : (3,) m, centre of the seat box (world axes).
    half_size_m : (3,) m, half extents (its top is the seat surface).
    spheres : per part of :data:`SEAT_PARTS`, the sphere centre (3,) m in its segment's frame
        (the candidate point lifted by the radius along the segment's seated "up").
    """

    center_m: np.ndarray
    half_size_m: np.ndarray
    spheres: dict

    @property
    def top_z_m(self) -> float:
        return float(self.center_m[2] + self.half_size_m[2])

    def mesh(self) -> tuple[np.ndarray, np.ndarray]:
        """Closed triangle mesh ``(verts (8, 3), faces (12, 3))`` of the seat, world frame."""
        verts, faces = BoxSpec(tuple(self.half_size_m), 1.0).mesh()
        return verts + self.center_m, faces

    def voxels(self, size_m: float = SEAT_VOXEL_M) -> tuple[np.ndarray, np.ndarray]:
        """``(occupancy (Nx, Ny, Nz) bool, origin (3,) m)`` of the seat at edge ``size_m``:
        the box rounded to whole voxels, centred horizontally, the grid's top face on the
        seat's top (the surface the body rests on)."""
        n = np.maximum(np.round(2.0 * self.half_size_m / size_m).astype(int), 1)
        origin = self.center_m - 0.5 * n * size_m
        origin[2] = self.top_z_m - n[2] * size_m
        return np.ones(tuple(n), dtype=bool), origin


PALM_RECT_HALF_M = (0.04, 0.03)
"""Scenario ``g``: half extents of the palm contact rectangle, along the fingers (rest x) and
across the palm (rest z), m."""


@dataclass(frozen=True)
class FootBox:
    """A foot collision box in its segment's frame (rest axes, relative to the joint).

    Attributes
    ----------
    segment : SMPL joint index of the segment (7, 8 ankles; 10, 11 toes).
    pos_m : (3,) m, box centre.
    rot : (3, 3), box axes in the segment frame (columns: lateral-ish x, up, forward).
    half_size_m : (3,) m.
    sole_m : (3,) m, centre of the bottom face (the sole reference point).
    """

    segment: int
    pos_m: np.ndarray
    rot: np.ndarray
    half_size_m: np.ndarray
    sole_m: np.ndarray


SOLE_STRIP_LENGTH_M = 0.01
"""Heel and ball collision boxes are strips this long (along the foot), m."""


def _sole_geometry(body: Body, side: str):
    """Sole plane of ``side``: points (4, 3) heel medial/lateral, ball medial/lateral in the
    ankle frame, the sole axes R (3, 3) (columns: x_rest, up, forward) and the points in them."""
    pts = body.scene_points
    by_name = {n: (j, o) for n, j, o in zip(pts.names, pts.joint, pts.offset_m)}
    names = [f"{side}_{p}" for p in ("heel_medial", "heel_lateral", "ball_medial", "ball_lateral")]
    assert all(by_name[n][0] == ANKLE[side] for n in names)
    P = np.array([by_name[n][1] for n in names])
    e_x = np.array([1.0, 0.0, 0.0])
    fwd = 0.5 * (P[2] + P[3]) - 0.5 * (P[0] + P[1])
    fwd -= e_x * (fwd @ e_x)
    fwd /= np.linalg.norm(fwd)
    up = np.cross(fwd, e_x)
    R = np.column_stack([e_x, up, fwd])
    return P, R, P @ R


def sole_frames(body: Body) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """Per side the sole reference frame on the ankle segment: ``(p (3,) m, R (3, 3))``.

    ``p`` is the area centroid of the quadrilateral of the four sole candidate points (heel
    and ball, medial and lateral), in their common plane (each heel/ball pair shares a height,
    so the four are coplanar); ``R`` has columns (rest x, sole normal up, forward). The IK
    puts this frame flat on the floor, the controller holds it still while the foot supports
    and centres the pressure on it.
    """
    out = {}
    for side in SIDES:
        _, R, u = _sole_geometry(body, side)
        poly = u[[0, 2, 3, 1]][:, [0, 2]]  # heel medial, ball medial, ball lateral, heel lateral
        x, z = poly[:, 0], poly[:, 1]
        cross = x * np.roll(z, -1) - np.roll(x, -1) * z
        area = 0.5 * cross.sum()
        cx = ((x + np.roll(x, -1)) * cross).sum() / (6.0 * area)
        cz = ((z + np.roll(z, -1)) * cross).sum() / (6.0 * area)
        out[side] = (R @ np.array([cx, u[:, 1].mean(), cz]), R)
    return out


def foot_boxes(body: Body) -> dict[str, FootBox]:
    """Collision boxes of the feet, keyed ``{side}_heel``, ``{side}_ball``, ``{side}_toe``.

    Heel and ball boxes are thin strips on the ankle segment whose bottom faces lie in the
    sole plane: the heel strip's rear bottom edge runs from the medial to the lateral heel
    candidate point, the ball strip's front bottom edge from the medial to the lateral ball
    point, so those four points are box corners and the support polygon of a flat foot is the
    convex hull of the candidate points (a 30 fps labeller using those points can represent
    every centre of pressure the simulation produces). The toe box is axis-aligned in the toe
    frame, its bottom face at the toe-tip point's height, spanning the ball width from the toe
    joint to the tip (it touches only when the heel rises).
    """
    pts = body.scene_points
    by_name = {n: (j, o) for n, j, o in zip(pts.names, pts.joint, pts.offset_m)}
    h = FOOT_BOX_HALF_THICKNESS_M
    w = SOLE_STRIP_LENGTH_M
    out = {}
    for side in SIDES:
        P, R, u = _sole_geometry(body, side)
        y = u[:, 1].mean()
        for name, (i, j), z_lo, z_hi in (
            ("heel", (0, 1), u[0, 2], u[0, 2] + w),
            ("ball", (2, 3), u[2, 2] - w, u[2, 2]),
        ):
            x_lo, x_hi = sorted((u[i, 0], u[j, 0]))
            center_u = np.array([0.5 * (x_lo + x_hi), y + h, 0.5 * (z_lo + z_hi)])
            half = np.array([0.5 * (x_hi - x_lo), h, 0.5 * (z_hi - z_lo)])
            sole_u = center_u - np.array([0.0, h, 0.0])
            out[f"{side}_{name}"] = FootBox(ANKLE[side], R @ center_u, R, half, R @ sole_u)
        toe_j, toe_off = by_name[f"{side}_toe"]
        ball_halfwidth = 0.5 * abs(u[3, 0] - u[2, 0])
        half = np.array([ball_halfwidth, h, 0.5 * toe_off[2]])
        center = np.array([0.0, toe_off[1] + h, 0.5 * toe_off[2]])
        out[f"{side}_toe"] = FootBox(
            int(toe_j), center, np.eye(3), half, center - np.array([0.0, h, 0.0])
        )
    return out


def _vec(x) -> str:
    return " ".join(f"{float(v):.17g}" for v in np.ravel(x))


def _quat_wxyz(R: np.ndarray) -> np.ndarray:
    x, y, z, w = Rotation.from_matrix(R).as_quat()
    return np.array([w, x, y, z])


@dataclass
class SimModel:
    """The compiled simulation model and the indices the runs need.

    Attributes
    ----------
    xml : the MJCF text.
    model : mujoco.MjModel.
    body : the forcelabel body it was built from.
    box : the object, or None.
    qposadr, dofadr : (24,) addresses of each SMPL joint (free joint first).
    human_dofs : slice of the human's 75 dofs in ``qvel``.
    box_dofs, box_qpos : slices of the box free joint in ``qvel`` / ``qpos`` (None: no box).
    foot_geoms : per side, the geom ids of that foot's collision boxes (heel, ball, toe).
    box_geom : geom id of the box, or -1.
    weld_ids : per side, the equality id of that hand's weld (box scenarios).
    body_ids : per SMPL joint, the MuJoCo body id.
    box_body : MuJoCo body id of the box, or -1.
    feet : the foot boxes (:func:`foot_boxes`).
    soles : per side the sole reference frame on the ankle segment (:func:`sole_frames`).
    seat : the static seat (scenarios i, j), or None; seat_geom its geom id (-1: none);
        seat_part_geoms : per :data:`SEAT_PARTS` name, the geom id of its sphere.
    gender : the de Leva table the body's segments come from (:class:`Person`), written as
        the ``seq.npz``'s ``gender``.
    """

    xml: str
    model: mujoco.MjModel
    body: Body
    box: BoxSpec | None
    qposadr: np.ndarray
    dofadr: np.ndarray
    human_dofs: slice
    box_dofs: slice | None
    box_qpos: slice | None
    foot_geoms: dict[str, list[int]]
    box_geom: int
    weld_ids: dict[str, int]
    body_ids: np.ndarray
    box_body: int
    feet: dict[str, FootBox]
    soles: dict[str, tuple[np.ndarray, np.ndarray]]
    seat: SeatSpec | None = None
    seat_geom: int = -1
    seat_part_geoms: dict = field(default_factory=dict)
    gender: str = "male"

    @property
    def joint_dofs(self) -> np.ndarray:
        """(69,) ``qvel`` indices of SMPL joints 1..23 × 3 in label order (= motor order)."""
        return (self.dofadr[1:, None] + np.arange(3)[None, :]).ravel()

    @property
    def human_mass_kg(self) -> float:
        return float(np.sum(self.model.body_subtreemass[self.body_ids[0]]))


def palm_offset(body: Body, side: str) -> np.ndarray:
    """Palm-centre candidate point of ``side`` (3,) m, wrist frame (the weld anchor)."""
    pts = body.hand_points
    i = pts.names.index(f"{side}_palm")
    assert pts.joint[i] == WRIST[side]
    return np.asarray(pts.offset_m[i], dtype=float)


def palm_rectangle(body: Body, side: str, half_m=PALM_RECT_HALF_M) -> np.ndarray:
    """(4, 3) m, wrist frame: corners of a rectangle in the palm plane around the palm-centre
    point (the plane through it normal to the wrist's rest y axis, the palm's normal in the
    T-pose), ``±half_m[0]`` along rest x (the fingers) and ``±half_m[1]`` along rest z."""
    p = palm_offset(body, side)
    a, b = half_m
    return np.array([p + np.array([sx * a, 0.0, sz * b]) for sx in (-1, 1) for sz in (-1, 1)])


def build_sim_model(
    body: Body, box: BoxSpec | None = None, seat: SeatSpec | None = None, gender: str = "male"
) -> SimModel:
    """Compile the simulation model of ``body`` (its segments from de Leva's ``gender``
    table; and optionally a welded box, or a static seat with collision spheres at the
    buttock and thigh candidates); see module doc."""
    root = ET.fromstring(export_mjcf(body, timestep_s=PHYSICS_DT_S))
    option = root.find("option")
    option.set("integrator", "Euler")
    option.set("jacobian", "dense")
    option.set("cone", "pyramidal")
    world = root.find("worldbody")
    floor = ET.Element(
        "geom",
        {"name": "floor", "type": "plane", "size": "0 0 1", "contype": "0", "conaffinity": "0"},
    )
    world.insert(0, floor)
    bodies = {b.get("name"): b for b in root.iter("body")}
    feet = foot_boxes(body)
    for name, fb in feet.items():
        ET.SubElement(
            bodies[JOINT_NAMES[fb.segment]],
            "geom",
            {
                "name": f"foot_{name}",
                "type": "box",
                "size": _vec(fb.half_size_m),
                "pos": _vec(fb.pos_m),
                "quat": _vec(_quat_wxyz(fb.rot)),
                "contype": "0",
                "conaffinity": "0",
                "mass": "0",
                "rgba": "0.8 0.4 0.2 1",
            },
        )
    contact = ET.SubElement(root, "contact")
    pair_common = {
        "condim": "3",
        "solref": _vec(CONTACT_SOLREF),
        "solimp": _vec(CONTACT_SOLIMP),
    }
    for name in feet:
        ET.SubElement(
            contact,
            "pair",
            {
                "geom1": "floor",
                "geom2": f"foot_{name}",
                "friction": f"{FOOT_FRICTION} {FOOT_FRICTION} 0.005 0.0001 0.0001",
                **pair_common,
            },
        )
    if seat is not None:
        ET.SubElement(
            world,
            "geom",
            {"name": "seat", "type": "box", "size": _vec(seat.half_size_m),
             "pos": _vec(seat.center_m), "contype": "0", "conaffinity": "0",
             "rgba": "0.5 0.5 0.5 1"},
        )  # fmt: skip
        for part in SEAT_PARTS:
            ET.SubElement(
                bodies[JOINT_NAMES[SEAT_SEGMENT[part]]],
                "geom",
                {"name": f"seat_{part}", "type": "sphere", "size": f"{SEAT_SPHERE_RADIUS_M}",
                 "pos": _vec(seat.spheres[part]), "contype": "0", "conaffinity": "0",
                 "mass": "0", "rgba": "0.8 0.4 0.2 1"},
            )  # fmt: skip
            ET.SubElement(
                contact,
                "pair",
                {"geom1": "seat", "geom2": f"seat_{part}",
                 "friction": f"{SEAT_FRICTION} {SEAT_FRICTION} 0.005 0.0001 0.0001",
                 **pair_common},
            )  # fmt: skip
    if box is not None:
        bbody = ET.SubElement(world, "body", {"name": "box", "pos": "0 0 2"})
        ET.SubElement(bbody, "freejoint", {"name": "box"})
        ET.SubElement(
            bbody,
            "inertial",
            {
                "pos": "0 0 0" if box.weight_kg == 0.0 else _vec(box.com_m),
                "mass": f"{box.mass_kg:.17g}",
                "diaginertia": _vec(np.diag(box.inertia_kgm2)),
            },
        )
        ET.SubElement(
            bbody,
            "geom",
            {
                "name": "box",
                "type": "box",
                "size": _vec(box.half_size_m),
                "contype": "0",
                "conaffinity": "0",
                "mass": "0",
                "rgba": "0.3 0.5 0.8 0.6",
            },
        )
        mu = box.floor_friction
        ET.SubElement(
            contact,
            "pair",
            {"geom1": "floor", "geom2": "box", "friction": f"{mu} {mu} 0.005 0.0001 0.0001",
             **pair_common,
                "solref": _vec(BOX_CONTACT_SOLREF)},
        )  # fmt: skip
        equality = ET.SubElement(root, "equality")
        for side in SIDES:
            ET.SubElement(
                equality,
                "weld",
                {
                    "name": f"weld_{side}",
                    "body1": JOINT_NAMES[WRIST[side]],
                    "body2": "box",
                    "solref": _vec(WELD_SOLREF),
                    "solimp": "0.95 0.99 0.001 0.5 2",
                },
            )
    actuator = ET.SubElement(root, "actuator")
    for j in range(1, NUM_JOINTS):
        for axis in range(3):
            gear = np.zeros(6)
            gear[axis] = 1.0
            ET.SubElement(
                actuator,
                "motor",
                {"name": f"{JOINT_NAMES[j]}_{'xyz'[axis]}", "joint": JOINT_NAMES[j],
                 "gear": _vec(gear)},
            )  # fmt: skip
    xml = ET.tostring(root, encoding="unicode")
    model = mujoco.MjModel.from_xml_string(xml)
    qposadr, dofadr = mujoco_addresses(model)
    assert dofadr[0] == 0 and qposadr[0] == 0, "the pelvis must be the first tree"
    body_ids = np.array([model.body(n).id for n in JOINT_NAMES])
    foot_geoms = {
        side: [model.geom(f"foot_{side}_{part}").id for part in ("heel", "ball", "toe")]
        for side in SIDES
    }
    box_dofs = box_qpos = None
    box_geom = box_body = -1
    weld_ids = {}
    if box is not None:
        jid = model.joint("box").id
        box_dofs = slice(model.jnt_dofadr[jid], model.jnt_dofadr[jid] + 6)
        box_qpos = slice(model.jnt_qposadr[jid], model.jnt_qposadr[jid] + 7)
        box_geom = model.geom("box").id
        box_body = model.body("box").id
        weld_ids = {side: model.equality(f"weld_{side}").id for side in SIDES}
    # motors: ctrl[3 (j-1) + axis] is the torque on dof dofadr[j] + axis
    assert model.nu == 69
    sm = SimModel(
        xml, model, body, box, qposadr, dofadr, slice(0, 75), box_dofs, box_qpos, foot_geoms,
        box_geom, weld_ids, body_ids, box_body, feet, sole_frames(body), gender=gender,
    )  # fmt: skip
    if seat is not None:
        sm.seat = seat
        sm.seat_geom = model.geom("seat").id
        sm.seat_part_geoms = {p: model.geom(f"seat_{p}").id for p in SEAT_PARTS}
    return sm


# --------------------------------------------------------------------------------------------
# Kinematic helpers
# --------------------------------------------------------------------------------------------


def _rotvec(R: np.ndarray) -> np.ndarray:
    """Rotation vector (3,) rad of a rotation matrix (3, 3) (MuJoCo's, faster than SciPy's)."""
    quat = np.zeros(4)
    mujoco.mju_mat2Quat(quat, np.ascontiguousarray(R, dtype=float).ravel())
    out = np.zeros(3)
    mujoco.mju_quat2Vel(out, quat, 1.0)
    return out


def _yaw_only(R_foot: np.ndarray) -> np.ndarray:
    """The rotation with up = +z_W nearest to a foot box frame ``R_foot`` (columns x, up, fwd)."""
    fwd = R_foot[:, 2].copy()
    fwd[2] = 0.0
    fwd /= np.linalg.norm(fwd)
    up = np.array([0.0, 0.0, 1.0])
    return np.column_stack([np.cross(up, fwd), up, fwd])


def minjerk(t, t0: float, t1: float):
    """Minimum-jerk ramp 0 → 1 over ``[t0, t1]`` (zero velocity and acceleration at both ends)."""
    s = np.clip((np.asarray(t, dtype=float) - t0) / (t1 - t0), 0.0, 1.0)
    return s**3 * (10.0 - 15.0 * s + 6.0 * s**2)


class _Jac:
    """Preallocated point Jacobians of one model: ``J`` (6, nv) and ``J̇ q̇`` (6,)."""

    def __init__(self, model: mujoco.MjModel):
        self.model = model
        nv = model.nv
        self.jp = np.zeros((3, nv))
        self.jr = np.zeros((3, nv))
        self.djp = np.zeros((3, nv))
        self.djr = np.zeros((3, nv))

    def at(self, data, body: int, point: np.ndarray, with_dot: bool = False):
        """Jacobian of the body-fixed point at world ``point`` (rows: linear, angular; world)."""
        mujoco.mj_jac(self.model, data, self.jp, self.jr, point, body)
        J = np.vstack([self.jp, self.jr])
        if not with_dot:
            return J
        mujoco.mj_jacDot(self.model, data, self.djp, self.djr, point, body)
        return J, np.concatenate([self.djp @ data.qvel, self.djr @ data.qvel])


def _world_point(data, body: int, local: np.ndarray) -> np.ndarray:
    return data.xpos[body] + data.xmat[body].reshape(3, 3) @ local


def sole_pose(sm: SimModel, data, side: str) -> tuple[np.ndarray, np.ndarray]:
    """World position (3,) m and axes (3, 3) of the sole reference frame of ``side``."""
    p, R_sole = sm.soles[side]
    b = sm.body_ids[ANKLE[side]]
    R = data.xmat[b].reshape(3, 3)
    return data.xpos[b] + R @ p, R @ R_sole


# --------------------------------------------------------------------------------------------
# Reference motion: task targets → IK → splined joint trajectories
# --------------------------------------------------------------------------------------------


@dataclass
class Targets:
    """IK targets at one instant (world frame, m).

    feet : per side ``(p (3,), R (3, 3))`` of the sole reference frame (:func:`sole_frames`).
    com_xy : (2,) human COM (horizontal), or None (no COM task).
    pelvis_z : pelvis joint height, or None (no pelvis height task).
    pelvis_R : (3, 3) pelvis orientation.
    hands : per side ``(p, R)`` of the palm-centre point and the wrist axes (may be empty).
    box : ``(p, R)`` of the box frame (its geometric centre), or None.
    posture : (nq,) a time-varying posture prior replacing the scenario's, or None.
    posture_joints : SMPL joints whose posture-prior rotation is a strong task (weight
        ``IK_WEIGHTS["joint"]``) rather than the weak prior (e.g. swinging arms).
    points : body points with world targets, ``(segment, offset (3,) m in its frame,
        target (3,) m, axes)``, only the world axes in ``axes`` (e.g. ``(2,)``: height) count
        (weight ``IK_WEIGHTS["point"]``; e.g. the buttocks and thighs on a seat).
    """

    feet: dict
    com_xy: np.ndarray
    pelvis_z: float
    pelvis_R: np.ndarray
    hands: dict = field(default_factory=dict)
    box: tuple | None = None
    posture: np.ndarray | None = None
    posture_joints: tuple = ()
    points: tuple = ()


IK_WEIGHTS = {
    "foot_pos": 1e4,
    "foot_rot": 1e3,
    "com": 3e3,
    "pelvis_z": 1e4,
    "pelvis_rot": 1e2,
    "hand_pos": 1e4,
    "hand_rot": 1e2,
    "posture": 1e-2,
    "joint": 1e2,
    "point": 1e4,
}
"""Weights of the IK tasks (squared errors in m and rad)."""


def solve_ik(
    sm: SimModel, data, q: np.ndarray, tg: Targets, q_post: np.ndarray, iters: int = 30,
    tol: float = 1e-7,
) -> tuple[np.ndarray, float]:  # fmt: skip
    """Damped Gauss–Newton IK of the human from ``q`` (nq,); returns ``(q, max task error m)``.

    The box pose (when the model has one) is set to ``tg.box`` and not optimised.
    """
    m = sm.model
    jac = _Jac(m)
    hd = sm.human_dofs
    nvh = hd.stop - hd.start
    q = q.copy()
    if tg.box is not None:
        q[sm.box_qpos] = np.concatenate([tg.box[0], _quat_wxyz(tg.box[1])])
    W = IK_WEIGHTS
    pelvis = sm.body_ids[0]
    err_max = np.inf
    jcom = np.zeros((3, m.nv))
    rows, errs, weights = [], [], []

    def add(J, e, w):
        rows.append(J[:, hd])
        errs.append(e)
        weights.append(np.full(len(e), w))

    for _ in range(iters):
        data.qpos[:] = q
        mujoco.mj_kinematics(m, data)
        mujoco.mj_comPos(m, data)
        rows.clear()
        errs.clear()
        weights.clear()

        for side in SIDES:
            p, R = sole_pose(sm, data, side)
            J = jac.at(data, sm.body_ids[ANKLE[side]], p)
            pt, Rt = tg.feet[side]
            add(J[:3], pt - p, W["foot_pos"])
            add(J[3:], _rotvec(Rt @ R.T), W["foot_rot"])
        if tg.com_xy is not None:
            mujoco.mj_jacSubtreeCom(m, data, jcom, pelvis)
            add(jcom[:2], tg.com_xy - data.subtree_com[pelvis][:2], W["com"])
        J = jac.at(data, pelvis, data.xpos[pelvis])
        if tg.pelvis_z is not None:
            add(J[2:3], np.array([tg.pelvis_z - data.xpos[pelvis][2]]), W["pelvis_z"])
        add(J[3:], _rotvec(tg.pelvis_R @ data.xmat[pelvis].reshape(3, 3).T), W["pelvis_rot"])
        for side, (pt, Rt) in tg.hands.items():
            b = sm.body_ids[WRIST[side]]
            p = _world_point(data, b, palm_offset(sm.body, side))
            J = jac.at(data, b, p)
            add(J[:3], pt - p, W["hand_pos"])
            add(J[3:], _rotvec(Rt @ data.xmat[b].reshape(3, 3).T), W["hand_rot"])
        for seg, offset, target, axes in tg.points:
            b = sm.body_ids[seg]
            p = _world_point(data, b, offset)
            ax = list(axes)
            add(jac.at(data, b, p)[ax], (target - p)[ax], W["point"])
        dq_post = np.zeros(m.nv)
        post = q_post if tg.posture is None else tg.posture
        mujoco.mj_differentiatePos(m, dq_post, 1.0, q, post)
        J_all, e_all, w_all = np.vstack(rows), np.concatenate(errs), np.concatenate(weights)
        H = J_all.T @ (w_all[:, None] * J_all) + 1e-9 * np.eye(nvh)
        g = J_all.T @ (w_all * e_all)
        H[6:, 6:] += W["posture"] * np.eye(nvh - 6)
        g[6:] += W["posture"] * dq_post[hd][6:]
        for j in tg.posture_joints:  # strong joint-angle tasks (human dofs come first)
            dofs = np.arange(sm.dofadr[j], sm.dofadr[j] + 3)
            H[dofs, dofs] += W["joint"]
            g[dofs] += W["joint"] * dq_post[dofs]
        step = np.zeros(m.nv)
        step[hd] = np.linalg.solve(H, g)
        mujoco.mj_integratePos(m, q, step, 1.0)
        # position-type task errors (m) before this step
        lin = np.concatenate([e for e, w in zip(errs, weights) if w[0] >= W["com"]])
        err_max = float(np.abs(lin).max())
        if np.abs(step).max() < tol:
            break
    return q, float(err_max)


@dataclass
class Reference:
    """Reference trajectory at the physics rate (MuJoCo coordinates).

    t_s : (N,) s, physics step times (0 = first recorded frame; negative while settling).
    qpos : (N, nq); qvel, qacc : (N, nv) (tangent-space finite differences of the spline).
    support : (N, 2) bool, whether the controller treats the left / right foot as fixed.
    slide : (N, 2) the box's planned sliding direction on the floor (world xy) times a smooth
        0–1 ramp: the controller models the floor friction on the box as ``−μ N · slide``.
    ik_error_m : largest IK task error over the IK samples, m.
    """

    t_s: np.ndarray
    qpos: np.ndarray
    qvel: np.ndarray
    qacc: np.ndarray
    support: np.ndarray
    slide: np.ndarray
    ik_error_m: float


@dataclass
class Scenario:
    """One scenario: a duration, task targets as a function of time, and a foot schedule.

    targets : ``t → Targets`` on ``[0, duration_s]``.
    support : ``t → (left fixed, right fixed)``.
    posture : (nq,) posture prior for the IK (also its initial guess).
    box : the object, or None.
    weld : whether the box is welded to the hands.
    box_on_floor : whether the box rests / slides on the floor (scenarios d, e).
    slide : ``t → (2,)`` planned sliding direction of the box times a 0–1 ramp (zeros: none).
    hand_candidates : whether ``seq.npz`` carries explicit hand contact candidates (the palm
        rectangles of :func:`palm_rectangle`, 4 per palm).
    seat : whether the body sits on the model's seat (the controller treats the buttocks and
        thighs as support).
    """

    name: str
    duration_s: float
    targets: object
    support: object
    posture: np.ndarray
    box: BoxSpec | None
    weld: bool
    box_on_floor: bool
    description: str
    slide: object = lambda t: np.zeros(2)
    hand_candidates: bool = False
    seat: bool = False


def build_reference(sm: SimModel, sc: Scenario) -> Reference:
    """IK at :data:`IK_RATE_HZ` over the scenario, splined in the tangent space, at 600 Hz."""
    m = sm.model
    data = mujoco.MjData(m)
    D = sc.duration_s
    n_ik = int(np.ceil(D * IK_RATE_HZ)) + 1
    t_ik = np.linspace(0.0, D, n_ik)
    q = sc.posture.copy()
    q_ik = np.zeros((n_ik, m.nq))
    err = 0.0
    dq = np.zeros(m.nv)
    for i, t in enumerate(t_ik):
        if i >= 2:  # warm start: linear extrapolation in the tangent space
            mujoco.mj_differentiatePos(m, dq, 1.0, q_ik[i - 2], q_ik[i - 1])
            q = q_ik[i - 1].copy()
            mujoco.mj_integratePos(m, q, dq, 1.0)
        q, e = solve_ik(sm, data, q, sc.targets(t), sc.posture, iters=300 if i == 0 else 40)
        q_ik[i] = q
        err = max(err, e)
    base = q_ik[0].copy()
    delta = np.zeros((n_ik, m.nv))
    for i in range(n_ik):
        mujoco.mj_differentiatePos(m, delta[i], 1.0, base, q_ik[i])
    spline = CubicSpline(t_ik, delta, axis=0, bc_type="clamped")
    n_steps = int(round((SETTLE_S + D) / PHYSICS_DT_S)) + STEPS_PER_FRAME + 1
    t = -SETTLE_S + PHYSICS_DT_S * np.arange(-1, n_steps + 1)
    dl = spline(np.clip(t, 0.0, D))
    qs = np.zeros((len(t), m.nq))
    for i in range(len(t)):
        qs[i] = base
        mujoco.mj_integratePos(m, qs[i], dl[i], 1.0)
    dq = np.zeros((len(t) - 1, m.nv))
    for i in range(len(t) - 1):
        mujoco.mj_differentiatePos(m, dq[i], PHYSICS_DT_S, qs[i], qs[i + 1])
    qvel = 0.5 * (dq[:-1] + dq[1:])
    qacc = (dq[1:] - dq[:-1]) / PHYSICS_DT_S
    support = np.array([sc.support(ti) for ti in t[1:-1]], dtype=bool)
    slide = np.array([sc.slide(ti) for ti in t[1:-1]], dtype=float).reshape(-1, 2)
    return Reference(t[1:-1], qs[1:-1], qvel, qacc, support, slide, err)


# --------------------------------------------------------------------------------------------
# Scenarios
# --------------------------------------------------------------------------------------------

STANCE_KNEE_DROP_M = 0.03
"""The standing pelvis is this much lower than with straight legs (knees slightly bent), m."""
LANDING_PRELOAD_M = 0.0003
"""A lowered foot is put down this far into the floor (about the penetration under load), m."""
ARM_DOWN_RAD = 1.2
"""Shoulder rotation bringing the arms from the T-pose down along the body, rad."""
ARM_SWING_RAD = np.radians(60.0)
"""Scenario ``f``: shoulder fore-aft swing amplitude, rad."""
ARM_SWING_ELBOW_RAD = np.radians(40.0)
"""Scenario ``f``: largest elbow flexion (at the front of the swing), rad."""
ARM_SWING_HZ = 1.0
"""Scenario ``f``: swing frequency, Hz (not scaled with the duration)."""


@dataclass(frozen=True)
class Stance:
    """Standing geometry of the nominal posture (world, m).

    feet : per side the flat sole target ``(p, R)`` (z = 0).
    center : (2,) midpoint of the two sole centres (the double-support COM target).
    pelvis_z : standing pelvis height.
    pelvis_R : upright pelvis orientation (:data:`Y_UP_TO_Z_UP`).
    pelvis_y : pelvis y at rest, m.
    """

    feet: dict
    center: np.ndarray
    pelvis_z: float
    pelvis_R: np.ndarray
    pelvis_y: float


def rest_posture(sm: SimModel, arms_down: bool = True) -> np.ndarray:
    """(nq,) the upright rest pose, pelvis at the origin's vertical, arms down or in T-pose."""
    m = sm.model
    q = m.qpos0.copy()
    q[0:3] = 0.0
    q[3:7] = _quat_wxyz(Y_UP_TO_Z_UP)
    if arms_down:
        for j, angle in ((16, -ARM_DOWN_RAD), (17, ARM_DOWN_RAD)):
            a = sm.qposadr[j]
            q[a : a + 4] = _quat_wxyz(Rotation.from_rotvec([0.0, 0.0, angle]).as_matrix())
    return q


def stance(sm: SimModel) -> Stance:
    """Flat-foot standing geometry of the rest pose (soles put on the floor)."""
    m = sm.model
    data = mujoco.MjData(m)
    q = rest_posture(sm)
    data.qpos[:] = q
    mujoco.mj_kinematics(m, data)
    soles = {side: sole_pose(sm, data, side) for side in SIDES}
    lift = -min(p[2] for p, _ in soles.values())
    feet = {}
    for side, (p, R) in soles.items():
        feet[side] = (np.array([p[0], p[1], 0.0]), _yaw_only(R))
    center = 0.5 * (feet["left"][0][:2] + feet["right"][0][:2])
    return Stance(feet, center, lift - STANCE_KNEE_DROP_M, Y_UP_TO_Z_UP.copy(), 0.0)


def _scene_point(sm: SimModel, name: str) -> tuple[int, np.ndarray]:
    pts = sm.body.scene_points
    i = pts.names.index(name)
    return int(pts.joint[i]), np.asarray(pts.offset_m[i], dtype=float)


def seated_posture(sm: SimModel, lean_rad: float = 0.0) -> np.ndarray:
    """(nq,) the seated pose: pelvis tilted back by :data:`SEAT_PELVIS_TILT_RAD`, thighs at
    :data:`SEAT_HIP_RAD` from the vertical, shanks vertical, feet flat with their soles at
    z = 0, arms down, the trunk upright plus ``lean_rad`` forward (spread over the three
    spine joints); the pelvis joint above the world origin."""
    m = sm.model
    q = rest_posture(sm)
    tilt, hip = SEAT_PELVIS_TILT_RAD, SEAT_HIP_RAD

    def put(j, rotvec):
        a = sm.qposadr[j]
        q[a : a + 4] = _quat_wxyz(Rotation.from_rotvec(rotvec).as_matrix())

    q[3:7] = _quat_wxyz(Y_UP_TO_Z_UP @ Rotation.from_rotvec([-tilt, 0.0, 0.0]).as_matrix())
    for j in (1, 2):
        put(j, [-(hip - tilt), 0.0, 0.0])
    for j in (4, 5):
        put(j, [hip, 0.0, 0.0])
    for j in (3, 6, 9):
        put(j, [(tilt + lean_rad) / 3.0, 0.0, 0.0])
    data = mujoco.MjData(m)
    data.qpos[:] = q
    mujoco.mj_kinematics(m, data)
    q[2] = -min(sole_pose(sm, data, side)[0][2] for side in SIDES)
    return q


@dataclass(frozen=True)
class SeatedPose:
    """The seated reference pose (:func:`seated_pose`) and its IK targets.

    q : (nq,) configuration; feet : per side the flat sole target ``(p, R)`` (z = 0);
    buttocks : per side ``(segment, offset, world point (3,))`` of the buttock candidate;
    pelvis_R : (3, 3) pelvis orientation.
    """

    q: np.ndarray
    feet: dict
    buttocks: tuple
    pelvis_R: np.ndarray


def seated_pose(sm: SimModel) -> SeatedPose:
    """:func:`seated_posture` with both soles put flat on the floor by the IK (the skeleton is
    not exactly symmetric), the pelvis and its buttock candidates held where they are."""
    m = sm.model
    data = mujoco.MjData(m)
    q0 = seated_posture(sm)
    data.qpos[:] = q0
    mujoco.mj_kinematics(m, data)
    feet = {}
    for side in SIDES:
        p, R = sole_pose(sm, data, side)
        feet[side] = (np.array([p[0], p[1], 0.0]), _yaw_only(R))
    buttocks = []
    for part in SEAT_PARTS[:2]:
        j, o = _scene_point(sm, part)
        buttocks.append((j, o, _world_point(data, sm.body_ids[j], o)))
    pelvis_R = data.xmat[sm.body_ids[0]].reshape(3, 3).copy()
    tg = Targets(
        feet, None, None, pelvis_R, posture=q0, posture_joints=(3, 6, 9),
        points=tuple((j, o, p, (0, 1, 2)) for j, o, p in buttocks),
    )  # fmt: skip
    q, _ = solve_ik(sm, data, q0, tg, q0, iters=300)
    return SeatedPose(q, feet, tuple(buttocks), pelvis_R)


def seat_spec(sm: SimModel) -> SeatSpec:
    """The seat under the seated pose of ``sm`` (:func:`seated_pose`): its top at the buttock
    candidates' height, ±0.25 m wide, from 15 cm behind the buttocks to 10 cm short of the
    thigh candidates' front, standing on the floor; and the sphere centres, each sphere's
    bottom on the seat's top right below its candidate point (the thigh candidates sit within
    a few mm of the buttocks' height, :data:`SEAT_HIP_RAD`)."""
    m = sm.model
    data = mujoco.MjData(m)
    data.qpos[:] = seated_pose(sm).q
    mujoco.mj_kinematics(m, data)
    world = {}
    for part in SEAT_PARTS:
        j, o = _scene_point(sm, part)
        assert j == SEAT_SEGMENT[part]
        world[part] = _world_point(data, sm.body_ids[j], o)
    top = 0.5 * (world["left_buttock"][2] + world["right_buttock"][2])
    spheres = {}
    for part in SEAT_PARTS:
        j, o = _scene_point(sm, part)
        R = data.xmat[sm.body_ids[j]].reshape(3, 3)
        lift = top - world[part][2] + SEAT_SPHERE_RADIUS_M
        spheres[part] = o + R.T @ np.array([0.0, 0.0, lift])
    back = max(world["left_buttock"][1], world["right_buttock"][1]) + 0.15
    front = min(world["left_thigh_back"][1], world["right_thigh_back"][1]) - 0.10
    center = np.array([0.0, 0.5 * (back + front), 0.5 * top])
    half = np.array([0.25, 0.5 * (back - front), 0.5 * top])
    return SeatSpec(center, half, spheres)


# wrist axes holding a box by its ±x faces: fingers forward (−y_W), palms inwards, thumbs up
HAND_R = {
    "left": np.array([[0.0, 1.0, 0.0], [-1.0, 0.0, 0.0], [0.0, 0.0, 1.0]]),
    "right": np.array([[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]]),
}
# wrist axes pushing a box's back face: fingers up, palms forward (−y_W), thumbs inwards
HAND_R_PUSH = {
    "left": np.array([[0.0, 0.0, -1.0], [0.0, 1.0, 0.0], [1.0, 0.0, 0.0]]),
    "right": np.array([[0.0, 0.0, 1.0], [0.0, 1.0, 0.0], [-1.0, 0.0, 0.0]]),
}


def _box_hands(box_p: np.ndarray, box_R: np.ndarray, anchors: dict, hand_R=HAND_R) -> dict:
    return {s: (box_p + box_R @ anchors[s], box_R @ hand_R[s]) for s in SIDES}


def scenario(sm: SimModel, name: str, duration_s: float | None = None, seed: int = 0) -> Scenario:
    """The scenario ``name`` (``a``–``j``) for the model ``sm`` (see the module docstring;
    ``i`` and ``j`` need a model built with :func:`seat_spec`).

    ``duration_s`` rescales the scenario's timeline (default :data:`DEFAULT_DURATION_S`).
    ``seed`` 0 gives the nominal amplitudes; other seeds vary them by up to ±15 %.
    """
    if name not in SCENARIOS:
        raise ValueError(f"unknown scenario {name!r}; choose from {SCENARIOS}")
    D0 = DEFAULT_DURATION_S[name]
    D = float(duration_s) if duration_s is not None else D0
    if D < MIN_DURATION_S[name]:
        raise ValueError(
            f"scenario {name}: duration {D} s is shorter than {MIN_DURATION_S[name]} s, "
            "too fast to balance"
        )
    k = D / D0
    rng = np.random.default_rng(seed)
    jitter = (lambda: 1.0) if seed == 0 else (lambda: float(rng.uniform(0.85, 1.15)))
    st = stance(sm)
    feet = st.feet
    both = lambda t: (True, True)  # noqa: E731
    m_h = sm.human_mass_kg
    g = float(np.linalg.norm(sm.model.opt.gravity))

    if name == "a":
        squat, sway_x, sway_y = 0.12 * jitter(), 0.03 * jitter(), 0.02 * jitter()
        n_squat = max(1, int(round(D / 2.5)))  # about 2.5 s per squat, whatever the length
        P = D / n_squat

        def targets(t):
            ph = t % P if t < D else P
            down = minjerk(ph, 0.0, 0.5 * P) - minjerk(ph, 0.5 * P, P)
            w = np.sin(np.pi * t / D) ** 2
            c = st.center + w * np.array(
                [sway_x * np.sin(2.0 * np.pi * t / P), sway_y * np.sin(2.5 * np.pi * t / P)]
            )
            return Targets(feet, c, st.pelvis_z - squat * down, st.pelvis_R)

        return Scenario(
            name, D, targets, both, rest_posture(sm), None, False, False,
            f"{n_squat} squat(s) of {squat:.3f} m with lateral ({sway_x:.3f} m) and fore-aft "
            f"({sway_y:.3f} m) COM sway, double support",
        )  # fmt: skip

    if name == "b":
        lift_h = 0.06 * jitter()
        T = {n: v * k for n, v in dict(s0=0.3, s1=1.8, l0=2.0, l1=2.3, d0=3.0, d1=3.3,
                                       b0=3.6, b1=5.1).items()}  # fmt: skip
        right = feet["right"][0][:2]

        def targets(t):
            shift = minjerk(t, T["s0"], T["s1"]) - minjerk(t, T["b0"], T["b1"])
            c = st.center + shift * (right - st.center)
            h = lift_h * minjerk(t, T["l0"], T["l1"])
            h -= (lift_h + LANDING_PRELOAD_M) * minjerk(t, T["d0"], T["d1"])
            pl, Rl = feet["left"]
            f = {"left": (pl + np.array([0.0, 0.0, h]), Rl), "right": feet["right"]}
            return Targets(f, c, st.pelvis_z, st.pelvis_R)

        def support(t):
            return (not (T["l0"] < t < T["d1"]), True)

        return Scenario(
            name, D, targets, support, rest_posture(sm), None, False, False,
            f"weight shift onto the right foot, left foot lifted {lift_h:.3f} m from "
            f"{T['l0']:.2f} s to {T['d1']:.2f} s, back to double support",
        )  # fmt: skip

    if name in ("c", "g"):
        box = BOX_C if name == "c" else BOX_G
        m_b = box.mass_kg
        lift, lower, squat = 0.25 * jitter(), 0.12 * jitter(), 0.10 * jitter()
        z0 = 1.0
        y_box = st.pelvis_y - 0.32
        anchors = {
            "left": np.array([box.half_size_m[0], 0.0, 0.0]),
            "right": np.array([-box.half_size_m[0], 0.0, 0.0]),
        }
        if D >= 4.0:  # lift, lower below the start with a squat, return
            plan = dict(u0=0.3, u1=1.5, d0=2.0, d1=3.2, r0=3.7, r1=4.7)
            T = {n: v * k for n, v in plan.items()}
        else:  # short runs: a smaller lift and back, no squat (keeps the accelerations low)
            lift, lower, squat = 0.6 * lift, 0.0, 0.0
            T = dict(u0=0.1 * D, u1=0.45 * D, d0=0.55 * D, d1=0.9 * D, r0=D, r1=D + 1.0)

        def targets(t):
            up = minjerk(t, T["u0"], T["u1"]) - minjerk(t, T["d0"], T["d1"])
            down = minjerk(t, T["d0"], T["d1"]) - minjerk(t, T["r0"], T["r1"])
            bp = np.array([0.0, y_box, z0 + lift * up - lower * down])
            bR = np.eye(3)
            box_com = bp if box.weight_kg == 0.0 else bp + bR @ box.com_m
            c = ((m_h + m_b) * st.center - m_b * box_com[:2]) / m_h
            return Targets(
                feet, c, st.pelvis_z - squat * down, st.pelvis_R, _box_hands(bp, bR, anchors),
                (bp, bR),
            )  # fmt: skip

        what = f"{m_b:.1f} kg box welded to the palms, lifted {lift:.3f} m"
        if name == "g":
            what = (
                f"{m_b:.1f} kg box with its COM {100 * np.linalg.norm(box.com_m):.0f} cm "
                "forward of its centre, between flat palms on its side faces (welded), "
                f"lifted {lift:.3f} m"
            )
        if lower > 0.0:
            what += f", lowered {lower:.3f} m below the start with a {squat:.3f} m squat, returned"
        else:
            what += " and lowered back"
        if name == "c":
            return Scenario(name, D, targets, both, rest_posture(sm), box, True, False, what)
        return Scenario(
            name, D, targets, both, rest_posture(sm), box, True, False, what,
            hand_candidates=True,
        )  # fmt: skip

    if name in ("d", "e", "h"):
        box = BOX_H if name == "h" else BOX_D
        m_b, mu = box.mass_kg, box.floor_friction
        hx, hy, hz = box.half_size_m
        T = {n: v * k for n, v in dict(p0=0.5, p1=2.5, q0=3.5, q1=5.5).items()}
        ramp = 0.3 * k  # friction builds up / fades over this time around each slide
        # ±1 per slide (+1 forward): d pushes twice, e pushes once and pulls back
        second = -1.0 if name == "e" else 1.0
        if name in ("d", "h"):  # palms on the back face (towards the body), fingers up
            # (h: near the top of the tall box)
            push = (0.07 if name == "d" else 0.08) * jitter()
            y0 = st.pelvis_y - 0.17 - hy
            hand_h = 2 * hz - (0.14 if name == "d" else 0.12)
            anchors = {
                "left": np.array([0.1, hy, hand_h - hz]),
                "right": np.array([-0.1, hy, hand_h - hz]),
            }
            hand_R = HAND_R_PUSH
        else:  # palms on the ±x faces near the back edge, fingers forward
            push = 0.10 * jitter()
            y0 = st.pelvis_y - 0.21 - hy
            hand_h = 2 * hz - 0.05
            anchors = {
                "left": np.array([hx, hy - 0.06, hz - 0.05]),
                "right": np.array([-hx, hy - 0.06, hz - 0.05]),
            }
            hand_R = HAND_R

        def slides(f, t, lead: float = 0.0, lag: float = 0.0):
            """``f`` over the first slide plus ``second`` times it over the second."""
            return f(t, T["p0"], T["p1"], lead, lag) + second * f(t, T["q0"], T["q1"], lead, lag)

        def travel(t, t0, t1, lead, lag):  # 0 → 1 over the slide [t0, t1]
            return minjerk(t, t0, t1)

        def bump(t, t0, t1, lead, lag):  # 0 → 1 → 0 around the slide [t0, t1]
            return minjerk(t, t0 - lead, t0 + lag) - minjerk(t, t1 - lag, t1 + lead)

        def box_y(t):
            return y0 - push * slides(travel, t)

        def slide(t):
            return np.array([0.0, -slides(bump, t, 0.0, ramp)])  # forward is -y

        def lean_profile(t):  # the lean leads and outlasts each slide (slow COM motion)
            return slides(bump, t, 0.5 * k, 0.3 * k)

        def targets(t):
            bp = np.array([0.0, box_y(t), hz - LANDING_PRELOAD_M])
            bR = np.eye(3)
            push_force = -mu * m_b * g * lean_profile(t)  # force the human applies on the box, y
            lean = push_force * hand_h / (m_h * g)  # the COM leans into the push
            c = st.center + np.array([0.0, lean])
            hands = _box_hands(bp, bR, anchors, hand_R)
            return Targets(feet, c, st.pelvis_z, st.pelvis_R, hands, (bp, bR))

        if name == "d":
            what = (
                f"{m_b:.1f} kg box (friction {mu}) pushed twice {push:.3f} m forward over "
                "the floor, palms welded to its back face"
            )
        elif name == "h":
            what = (
                f"tall {m_b:.1f} kg box ({2 * hz:.1f} m, friction {mu}) pushed twice "
                f"{push:.3f} m forward over the floor, palms welded to its back face "
                f"{hand_h:.2f} m up"
            )
        else:
            what = (
                f"{m_b:.1f} kg box (friction {mu}) welded to the palms at its sides, pushed "
                f"{push:.3f} m forward over the floor and pulled back"
            )
        return Scenario(
            name, D, targets, both, rest_posture(sm), box, True, True, what, slide
        )  # fmt: skip

    if name == "f":
        swing, elbow = ARM_SWING_RAD * jitter(), ARM_SWING_ELBOW_RAD * jitter()
        f_hz = ARM_SWING_HZ
        ramp = min(0.75, 0.25 * D)  # the swing amplitude fades in and out over this time
        base = rest_posture(sm)
        arm_joints = (16, 17, 18, 19)

        def swing_posture(t):
            w = minjerk(t, 0.0, ramp) - minjerk(t, D - ramp, D)
            s = w * np.sin(2.0 * np.pi * f_hz * min(t, D))  # +1: both arms forward
            flex = elbow * w * (0.5 + 0.5 * s)  # the elbows bend more in the forward swing
            q = base.copy()
            for j, side_sign, angle in ((16, 1.0, -ARM_DOWN_RAD), (17, -1.0, ARM_DOWN_RAD)):
                R = Rotation.from_rotvec([-swing * s, 0.0, 0.0]) * Rotation.from_rotvec(
                    [0.0, 0.0, angle]
                )
                a = sm.qposadr[j]
                x, y, z, qw = R.as_quat()
                q[a : a + 4] = (qw, x, y, z)
                a = sm.qposadr[j + 2]  # elbow: flexion brings the forearm forward
                x, y, z, qw = Rotation.from_rotvec([0.0, -side_sign * flex, 0.0]).as_quat()
                q[a : a + 4] = (qw, x, y, z)
            return q

        def targets(t):
            return Targets(
                feet, st.center, st.pelvis_z, st.pelvis_R, posture=swing_posture(t),
                posture_joints=arm_joints,
            )  # fmt: skip

        return Scenario(
            name, D, targets, both, rest_posture(sm), None, False, False,
            f"both arms swung fore-aft in phase, shoulders ±{np.degrees(swing):.0f}° and "
            f"elbows up to {np.degrees(elbow):.0f}° at {f_hz:.1f} Hz, double support, feet "
            "flat, the COM held over the feet",
        )  # fmt: skip

    if name in ("i", "j"):
        seat = sm.seat
        if seat is None:
            raise ValueError(f"scenario {name} needs a model with a seat (seat_spec)")
        lean_amp = SEAT_LEAN_RAD * jitter()
        n_lean = max(1, int(round(D / 3.0)))  # about 3 s per forward-and-back lean
        P = D / n_lean
        sp = seated_pose(sm)
        q0, seat_feet, pelvis_R = sp.q, sp.feet, sp.pelvis_R
        top = seat.top_z_m
        points = tuple((j, o, p, (0, 1, 2)) for j, o, p in sp.buttocks)

        def lean(t):
            return lean_amp * np.sin(np.pi * min(t, D) / D) ** 2 * np.sin(2.0 * np.pi * t / P)

        def targets(t):
            return Targets(
                seat_feet, None, None, pelvis_R, posture=seated_posture(sm, lean(t)),
                posture_joints=(3, 6, 9), points=points,
            )  # fmt: skip

        what = (
            f"seated on a box seat ({top:.2f} m high{', voxels' if name == 'j' else ''}), "
            f"{n_lean} slow forward-and-back trunk lean(s) of ±{np.degrees(lean_amp):.0f}°, "
            "feet flat on the floor"
        )
        return Scenario(
            name, D, targets, both, q0, None, False, False, what, seat=True,
        )  # fmt: skip

    raise ValueError(f"unknown scenario {name!r}; choose from {SCENARIOS}")


# --------------------------------------------------------------------------------------------
# Whole-body controller
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class Gains:
    """Controller settings.

    PD gains are natural frequencies ``f`` in Hz (``ω = 2πf``, ``Kp = ω²``, ``Kd = 2ζω``, in
    acceleration units: the controller multiplies by the mass matrix). The pelvis can only be
    moved through the feet, so its gains are low: a COM error ``e`` asks for a shift of the
    centre of pressure of about ``ω² e · z_com / g``.

    Attributes
    ----------
    joint_hz, pelvis_lin_hz, pelvis_ang_hz, box_hz : PD bandwidths, Hz.
    damping_ratio : ζ of every PD.
    constraint_kd : 1/s, velocity feedback on supporting feet, welds (``J q̈ = −J̇ q̇ − kd J q̇``).
    weld_kp : 1/s², drift feedback on the weld pose error.
    reg_force, reg_moment : weights (per N², per (N·m)²) pulling foot shear and moments (about
        the sole centre) to zero, scaled by ``1 / (share + 0.02)²`` so that a lightly loaded foot
        carries little of either; weld wrenches use ``reg_force``.
    reg_split : weight of the COM-dependent left/right split of the vertical foot forces,
        scaled by ``1 / (min(share, 1 − share) + 0.02)²``.
    weight_pelvis, weight_box : tracking weights of those dofs (joints: 1).
    reg_seat_feet, seat_feet_lever : seated (scenarios i, j): weight (per N²) pulling the
        feet's total vertical force to ``seat_feet_lever`` × the lever-rule share of the
        weight (the COM's place between the buttocks' midpoint and the feet's centre).
    reg_leg_torque : seated only, weight (per (N·m)²) pulling the leg joints' torques
        (:data:`LEG_JOINTS`, at the desired accelerations) to zero: a sitter with relaxed legs.
        0 (off) keeps the nominal seated person, who braces feet against seat; 1e-4 removes
        the brace (docs/decisions.md#seated-split); 1e-3, and any value without
        ``reg_seat_feet``, diverged.
    """

    joint_hz: float = 2.0
    pelvis_lin_hz: float = 0.5
    pelvis_ang_hz: float = 1.0
    box_hz: float = 1.0
    damping_ratio: float = 1.0
    constraint_kd: float = 20.0
    weld_kp: float = 100.0
    reg_force: float = 1e-6
    reg_moment: float = 1e-5
    reg_split: float = 1e-7
    weight_pelvis: float = 10.0
    weight_box: float = 1e-2
    reg_seat_feet: float = 1e-5
    seat_feet_lever: float = 0.6
    reg_leg_torque: float = 0.0


LAMBDA_FLOOR_REG = 1e-7
"""Smallest regularisation of every constraint-force unknown (keeps the λ block invertible)."""


LEG_JOINTS = (1, 2, 4, 5, 7, 8, 10, 11)
"""SMPL joints of the legs: hips, knees, ankles, feet."""


class WholeBodyController:
    """Joint torques (69,) N·m (motor order) from the state, by one equality-constrained
    least-squares problem per step (see the module docstring).

    Unknowns ``x = (q̈ (nv), λ)``. ``λ`` blocks: per supporting foot the wrench on the foot at
    its sole centre (force, then moment; world); per weld the wrench on the wrist at the palm
    point (the box gets its opposite). The equalities are solved by a Schur complement on their
    multipliers, so only small dense systems (at most 36 × 36) reach LAPACK.
    """

    def __init__(self, sm: SimModel, ref: Reference, sc: Scenario, gains: Gains = Gains()):
        self.sm, self.ref, self.sc, self.g = sm, ref, sc, gains
        m = sm.model
        nv = m.nv
        self.jac = _Jac(m)
        self.jac2 = _Jac(m)
        self.M = np.zeros((nv, nv))
        w = np.zeros(nv)
        kp = np.zeros(nv)
        kd = np.zeros(nv)
        z = gains.damping_ratio

        def set_(sl, hz, weight):
            om = 2 * np.pi * hz
            kp[sl], kd[sl], w[sl] = om**2, 2 * z * om, weight

        set_(slice(6, 75), gains.joint_hz, 1.0)
        set_(slice(0, 3), gains.pelvis_lin_hz, gains.weight_pelvis)
        set_(slice(3, 6), gains.pelvis_ang_hz, gains.weight_pelvis)
        if sm.box_dofs is not None:
            set_(sm.box_dofs, gains.box_hz, gains.weight_box)
        self.kp, self.kd, self.w = kp, kd, w
        self.unactuated = np.r_[0:6] if sm.box_dofs is None else np.r_[0:6, sm.box_dofs]
        self.weld_local = {}  # per side: (anchor in box frame, same point in wrist frame, R_rel)
        self.push_height_m = 0.0  # mean height of the weld anchors above the box's bottom
        self.dq = np.zeros(nv)
        self.landed = np.ones(2, dtype=bool)
        self.last = {}
        self.seat_pts = [_scene_point(sm, p) for p in SEAT_PARTS] if sc.seat else []
        self.leg_dofs = [int(sm.dofadr[j]) + a for j in LEG_JOINTS for a in range(3)]

    def set_welds(self, data) -> None:
        """Fix the weld relative poses at the current state (palm point on the box) and write
        them into the model's ``eq_data`` (anchor in the box frame, the same point in the wrist
        frame, wrist → box quaternion)."""
        sm = self.sm
        m = sm.model
        bb = sm.box_body
        Rb = data.xmat[bb].reshape(3, 3)
        for side in SIDES:
            wb = sm.body_ids[WRIST[side]]
            Rw = data.xmat[wb].reshape(3, 3)
            p_w = palm_offset(sm.body, side)
            p = data.xpos[wb] + Rw @ p_w
            anchor_box = Rb.T @ (p - data.xpos[bb])
            R_rel = Rw.T @ Rb
            eq = sm.weld_ids[side]
            m.eq_data[eq, 0:3] = anchor_box
            m.eq_data[eq, 3:6] = p_w
            m.eq_data[eq, 6:10] = _quat_wxyz(R_rel)
            m.eq_data[eq, 10] = 1.0
            self.weld_local[side] = (anchor_box, p_w, R_rel)
        heights = [a[2] for a, _, _ in self.weld_local.values()]
        self.push_height_m = float(np.mean(heights)) + sm.box.half_size_m[2]

    def __call__(self, data, n: int) -> np.ndarray:
        sm, ref, g = self.sm, self.ref, self.g
        m = sm.model
        nv = m.nv
        mujoco.mj_fullM(m, data, self.M)
        M = self.M
        h = data.qfrc_bias.copy()
        mujoco.mj_differentiatePos(m, self.dq, 1.0, data.qpos, ref.qpos[n])
        qacc_des = ref.qacc[n] + self.kp * self.dq + self.kd * (ref.qvel[n] - data.qvel)

        phi, kin_J, kin_b, reg = [], [], [], []  # reg: ({λ index: coefficient}, weight, pref)
        nlam = 0
        q_ext = np.zeros(nv)  # modelled external generalized force (box on the floor)

        def add_lambda(cols):
            nonlocal nlam
            phi.append(cols)
            start = nlam
            nlam += cols.shape[1]
            return start

        # a foot the plan puts back down counts as support once it is flat on the floor again
        on_floor = self._foot_on_floor(data)
        self.landed = np.where(ref.support[n], self.landed | on_floor, False)
        support = ref.support[n] & self.landed
        fz_index = {}
        share_left = self._share_left(data) if support.all() else float(support[0])
        for i, side in enumerate(SIDES):
            if not support[i]:
                continue
            p, _ = sole_pose(sm, data, side)
            J, bias = self.jac.at(data, sm.body_ids[ANKLE[side]], p, with_dot=True)
            kin_J.append(J)
            kin_b.append(-bias - g.constraint_kd * (J @ data.qvel))
            s = add_lambda(J.T)
            # a lightly loaded foot must carry little shear and little moment
            share = share_left if i == 0 else 1.0 - share_left
            scale = 1.0 / (share + 0.02) ** 2
            for r in (0, 1):
                reg.append(({s + r: 1.0}, g.reg_force * scale, 0.0))
            for r in (3, 4, 5):
                reg.append(({s + r: 1.0}, g.reg_moment * scale, 0.0))
            fz_index[side] = s + 2
        if len(fz_index) == 2:
            # weight split after the COM: weak mid-stance (the feet's vertical forces then
            # make the lateral dynamics), strong when one foot should carry everything
            edge = 1.0 / (min(share_left, 1.0 - share_left) + 0.02) ** 2
            reg.append(
                ({fz_index["left"]: 1.0 - share_left, fz_index["right"]: -share_left},
                 g.reg_split * edge, 0.0)
            )  # fmt: skip
        if self.sc.seat:
            # buttocks: the pelvis does not move except for pitch about the line through the
            # two buttock points (two point contacts carry no moment about it); the wrench at
            # their midpoint (force, moment about world y and z) is a multiplier
            p = np.mean([_world_point(data, sm.body_ids[j], o) for j, o in self.seat_pts[:2]],
                        axis=0)  # fmt: skip
            J, bias = self.jac.at(data, sm.body_ids[0], p, with_dot=True)
            rows = [0, 1, 2, 4, 5]
            kin_J.append(J[rows])
            kin_b.append(-bias[rows] - g.constraint_kd * (J[rows] @ data.qvel))
            s = add_lambda(J[rows].T)
            for r in (0, 1):
                reg.append(({s + r: 1.0}, g.reg_force, 0.0))
            for r in (3, 4):
                reg.append(({s + r: 1.0}, g.reg_moment, 0.0))
            # thighs: a force each at the thigh candidate (the pelvis and feet constraints
            # already fix the point's height, so it is no constraint of its own)
            for j, o in self.seat_pts[2:]:
                b = sm.body_ids[j]
                J = self.jac.at(data, b, _world_point(data, b, o))
                s = add_lambda(J[:3].T)
                for r in (0, 1):
                    reg.append(({s + r: 1.0}, g.reg_force, 0.0))
            # the seat / feet split is statically indeterminate: the feet carry
            # seat_feet_lever × the lever-rule share of the COM between the buttocks and the
            # feet; the pitch balance then sets the buttocks' and thighs' shares
            pf = 0.5 * (sole_pose(sm, data, "left")[0] + sole_pose(sm, data, "right")[0])[:2]
            d = pf - p[:2]
            c = data.subtree_com[sm.body_ids[0]][:2]
            share = g.seat_feet_lever * float(np.clip((c - p[:2]) @ d / (d @ d), 0.0, 1.0))
            weight = sm.human_mass_kg * float(np.linalg.norm(m.opt.gravity))
            reg.append(
                ({fz_index["left"]: 1.0, fz_index["right"]: 1.0}, g.reg_seat_feet,
                 share * weight)
            )  # fmt: skip
        if sm.box is not None:
            bb = sm.box_body
            Rb = data.xmat[bb].reshape(3, 3)
            if self.sc.weld:
                for side in SIDES:
                    anchor_box, p_w, R_rel = self.weld_local[side]
                    wb = sm.body_ids[WRIST[side]]
                    Rw = data.xmat[wb].reshape(3, 3)
                    p_hand = data.xpos[wb] + Rw @ p_w
                    p_box = data.xpos[bb] + Rb @ anchor_box
                    Jh, bh = self.jac.at(data, wb, p_hand, with_dot=True)
                    Jb, bbias = self.jac2.at(data, bb, p_hand, with_dot=True)
                    J = Jh - Jb
                    e = np.concatenate([p_hand - p_box, _rotvec(Rw @ R_rel @ Rb.T)])
                    kin_J.append(J)
                    kin_b.append(-(bh - bbias) - g.constraint_kd * (J @ data.qvel) - g.weld_kp * e)
                    s = add_lambda(J.T)
                    for r in range(6):
                        reg.append(({s + r: 1.0}, g.reg_force, 0.0))
            if self.sc.box_on_floor:
                # the floor's force on the box is a modelled, known force (not a constraint):
                # the weight and Coulomb friction along the planned slide, at the centre of
                # pressure that balances the push's moment (a rigid floor's: the hands then
                # need only push, not hold the box upright)
                hz = sm.box.half_size_m[2]
                N = sm.box.mass_kg * float(np.linalg.norm(m.opt.gravity))
                mu = sm.box.floor_friction
                slide = ref.slide[n]
                f = np.array([-mu * N * slide[0], -mu * N * slide[1], N])
                cop = -(f[0:2] / N) * self.push_height_m
                p = data.xpos[bb] - Rb[:, 2] * hz + np.array([cop[0], cop[1], 0.0])
                J = self.jac.at(data, bb, p)
                q_ext += J[:3].T @ f

        Phi = np.hstack(phi) if phi else np.zeros((nv, 0))
        if self.sc.seat and g.reg_leg_torque > 0:
            # relaxed legs: each leg dof's torque at the desired accelerations,
            # (M q̈* + h − Q)_r − Φ_r λ (N·m), pulled to zero
            bias = M @ qacc_des + h - q_ext
            for r in self.leg_dofs:
                cols = np.flatnonzero(Phi[r])
                reg.append((dict(zip(cols.tolist(), Phi[r, cols].tolist())), g.reg_leg_torque,
                            float(bias[r])))  # fmt: skip
        K = np.vstack(kin_J) if kin_J else np.zeros((0, nv))
        kb = np.concatenate(kin_b) if kin_b else np.zeros(0)
        U = self.unactuated
        # cost ½ Σ w (q̈ − q̈*)² + ½ λᵀ H_λ λ − ..., the λ block from the regularisers
        H_l = np.zeros((nlam, nlam))
        c_l = np.zeros(nlam)
        for coeffs, weight, pref in reg:
            idx = np.fromiter(coeffs.keys(), dtype=int)
            a = np.fromiter(coeffs.values(), dtype=float)
            H_l[np.ix_(idx, idx)] += weight * np.outer(a, a)
            c_l[idx] += weight * pref * a
        H_l += LAMBDA_FLOOR_REG * np.eye(nlam)
        c_q = self.w * qacc_des
        # equalities E (q̈, λ) = e: unactuated rows of the dynamics, kinematic constraints
        E_q = np.vstack([M[U], K])
        E_l = np.vstack([-Phi[U], np.zeros((K.shape[0], nlam))])
        e = np.concatenate([-h[U] + q_ext[U], kb])
        # Schur complement on the multipliers: small (≤ 36) dense systems only
        Hinv_q = 1.0 / self.w
        Hinv_l = np.linalg.inv(H_l)
        EH_q, EH_l = E_q * Hinv_q, E_l @ Hinv_l
        S = EH_q @ E_q.T + EH_l @ E_l.T
        nu = np.linalg.solve(S, EH_q @ c_q + EH_l @ c_l - e)
        qacc = Hinv_q * (c_q - E_q.T @ nu)
        lam = Hinv_l @ (c_l - E_l.T @ nu)
        tau_full = M @ qacc + h - Phi @ lam - q_ext
        self.last = {
            "qacc": qacc,
            "lam": lam,
            "eq_residual": float(np.abs(E_q @ qacc + E_l @ lam - e).max()),
        }
        return tau_full[self.sm.joint_dofs]

    def _box_on_floor(self, data) -> bool:
        """Whether the box touches the floor at all."""
        gid = self.sm.box_geom
        return any(gid in data.contact.geom[c] for c in range(data.ncon))

    def _foot_on_floor(self, data) -> np.ndarray:
        """(2,) bool: whether at least three corners of each foot's heel and ball strips touch
        the floor."""
        counts = np.zeros(2, dtype=int)
        sole = {g: i for i, side in enumerate(SIDES) for g in self.sm.foot_geoms[side][:2]}
        for c in range(data.ncon):
            for gid in data.contact.geom[c]:
                if gid in sole:
                    counts[sole[gid]] += 1
        return counts >= 3

    def _share_left(self, data) -> float:
        """Fraction of the weight the left foot should carry: the COM's position between the
        two sole centres (projected on the line joining them), clipped to [0, 1]."""
        sm = self.sm
        pl, _ = sole_pose(sm, data, "left")
        pr, _ = sole_pose(sm, data, "right")
        c = data.subtree_com[sm.body_ids[0]]
        d = pl[:2] - pr[:2]
        return float(np.clip((c[:2] - pr[:2]) @ d / (d @ d), 0.0, 1.0))


# --------------------------------------------------------------------------------------------
# Simulation and recording
# --------------------------------------------------------------------------------------------


def _triangle_weights(k: int = STEPS_PER_FRAME) -> np.ndarray:
    """(2k − 1,) weights ``(k − |j|) / k²``, j = −(k−1)..k−1 (sum 1): the discrete kernel of
    a central second difference over ``k`` steps under semi-implicit Euler."""
    j = np.arange(-(k - 1), k)
    return (k - np.abs(j)) / k**2


_BAD_WARNINGS = tuple(
    int(getattr(mujoco.mjtWarning, w))
    for w in ("mjWARN_BADQACC", "mjWARN_BADQPOS", "mjWARN_BADQVEL", "mjWARN_BADCTRL")
)


class _Recorder:
    """Per-physics-step truth quantities (world frame, N, N·m about the world origin)."""

    def __init__(self, sm: SimModel, n_steps: int):
        self.sm = sm
        m = sm.model
        z3 = lambda *s: np.zeros((n_steps, *s, 3))  # noqa: E731
        self.foot_force = z3(2)
        self.foot_moment = z3(2)
        self.hand_force = z3(2)
        self.hand_moment = z3(2)
        self.box_hand_force = z3()
        self.box_floor_force = z3()
        self.box_floor_moment = z3()
        self.seat_force = z3(len(SEAT_PARTS))
        self.seat_moment = z3(len(SEAT_PARTS))
        self.seat_contact = np.zeros((n_steps, len(SEAT_PARTS)), dtype=bool)
        self.seat_index = {gid: k for k, gid in enumerate(sm.seat_part_geoms.values())}
        self.com_acc = z3()
        self.box_acc = z3()
        self.joint_torque = np.zeros((n_steps, 69))
        self.foot_contact = np.zeros((n_steps, 2), dtype=bool)
        self.root_residual = np.zeros(n_steps)
        self.human_bodies = sm.body_ids
        self.body_mass = m.body_mass[sm.body_ids]
        self.geom_side = {}
        for i, side in enumerate(SIDES):
            for gid in sm.foot_geoms[side]:
                self.geom_side[gid] = i
        C = mujoco.mjtConstraint
        self.cnstr_contact = tuple(
            int(c)
            for c in (
                C.mjCNSTR_CONTACT_PYRAMIDAL,
                C.mjCNSTR_CONTACT_ELLIPTIC,
                C.mjCNSTR_CONTACT_FRICTIONLESS,
            )
        )
        self.cnstr_equality = int(C.mjCNSTR_EQUALITY)

    def record(self, data, n: int) -> None:
        sm = self.sm
        m = sm.model
        nv = m.nv
        nefc = data.nefc
        J = data.efc_J[: nefc * nv].reshape(nefc, nv)
        f = data.efc_force[:nefc]
        types = data.efc_type[:nefc]
        ids = data.efc_id[:nefc]
        group = np.full(nefc, -1)  # 0, 1 feet; 2, 3 welds; 4 box floor
        for r in range(nefc):
            if int(types[r]) in self.cnstr_contact:
                g1, g2 = data.contact.geom[ids[r]]
                gid = g2 if g1 == 0 else g1
                if gid in self.geom_side:
                    group[r] = self.geom_side[gid]
                elif gid == sm.box_geom:
                    group[r] = 4
                elif sm.seat_geom in (g1, g2):  # MuJoCo may swap a pair's geoms
                    group[r] = 5 + self.seat_index[g1 if g2 == sm.seat_geom else g2]
            elif int(types[r]) == self.cnstr_equality:
                for i, side in enumerate(SIDES):
                    if ids[r] == sm.weld_ids.get(side, -2):
                        group[r] = 2 + i
        if np.any(group < 0):
            raise RuntimeError("a constraint row belongs to no known group")
        pelvis = sm.body_ids[0]
        R_WB = data.xmat[pelvis].reshape(3, 3)
        p_B = data.xpos[pelvis]

        def on_human(gf):
            F = gf[0:3]
            return F, R_WB @ gf[3:6] + np.cross(p_B, F)

        for i in range(2):
            gf = J[group == i].T @ f[group == i]
            self.foot_force[n, i], self.foot_moment[n, i] = on_human(gf)
        if sm.seat is not None:
            for k in range(len(SEAT_PARTS)):
                gf = J[group == 5 + k].T @ f[group == 5 + k]
                self.seat_force[n, k], self.seat_moment[n, k] = on_human(gf)
            for c in range(data.ncon):
                g1, g2 = data.contact.geom[c]
                if sm.seat_geom in (g1, g2):
                    part = g1 if g2 == sm.seat_geom else g2
                    self.seat_contact[n, self.seat_index[part]] = True
        if sm.box is not None:
            bb = sm.box_body
            R_b = data.xmat[bb].reshape(3, 3)
            p_b = data.xpos[bb]
            bd = sm.box_dofs
            F_box_hands = np.zeros(3)
            for i in range(2):
                gf = J[group == 2 + i].T @ f[group == 2 + i]
                self.hand_force[n, i], self.hand_moment[n, i] = on_human(gf)
                F_box_hands += gf[bd][0:3]
            self.box_hand_force[n] = F_box_hands
            gf = J[group == 4].T @ f[group == 4]
            self.box_floor_force[n] = gf[bd][0:3]
            self.box_floor_moment[n] = R_b @ gf[bd][3:6] + np.cross(p_b, gf[bd][0:3])
            self.box_acc[n] = classical_com_acceleration(m, data, np.array([bb]))[0]
        acc = classical_com_acceleration(m, data, self.human_bodies)
        self.com_acc[n] = self.body_mass @ acc / self.body_mass.sum()
        self.joint_torque[n] = data.qfrc_actuator[self.sm.joint_dofs]
        for c in range(data.ncon):
            for gid in data.contact.geom[c]:
                if gid in self.geom_side:
                    self.foot_contact[n, self.geom_side[gid]] = True
        # the free joint must be unactuated: M q̈ + bias = constraint forces there
        Mq = np.zeros(nv)
        mujoco.mj_mulM(m, data, Mq, data.qacc)
        res = Mq + data.qfrc_bias - data.qfrc_constraint - data.qfrc_actuator - data.qfrc_applied
        self.root_residual[n] = np.abs(res[0:6]).max()


def classical_com_acceleration(m: mujoco.MjModel, data, bodies: np.ndarray) -> np.ndarray:
    """Classical acceleration (n, 3) m/s², world, of the COMs of ``bodies``.

    From MuJoCo's ``cvel`` / ``cacc`` (rows: angular; linear), spatial quantities at the
    subtree COM ``c`` of each body's tree root, world axes (``cacc`` needs
    ``mj_rnePostConstraint``): the COM ``x`` moves with ``v = v_c + ω × r`` and
    ``a = a_c + α × r + ω × v``, ``r = x − c``. MuJoCo's recursion starts the world at the
    acceleration ``−g`` (gravity as a fictitious force), so ``g`` is added back.
    """
    c = data.subtree_com[m.body_rootid[bodies]]
    r = data.xipos[bodies] - c
    w, v_c = data.cvel[bodies, 0:3], data.cvel[bodies, 3:6]
    al, a_c = data.cacc[bodies, 0:3], data.cacc[bodies, 3:6]
    v = v_c + np.cross(w, r)
    return a_c + np.cross(al, r) + np.cross(w, v) + m.opt.gravity


@dataclass
class Run:
    """Everything one simulation produced (before writing files).

    seq : dict of ``seq.npz`` arrays; truth : dict of ``truth.npz`` arrays (at ``fps_hz``).
    physics : per-step arrays (the :class:`_Recorder`), for diagnostics.
    stats : scalar summaries (runtime, IK error, ...).
    sim_model, scenario : what was simulated; steps : per-step states (``qpos`` (N, nq),
        ``box_p`` (N, 3), ``box_R`` (N, 3, 3)) and ``first_frame`` (the step of frame 0), for
        :func:`record_at`.
    """

    seq: dict
    truth: dict
    physics: _Recorder
    stats: dict
    sim_model: SimModel | None = None
    scenario: Scenario | None = None
    steps: dict | None = None


def steps_per_frame(fps_hz: float) -> int:
    """Physics steps per recorded frame at ``fps_hz``, which must divide the physics rate
    (600 Hz) and be at least :data:`FPS_HZ` (the simulation's tail covers 1/30 s)."""
    k = 1.0 / (float(fps_hz) * PHYSICS_DT_S)
    steps = int(round(k))
    if not (1 <= steps <= STEPS_PER_FRAME and abs(k - steps) < 1e-9):
        raise ValueError(
            f"recording rate {fps_hz:g} fps: must divide the physics rate "
            f"{1 / PHYSICS_DT_S:g} Hz and be >= {FPS_HZ:g} fps (30, 60, 100, 120, ...)"
        )
    return steps


def record_at(run: Run, fps_hz: float) -> tuple[dict, dict]:
    """``(seq, truth)`` arrays of a run recorded at ``fps_hz`` instead (see
    :func:`steps_per_frame`): the same motion and forces, frames every ``1 / fps_hz`` s from
    the same first instant, the truth averaged over ±1/fps_hz."""
    K = steps_per_frame(fps_hz)
    sc, steps = run.scenario, run.steps
    num_frames = int(round(sc.duration_s * fps_hz)) + 1
    frame_steps = steps["first_frame"] + K * np.arange(num_frames)
    if frame_steps[-1] + K > len(steps["qpos"]):
        raise ValueError(f"{fps_hz:g} fps: the last frame's window runs past the simulation")
    seq = _seq_arrays(
        run.sim_model, sc, steps["qpos"][frame_steps], steps["box_p"][frame_steps],
        steps["box_R"][frame_steps], fps_hz,
    )  # fmt: skip
    truth = _truth_arrays(run.sim_model, sc, run.physics, frame_steps, fps_hz)
    truth["pelvis_height_ref"] = steps["pelvis_ref_z"][frame_steps]
    return seq, truth


def run_scenario(
    name: str, duration_s: float | None = None, seed: int = 0, gains: Gains = Gains(),
    verbose: bool = False, fps_hz: float = FPS_HZ, person: Person = Person(),
) -> Run:  # fmt: skip
    """Build, settle, simulate and record scenario ``name`` of ``person`` at ``fps_hz``; see
    :func:`simulate`."""
    t_wall = time.perf_counter()
    K = steps_per_frame(fps_hz)
    body = nominal_body(person)
    box = {"c": BOX_C, "d": BOX_D, "e": BOX_D, "g": BOX_G, "h": BOX_H}.get(name)
    seat = seat_spec(build_sim_model(body)) if name in ("i", "j") else None
    sm = build_sim_model(body, box, seat, person.gender)
    sc = scenario(sm, name, duration_s, seed)
    ref = build_reference(sm, sc)
    t_ref = time.perf_counter() - t_wall
    m = sm.model
    d = mujoco.MjData(m)
    d.qpos[:] = ref.qpos[0]
    d.qvel[:] = 0.0
    mujoco.mj_forward(m, d)
    ctrl = WholeBodyController(sm, ref, sc, gains)
    if sc.weld:
        ctrl.set_welds(d)
    n_steps = len(ref.t_s)
    rec = _Recorder(sm, n_steps)
    n0 = int(round(SETTLE_S / PHYSICS_DT_S))
    num_frames = int(round(sc.duration_s * fps_hz)) + 1
    frame_steps = n0 + K * np.arange(num_frames)
    last_step = n0 + int(round(sc.duration_s / PHYSICS_DT_S)) + STEPS_PER_FRAME
    last_step = max(last_step, frame_steps[-1] + K)
    assert last_step <= n_steps
    qpos_s = np.zeros((last_step, m.nq))
    box_p = np.zeros((last_step, 3))
    box_R = np.zeros((last_step, 3, 3))
    for n in range(last_step):
        mujoco.mj_step1(m, d)
        d.ctrl[:] = ctrl(d, n)
        mujoco.mj_fwdActuation(m, d)
        mujoco.mj_fwdAcceleration(m, d)
        mujoco.mj_fwdConstraint(m, d)
        mujoco.mj_rnePostConstraint(m, d)
        rec.record(d, n)
        qpos_s[n] = d.qpos
        if box is not None:
            box_p[n] = d.xpos[sm.box_body]
            box_R[n] = d.xmat[sm.box_body].reshape(3, 3)
        mujoco.mj_Euler(m, d)
        if any(d.warning[w].number for w in _BAD_WARNINGS) or not np.all(np.isfinite(d.qpos)):
            raise RuntimeError(f"scenario {name}: simulation diverged at t = {ref.t_s[n]:.3f} s")
        if verbose and n % 600 == 0:
            print(f"  t = {ref.t_s[n]:6.2f} s  pelvis z {d.qpos[2]:.4f} (ref {ref.qpos[n, 2]:.4f})")
    t_sim = time.perf_counter() - t_wall - t_ref

    steps = {"qpos": qpos_s, "box_p": box_p, "box_R": box_R, "first_frame": n0,
             "pelvis_ref_z": ref.qpos[:last_step, 2]}  # fmt: skip
    run = Run({}, {}, rec, {}, sm, sc, steps)
    seq, truth = record_at(run, fps_hz)
    qpos_f = qpos_s[frame_steps]
    pelvis_ref_z = truth["pelvis_height_ref"]
    stats = {
        "scenario": name,
        "description": sc.description,
        "duration_s": sc.duration_s,
        "frames": num_frames,
        "fps_hz": float(fps_hz),
        "physics_steps": int(last_step),
        "reference_s": t_ref,
        "simulation_s": t_sim,
        "ik_error_m": ref.ik_error_m,
        "root_residual_max": float(rec.root_residual.max()),
        "max_pelvis_height_error_m": float(np.abs(qpos_f[:, 2] - pelvis_ref_z).max()),
    }
    return Run(seq, truth, rec, stats, sm, sc, steps)


def _seq_arrays(
    sm: SimModel, sc: Scenario, qpos: np.ndarray, box_p, box_R, fps_hz: float = FPS_HZ
) -> dict:
    """``seq.npz`` arrays of the recorded frames at ``fps_hz`` (``shared/spec/seq_npz.md``)."""
    T = qpos.shape[0]

    def rotvec_wxyz(quat):  # (n, 4) w x y z → (n, 3)
        return Rotation.from_quat(quat[:, [1, 2, 3, 0]]).as_rotvec()

    pose = np.zeros((T, 23, 3))
    for j in range(1, NUM_JOINTS):
        a = sm.qposadr[j]
        pose[:, j - 1] = rotvec_wxyz(qpos[:, a : a + 4])
    seg = sm.body.segments
    out = {
        "fps": np.array(float(fps_hz)),
        "root_pos": qpos[:, 0:3].copy(),
        "root_orient": rotvec_wxyz(qpos[:, 3:7]),
        "pose_body": pose.reshape(T, 69),
        "rest_offsets": sm.body.rest_offsets_m.copy(),
        "body_mass": np.array(sm.human_mass_kg),
        "gender": np.array(sm.gender),
        "seq_name": np.array(f"mujoco_{sc.name}_{SCENARIO_NAMES[sc.name]}"),
        "gravity": sm.model.opt.gravity.copy(),
        "segment_mass": seg.mass_kg.copy(),
        "segment_com": seg.com_m.copy(),
        "segment_inertia": seg.inertia_kgm2.copy(),
    }
    if sm.box is not None:
        verts, faces = sm.box.mesh()
        out.update(
            obj_verts=verts,
            obj_faces=faces,
            obj_rot=box_R,
            obj_trans=box_p,
            obj_mass=np.array(sm.box.mass_kg),
            obj_com=np.zeros(3) if sm.box.weight_kg == 0.0 else sm.box.com_m,
            obj_inertia=sm.box.inertia_kgm2,
        )
    if sm.seat is not None:
        if sc.name == "j":
            occ, origin = sm.seat.voxels()
            out.update(
                scene_occupancy=occ, scene_origin=origin, scene_voxel_size=np.array(SEAT_VOXEL_M)
            )
        else:
            verts, faces = sm.seat.mesh()
            out.update(scene_verts=verts, scene_faces=faces)
    if sc.hand_candidates:
        out["hand_contact_joint"] = np.repeat([WRIST[s] for s in SIDES], 4).astype(np.int64)
        out["hand_contact_offset"] = np.concatenate([palm_rectangle(sm.body, s) for s in SIDES])
    return out


def _window_average(x: np.ndarray, frame_steps: np.ndarray, K: int = STEPS_PER_FRAME):
    """Triangle-weighted averages (T, ...) of per-step ``x`` (N, ...) around each frame step,
    over ±``K`` steps (one frame interval)."""
    w = _triangle_weights(K)
    idx = frame_steps[:, None] + np.arange(-(K - 1), K)[None, :]
    return np.einsum("j,tj...->t...", w, x[idx])


def _truth_arrays(
    sm: SimModel, sc: Scenario, rec: _Recorder, frame_steps, fps_hz: float = FPS_HZ
) -> dict:
    """``truth.npz`` arrays (see :data:`TRUTH_KEYS`) of frames at ``fps_hz``."""
    K = steps_per_frame(fps_hz)
    avg = lambda x: _window_average(x, frame_steps, K)  # noqa: E731
    idx = frame_steps[:, None] + np.arange(-(K - 1), K)[None, :]
    contact_frac = np.einsum("j,tjs->ts", _triangle_weights(K), rec.foot_contact[idx].astype(float))
    out = {
        "scenario": np.array(sc.name),
        "description": np.array(sc.description),
        "time_s": (frame_steps - frame_steps[0]) * PHYSICS_DT_S,
        "fps": np.array(float(fps_hz)),
        "physics_dt_s": np.array(PHYSICS_DT_S),
        "averaging": np.array(
            "triangle-weighted mean over physics steps within +-1/fps of each frame instant"
        ),
        "body_mass": np.array(sm.human_mass_kg),
        "gravity": sm.model.opt.gravity.copy(),
        "ground_force": avg(rec.foot_force.sum(axis=1)),
        "ground_force_feet": avg(rec.foot_force),
        "ground_moment_feet": avg(rec.foot_moment),
        "ground_force_instant": rec.foot_force.sum(axis=1)[frame_steps],
        "object_force": avg(rec.hand_force.sum(axis=1)),
        "object_force_hands": avg(rec.hand_force),
        "object_moment_hands": avg(rec.hand_moment),
        "object_force_instant": rec.hand_force.sum(axis=1)[frame_steps],
        "joint_torque": avg(rec.joint_torque),
        "com_acc": avg(rec.com_acc),
        "foot_contact": np.any(rec.foot_contact[idx], axis=1),
        "foot_contact_fraction": contact_frac,
        "foot_contact_instant": rec.foot_contact[frame_steps],
    }
    if sm.seat is not None:
        out.update(
            seat_force=avg(rec.seat_force.sum(axis=1)),
            seat_force_parts=avg(rec.seat_force),
            seat_moment_parts=avg(rec.seat_moment),
            seat_force_instant=rec.seat_force.sum(axis=1)[frame_steps],
            seat_contact=np.any(rec.seat_contact[idx], axis=1),
        )
    if sm.box is not None:
        out.update(
            obj_mass=np.array(sm.box.mass_kg),
            box_hand_force=avg(rec.box_hand_force),
            box_floor_force=avg(rec.box_floor_force),
            box_floor_moment=avg(rec.box_floor_moment),
            box_acc=avg(rec.box_acc),
        )
    return out


# --------------------------------------------------------------------------------------------
# Self-checks
# --------------------------------------------------------------------------------------------


def newton_check(truth: dict) -> dict:
    """Newton's law on the recorded truth, with accelerations from MuJoCo's own ``cacc``.

    Human: ``r = m (a_com − g) − (ground_force + object_force)`` (T, 3) N; box:
    ``r_box = m_box (a_box − g) − (box_hand_force + box_floor_force)``. Both sides are
    averaged with the same window, so ``r`` is zero up to the solver's arithmetic when the
    recorded forces are the ones that moved the bodies. Returns the residuals and their
    largest magnitudes as fractions of the body's (box's) weight.
    """
    g = truth["gravity"]
    m = float(truth["body_mass"])
    r = m * (truth["com_acc"] - g) - truth["ground_force"] - truth["object_force"]
    if "seat_force" in truth:
        r = r - truth["seat_force"]
    W = m * float(np.linalg.norm(g))
    out = {"human_residual_N": r, "human_max_frac_bw": float(np.abs(r).max() / W)}
    if "obj_mass" in truth:
        mb = float(truth["obj_mass"])
        rb = mb * (truth["box_acc"] - g) - truth["box_hand_force"] - truth["box_floor_force"]
        out["box_residual_N"] = rb
        out["box_max_frac_weight"] = float(np.abs(rb).max() / (mb * np.linalg.norm(g)))
        third = truth["box_hand_force"] + truth["object_force"]
        out["third_law_max_N"] = float(np.abs(third).max())
    return out


def kinematic_check(seq_arrays: dict, truth: dict, trim: int = 3) -> dict:
    """Newton's law with accelerations from the written poses (what a labeller sees).

    The human COM comes from the ``seq.npz`` arrays through forcelabel's own body and
    Pinocchio model; the box COM is ``obj_trans``. Accelerations are central second
    differences; ``trim`` frames are dropped at each end. Returns RMS and max of
    ``m (a − g) − F`` as fractions of the weight (human, and box when present).
    """
    import pinocchio as pin

    from forcelabel.kinematics import body_configurations

    seq = validate_sequence(seq_arrays, "kinematic_check")
    body = build_body(seq)
    model = body.model
    pdata = model.createData()
    q = body_configurations(seq)
    com = np.array([pin.centerOfMass(model, pdata, qt) for qt in q])
    fps = seq.fps_hz
    g = seq.gravity_mps2
    sl = slice(max(trim, 1), seq.num_frames - max(trim, 1))

    def second_diff(x):
        a = np.zeros_like(x)
        a[1:-1] = (x[2:] - 2 * x[1:-1] + x[:-2]) * fps**2
        return a

    m = body.total_mass_kg
    W = m * float(np.linalg.norm(g))
    r = m * (second_diff(com) - g) - truth["ground_force"] - truth["object_force"]
    if "seat_force" in truth:
        r = r - truth["seat_force"]
    r = r[sl]
    out = {
        "human_rms_frac_bw": float(np.sqrt(np.mean(np.sum(r**2, axis=1))) / W),
        "human_max_frac_bw": float(np.abs(r).max() / W),
        "body_mass_kg": m,
    }
    if seq.obj is not None:
        mb = seq.obj.mass_kg
        Wb = mb * float(np.linalg.norm(g))
        x_box = seq.obj.trans_m
        if seq.obj.com_m is not None and np.any(seq.obj.com_m != 0.0):
            x_box = x_box + np.einsum("tij,j->ti", seq.obj.rot, seq.obj.com_m)
        rb = mb * (second_diff(x_box) - g) - truth["box_hand_force"]
        rb = (rb - truth["box_floor_force"])[sl]
        out["box_rms_frac_weight"] = float(np.sqrt(np.mean(np.sum(rb**2, axis=1))) / Wb)
        out["box_max_frac_weight"] = float(np.abs(rb).max() / Wb)
    return out


# --------------------------------------------------------------------------------------------
# API and CLI
# --------------------------------------------------------------------------------------------

TRUTH_KEYS = {
    "time_s": "(T,) s, frame instants (0 = first frame)",
    "ground_force": "(T, 3) N, world: total force of the floor on the human",
    "ground_force_feet": "(T, 2, 3) N, world: per foot (left, right)",
    "ground_moment_feet": "(T, 2, 3) N·m, world, about the world origin: per foot",
    "object_force": "(T, 3) N, world: total force of the object on the human (both hands)",
    "object_force_hands": "(T, 2, 3) N, world: per hand (left, right)",
    "object_moment_hands": "(T, 2, 3) N·m, world, about the world origin: per hand",
    "box_hand_force": "(T, 3) N, world: force of the hands on the box (= −object_force)",
    "box_floor_force": "(T, 3) N, world: force of the floor on the box",
    "box_floor_moment": "(T, 3) N·m, world, about the world origin",
    "joint_torque": "(T, 69) N·m, joints 1..23 × 3, joint-local: the motor torques applied",
    "com_acc": "(T, 3) m/s², world: human COM acceleration from MuJoCo's cacc",
    "box_acc": "(T, 3) m/s², world: box COM acceleration from MuJoCo's cacc",
    "foot_contact": "(T, 2) bool: the foot touched the floor at some step of the window",
    "foot_contact_fraction": "(T, 2): window-weighted fraction of steps in contact",
    "foot_contact_instant": "(T, 2) bool: in contact at the frame instant",
    "ground_force_instant": "(T, 3) N: ground_force at the frame instant (no averaging)",
    "object_force_instant": "(T, 3) N: object_force at the frame instant",
    "pelvis_height_ref": "(T,) m: the reference pelvis height",
    "seat_force": "(T, 3) N, world: total force of the seat on the human (scenarios i, j)",
    "seat_force_parts": "(T, 4, 3) N, world: per seat sphere (SEAT_PARTS order: left, right "
    "buttock, left, right thigh)",
    "seat_moment_parts": "(T, 4, 3) N·m, world, about the world origin: per seat sphere",
    "seat_force_instant": "(T, 3) N: seat_force at the frame instant",
    "seat_contact": "(T, 4) bool: the seat sphere touched the seat at some step of the window",
}
"""The per-frame arrays of ``truth.npz`` (box keys only in the box scenarios c, d, e, g, h;
seat keys only in i, j, where ``ground_force`` is the feet's alone). Scalars: ``fps``,
``physics_dt_s``, ``body_mass``, ``obj_mass``, ``gravity`` (3,), ``averaging`` (str)."""


def rate_suffix(fps_hz: float) -> str:
    """A simulation folder's suffix for its recording rate: ``""`` at :data:`FPS_HZ`, else
    ``"_<fps>fps"`` (e.g. ``"_60fps"``)."""
    return "" if float(fps_hz) == FPS_HZ else f"_{float(fps_hz):g}fps"


def _name_values(settings, what: str, known):
    """``(text, name, value)`` of each ``NAME=VALUE`` text; a ValueError names a text that is
    not one or whose NAME is not ``known``."""
    for text in settings or ():
        name, sep, value = text.partition("=")
        if not sep or name not in known:
            raise ValueError(f"{what} {text!r}: expected NAME=VALUE, NAME one of {sorted(known)}")
        yield text, name, value


def _number(what: str, text: str, value: str) -> float:
    try:
        return float(value)
    except ValueError:
        raise ValueError(f"{what} {text!r}: {value!r} is not a number") from None


def parse_gains(settings) -> Gains:
    """:class:`Gains` with ``NAME=VALUE`` texts (e.g. ``reg_leg_torque=1e-4``) over the
    defaults; a ValueError names an unknown setting or a value that is not a number."""
    known = {f.name for f in fields(Gains)}
    values = {name: _number("gains", text, value)
              for text, name, value in _name_values(settings, "gains", known)}  # fmt: skip
    return replace(Gains(), **values)


def simulate(
    scenario: str, duration_s: float | None = None, out_dir: Path | None = None, seed: int = 0,
    fps_hz: float = FPS_HZ, gains: Gains = Gains(), person: Person = Person(),
) -> dict:  # fmt: skip
    """Simulate one scenario and (optionally) write ``seq.npz`` and ``truth.npz``.

    Parameters
    ----------
    scenario : ``"a"`` squat and sway, ``"b"`` single support, ``"c"`` box lift, ``"d"`` box
        push, ``"e"`` box drag by a side grasp, ``"f"`` arm swing, ``"g"`` palm-held box with
        an off-centre COM, ``"h"`` tall heavy box push, ``"i"`` seated lean (seat mesh),
        ``"j"`` the same with a voxel seat (see the module docstring).
    duration_s : recorded length, s (default :data:`DEFAULT_DURATION_S`; the plan's timeline
        is scaled to it, down to :data:`MIN_DURATION_S`).
    out_dir : when given, files go to ``out_dir / "<scenario>_<name>" / {seq,truth}.npz``.
    seed : 0 = nominal amplitudes; other seeds vary them by up to ±15 %.
    fps_hz : recording rate, frames/s (:func:`steps_per_frame`); a rate other than 30 fps
        writes to ``<scenario>_<name>_<fps>fps``.
    gains : controller settings (:class:`Gains`, :func:`parse_gains`): another simulated
        person, e.g. a sitter with relaxed legs.
    person : the body (:class:`Person`, :func:`parse_person`): mass, stature, gender; another
        than the default writes to ``<scenario>_<name><person suffix>[_<fps>fps]``.

    Returns
    -------
    dict with ``seq`` and ``truth`` (the arrays), ``stats`` (runtime, IK and tracking
    errors), ``checks`` (:func:`newton_check` and :func:`kinematic_check` summaries) and
    ``paths`` (``{"seq": Path, "truth": Path}`` or None).
    """
    run = run_scenario(scenario, duration_s, seed, gains, fps_hz=fps_hz, person=person)
    nc = newton_check(run.truth)
    checks = {k: v for k, v in nc.items() if not k.endswith("_N") or k == "third_law_max_N"}
    checks["kinematic"] = kinematic_check(run.seq, run.truth)
    paths = None
    if out_dir is not None:
        name = f"{scenario}_{SCENARIO_NAMES[scenario]}{person.suffix()}{rate_suffix(fps_hz)}"
        folder = Path(out_dir) / name
        folder.mkdir(parents=True, exist_ok=True)
        paths = {
            "seq": write_npz(folder / "seq.npz", run.seq),
            "truth": write_npz(folder / "truth.npz", run.truth),
        }
    return {"seq": run.seq, "truth": run.truth, "stats": run.stats, "checks": checks,
            "paths": paths}  # fmt: skip


def main(argv: list[str] | None = None) -> int:
    """``python -m pipelines.simulate {a,...,j,all} --out DIR [--duration S] [--seed N]
    [--fps F] [--gains NAME=VALUE ...] [--person NAME=VALUE ...]``."""
    parser = argparse.ArgumentParser(description="simulate ground-truth force sequences")
    parser.add_argument("scenario", choices=[*SCENARIOS, "all"])
    parser.add_argument("--out", type=Path, required=True, help="output folder")
    parser.add_argument("--duration", type=float, default=None, help="recorded length, s")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--fps", type=float, default=FPS_HZ, help="recording rate, frames/s")
    parser.add_argument(
        "--gains", action="append", metavar="NAME=VALUE", help="a controller setting over the "
        "defaults (Gains), e.g. reg_leg_torque=1e-4; repeatable"
    )  # fmt: skip
    parser.add_argument(
        "--person", action="append", metavar="NAME=VALUE", help="the simulated body over the "
        "default 75 kg male (Person): mass_kg=58, scale=0.93, gender=female; repeatable"
    )  # fmt: skip
    args = parser.parse_args(argv)
    try:
        gains, person = parse_gains(args.gains), parse_person(args.person)
    except ValueError as exc:
        parser.error(str(exc))
    names = SCENARIOS if args.scenario == "all" else (args.scenario,)
    status = 0
    for name in names:
        try:
            res = simulate(name, args.duration, args.out, args.seed, args.fps, gains, person)
        except (RuntimeError, ValueError) as exc:
            print(f"{name}: FAILED: {exc}")
            status = 1
            continue
        st, ck = res["stats"], res["checks"]
        print(
            f"{name} ({SCENARIO_NAMES[name]}): {st['frames']} frames, "
            f"reference {st['reference_s']:.1f} s + simulation {st['simulation_s']:.1f} s; "
            f"Newton residual max {100 * ck['human_max_frac_bw']:.2g} % BW "
            f"({args.fps:g} fps poses: rms "
            f"{100 * ck['kinematic']['human_rms_frac_bw']:.2g} % BW); "
            f"wrote {res['paths']['seq'].parent}"
        )
    return status


if __name__ == "__main__":
    raise SystemExit(main())
