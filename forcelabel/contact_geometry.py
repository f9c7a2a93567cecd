"""Per-frame inputs of the contact force law for every candidate point.

Joins the body's candidate points (:mod:`forcelabel.dynamics`) with a surface
(:mod:`forcelabel.geometry`): for each frame t and point c, the law's inputs ``p̃ = p − x``,
the outward normal, ``ṗ̃ = ṗ − ẋ`` and the static-friction source ``s`` — for the human
against the scene the body's ``a_com − g`` (ours, the default) or the point's ``p̈`` (the
paper's), ``−(a − g)`` of the object's COM against a moving object, the point's ``p̈ − ẍ``
for points on the object against the scene — plus the point Jacobians that map the
resulting forces to generalized forces. Shapes (T, C, ...); world frame; SI units.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np

from forcelabel.body import Body
from forcelabel.contact_law import (
    ContactLawConfig,
    body_friction_source,
    evaluate,
    object_friction_source,
)
from forcelabel.contact_points import ContactPoints
from forcelabel.dynamics import ROOT_FORCE, BodyDynamics, point_jacobians, point_motion

PLANTED_SPEED_MPS = 0.02
"""A candidate point slower than this (m/s) counts as planted for the ground calibration."""


@dataclass(frozen=True)
class ContactInputs:
    """The law's inputs for C candidate points over T frames.

    Attributes
    ----------
    names : tuple[str, ...], length C.
    points_W : (T, C, 3) m, candidate point positions.
    nearest_W : (T, C, 3) m, nearest surface points ``x``.
    p_rel_m : (T, C, 3) m, ``p − x``.
    normal : (T, C, 3) outward unit normals at ``x``.
    signed_distance_m : (T, C) m, positive outside.
    v_rel_mps : (T, C, 3) m/s, ``ṗ − ẋ``.
    friction_source : (T, C, 3) m/s², the static-friction direction source ``s``.
    jacobian : (T, C, 3, 75) label-layout point Jacobians (``Jᵀ f`` = generalized force);
        None for points fixed on the object (their forces do not act on the human).
    group : contact group for the law: ``"scene"``, ``"hand"`` or ``"object_scene"``
        (:data:`forcelabel.contact_law.CONTACT_GROUPS`).
    """

    names: tuple[str, ...]
    points_W: np.ndarray
    nearest_W: np.ndarray
    p_rel_m: np.ndarray
    normal: np.ndarray
    signed_distance_m: np.ndarray
    v_rel_mps: np.ndarray
    friction_source: np.ndarray
    jacobian: np.ndarray | None
    group: str = "scene"

    def forces(self, cfg: ContactLawConfig, coeff: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Forces (T, C, 3) N on the points' body (the human; the object for the
        object–scene group) and signed normal components (T, C) N for
        coefficients ``coeff`` (T, C, 4) ``(κ, δ, ρ, μ)``."""
        return evaluate(
            cfg,
            coeff,
            self.p_rel_m,
            self.normal,
            self.v_rel_mps,
            self.friction_source,
            self.group,
        )


def _inputs(
    body, dyn, points: ContactPoints, surface, source_fn, group, motion=None
) -> ContactInputs:
    if motion is None:
        motion = point_motion(body, dyn, points.joint, points.offset_m)
    p, p_dot, p_ddot = motion
    _, jac = point_jacobians(body, dyn, points.joint, points.offset_m)
    return _against(points.names, p, p_dot, p_ddot, surface, source_fn, jac, group)


def _against(names, p, p_dot, p_ddot, surface, source_fn, jac, group) -> ContactInputs:
    hit = surface.query(p)
    return ContactInputs(
        names=tuple(names),
        points_W=p,
        nearest_W=hit.x_W,
        p_rel_m=p - hit.x_W,
        normal=hit.n_W,
        signed_distance_m=hit.signed_distance_m,
        v_rel_mps=p_dot - hit.v_W,
        friction_source=source_fn(p_ddot, hit),
        jacobian=jac,
        group=group,
    )


def scene_contact_inputs(
    body: Body, dyn: BodyDynamics, scene, source: str = "required_force", motion=None
) -> ContactInputs:
    """Inputs for the human–scene points against a static ``Scene`` (or any static surface),
    with the static-friction ``source`` of
    :attr:`forcelabel.contact_law.ContactLawConfig.scene_friction_source`; ``motion``: the
    points' ``point_motion`` (p, ṗ, p̈) when already computed."""
    if source == "required_force":
        body_source = body_friction_source(dyn.tau_id[:, ROOT_FORCE], body.total_mass_kg)

        def source_fn(p_ddot, hit):
            return np.broadcast_to(body_source[:, None, :], p_ddot.shape).copy()

    elif source == "point_acceleration":

        def source_fn(p_ddot, hit):
            return p_ddot - hit.a_W

    else:
        raise ValueError(f"unknown scene friction source {source!r}")
    return _inputs(body, dyn, body.scene_points, scene, source_fn, "scene", motion)


def hand_contact_inputs(
    body: Body,
    dyn: BodyDynamics,
    moving_mesh,
    object_com_acc_W: np.ndarray,
    gravity_W: np.ndarray,
) -> ContactInputs:
    """Inputs for the hand–object points against a ``MovingRigidMesh``.

    ``object_com_acc_W`` (T, 3) m/s² is the object's COM acceleration, ``gravity_W`` (3,).
    """
    source = object_friction_source(object_com_acc_W, gravity_W)[:, None, :]
    return _inputs(
        body,
        dyn,
        body.hand_points,
        moving_mesh,
        lambda p_ddot, hit: np.broadcast_to(source, p_ddot.shape).copy(),
        "hand",
    )


def object_scene_inputs(obj_dyn, points_O_m: np.ndarray, scene) -> ContactInputs:
    """Inputs for points fixed on the object (``points_O_m`` (C, 3), object frame at scale)
    against the static scene; the friction source is the point's acceleration relative to
    the surface, as for the human's scene points."""
    from forcelabel.object_model import material_point_motion

    p, p_dot, p_ddot = material_point_motion(obj_dyn, points_O_m)
    names = [f"object{i}" for i in range(len(points_O_m))]
    return _against(
        names, p, p_dot, p_ddot, scene, lambda acc, hit: acc - hit.a_W, None, "object_scene"
    )


def planted_ground_height_m(
    points_W: np.ndarray, velocity_W: np.ndarray, ground_z_m: float,
    on_ground: np.ndarray | None = None,
) -> float | None:  # fmt: skip
    """How far above the ground plane ``ground_z_m`` the planted points rest, m (< 0: below),
    whatever the limits; None when no frame has a planted point.

    Per frame, the lowest of the points ``points_W`` (T, C, 3) m slower than
    :data:`PLANTED_SPEED_MPS` (``velocity_W`` (T, C, 3) m/s) and, with ``on_ground`` (T, C)
    bool, nearest to the ground plane rather than to another scene surface; the median over
    the frames that have one. A person seated with the feet on the floor: the feet are the
    lowest planted points, the buttocks on the seat are higher, so the height is the feet's.
    :func:`ground_offset_within` turns it into the ground calibration's offset.
    """
    height = np.asarray(points_W)[..., 2] - ground_z_m
    slow = np.linalg.norm(velocity_W, axis=-1) < PLANTED_SPEED_MPS
    if on_ground is not None:
        slow &= np.asarray(on_ground, dtype=bool)
    lowest = np.where(slow, height, np.inf).min(axis=1)
    lowest = lowest[np.isfinite(lowest)]
    return float(np.median(lowest)) if lowest.size else None


def ground_offset_within(
    height_m: float | None, limit_m: float, below_limit_m: float | None = None
) -> float:
    """The ground calibration's offset, m, from the planted points' height ``height_m``
    (:func:`planted_ground_height_m`): that height where it is at most ``limit_m`` above the
    ground and ``below_limit_m`` (default ``limit_m``) below it, else 0 (and 0 for None).
    Higher, those points do not rest on that ground (a person lying on a bed, seated with the
    feet off the floor); deeper, they do not stand on it either."""
    below = limit_m if below_limit_m is None else below_limit_m
    return height_m if height_m is not None and -below <= height_m <= limit_m else 0.0


def grasp_gap_m(
    hand_in: ContactInputs, sides, carried: np.ndarray, limit_m: float
) -> dict[str, float]:
    """Per hand, how far its points float off the object while the object is carried, m.

    Per frame, the signed distance of the hand's nearest point (``sides`` (C,): each point's
    ``"left"`` / ``"right"``); the median over the ``carried`` (T,) frames where it is within
    ``limit_m``. 0 for a hand within ``limit_m`` in fewer than half of the carried frames (it
    does not hold the object), a median ≤ 0 (touching or inside: the law's buffer and its
    deep-penetration gate handle those) or ``limit_m`` = 0.
    """
    gaps = {}
    carried = np.asarray(carried, dtype=bool)
    for side in ("left", "right"):
        mask = np.array([s == side for s in sides], dtype=bool)
        if not mask.any() or not carried.any() or limit_m <= 0:
            gaps[side] = 0.0
            continue
        nearest = hand_in.signed_distance_m[carried][:, mask].min(axis=1)
        near = nearest[nearest <= limit_m]
        gap = float(np.median(near)) if 2 * near.size >= nearest.size else 0.0
        gaps[side] = max(gap, 0.0)
    return gaps


OBJECT_REST_MIN_S = 0.5
"""An object must rest on (or slide along) the scene for this long, s, before
:func:`object_rest_gap_m` takes its height over the scene for a registration error."""


def object_rest_gap_m(obj_scene: ContactInputs, limit_m: float, min_frames: int) -> float:
    """How far an object floats above the static scene where it rests on it, m.

    Per frame, the object's lowest point (the least ``signed_distance_m`` of
    ``obj_scene``, its scene candidates) and that point's speed along the surface normal. The
    frames where the point is within ``limit_m`` of the surface (above or below it) and moves
    along the normal slower than :data:`PLANTED_SPEED_MPS` rest on the scene: a box standing
    or pushed along the floor (one being lifted or set down leaves or nears it faster). The
    median gap over those frames where there are at least ``min_frames``; 0 for fewer, a
    median ≤ 0 (touching or sunk: the law's buffer and deep-penetration gate handle those) or
    ``limit_m`` = 0. An object mesh or pose registered a few mm too high otherwise leaves a
    box on the floor unable to stand on it: the hands carried its whole weight.
    """
    distance = np.asarray(obj_scene.signed_distance_m)
    if limit_m <= 0 or distance.size == 0:
        return 0.0
    frames = np.arange(len(distance))
    lowest = distance.argmin(axis=1)
    gap = distance[frames, lowest]
    normal_speed = np.abs(
        np.sum(obj_scene.v_rel_mps[frames, lowest] * obj_scene.normal[frames, lowest], axis=-1)
    )
    resting = (np.abs(gap) <= limit_m) & (normal_speed < PLANTED_SPEED_MPS)
    if resting.sum() < max(min_frames, 1):
        return 0.0
    return max(float(np.median(gap[resting])), 0.0)


RESTING_PARTS = ("foot", "seat")
"""Parts (:func:`forcelabel.layout.part_of_joint`) whose points the rest calibration moves the
scene out to (:func:`resting_gaps_m`): soles, buttocks and thighs; not hands or the back,
which hover near a table or a backrest as often as they lean on one."""
SOLE_PARTS = ("foot",)
"""Resting parts whose group may rest pitched (:func:`resting_gaps_m`'s ``soles``): along
a line under the sole's long axis, not only on its lowest point."""
MIN_SOLE_SPAN_M = 0.04
"""Two sole points at least this far apart along the sole's long axis, m, may carry the line
it rests on (heel to ball 13–18 cm, ball to toe 4–6 cm; a heel's medial and lateral points,
apart across the foot, cannot pitch it)."""


def resting_groups(parts, sides) -> np.ndarray:
    """(C,) int: the rest calibration's group of each scene point, one per part of
    :data:`RESTING_PARTS` and side (``parts``, ``sides`` (C,), as
    :class:`forcelabel.contact_points.ContactPoints` gives them: a foot, the buttocks, a
    thigh); −1 for the others."""
    keys = [(part, side) if part in RESTING_PARTS else None for part, side in zip(parts, sides)]
    known = list(dict.fromkeys(k for k in keys if k is not None))
    return np.array([known.index(k) if k is not None else -1 for k in keys], dtype=np.int64)


def resting_gaps_m(
    scene_in: ContactInputs, groups: np.ndarray, law: ContactLawConfig, tolerance_m: float,
    soles=(),
) -> np.ndarray:  # fmt: skip
    """(T, C) m: per frame, how far the scene's surface is moved out to each point (< 0: in),
    where its body part rests on the scene but floats above it, or sinks deep into it, in the
    capture: the rest calibration (``law``'s ``rest_calibration_m``, ``rest_pitch_rad``,
    ``sink_calibration_m``, ``v0_mps``; ``tolerance_m`` the solver's touch tolerance).

    Per group of :func:`resting_groups` (``groups`` (C,)) and frame, ``u`` is its lowest
    point's signed distance minus ``tolerance_m``, and every point of the group rests ``u``
    lower (the part moves as one). A group in ``soles`` (group ids, the feet:
    :data:`SOLE_PARTS`) may rest pitched instead, by up to ``rest_pitch_rad``: each point rests
    by the highest line under the sole's ``d − tolerance_m`` along its long axis
    (:func:`_sole_line_m`), so a sole whose heel a pose error lifted rests on heel and ball;
    by ``u`` again, linearly, as the line's pitch goes from ``rest_pitch_rad`` to twice it (a
    heel truly raised keeps its height) and as the faster of the line's two points goes from
    ``v0`` to twice it (a heel rising in push-off). The gap is that rest ``r`` where ``0 < r ≤
    rest_calibration_m``, fading linearly to 0 at twice it (the moved distance stays
    continuous and increasing in the measured one), times how planted the part is: 1 while
    its lowest point moves slower than ``v0`` (its whole velocity, so a foot being lifted is
    not planted from about 0.5 mm up), 0 from twice it, linearly between.

    A part whose lowest point is deeper in the scene than the deep-penetration gate's open
    range, ``d1 − 4 / β`` (22 mm at the defaults; the gate passes 98 % there), is in contact
    whatever its speed (a soft cushion, a seat or floor registered too high): the surface is
    moved in to that depth, by at most ``sink_calibration_m``, fading out by twice it. 0 for
    points in no group, with both limits 0.
    """
    d = scene_in.signed_distance_m
    T = d.shape[0]
    gaps = np.zeros(d.shape)
    frames = np.arange(T)
    groups = np.asarray(groups)
    speed = np.linalg.norm(scene_in.v_rel_mps, axis=-1)  # (T, C) m/s
    planted = np.clip(2.0 - speed / max(law.v0_mps, 1e-9), 0.0, 1.0)
    limit, sink_limit = law.rest_calibration_m, law.sink_calibration_m
    free = max(law.d1_m - 4.0 / law.beta_per_m, 0.0)  # m, the depth a part may sink to
    for g in np.unique(groups[groups >= 0]):
        idx = np.flatnonzero(groups == g)
        low = idx[np.argmin(d[:, idx], axis=1)]
        if limit > 0:
            rest = np.repeat(d[frames, low, None] - tolerance_m, len(idx), axis=1)  # (T, k)
            if g in soles and law.rest_pitch_rad > 0:
                line, ends, slope = _sole_line_m(
                    scene_in.points_W[:, idx], d[:, idx] - tolerance_m, scene_in.normal[:, idx]
                )
                on_line = planted[:, idx][frames[:, None], ends].min(axis=1)  # (T,)
                on_line = on_line * np.clip(2.0 - slope / np.tan(law.rest_pitch_rad), 0.0, 1.0)
                rest = rest + on_line[:, None] * (line - rest)
            fade = np.clip(2.0 - rest / limit, 0.0, 1.0)
            gaps[:, idx] = np.where(rest > 0, rest * fade, 0.0) * planted[frames, low, None]
        if sink_limit > 0:
            depth = d[frames, low] + free  # < 0: deeper than the gate's open range
            sunk = depth < 0
            sink = depth * np.clip(2.0 + depth / sink_limit, 0.0, 1.0)
            gaps[:, idx] = np.where(sunk[:, None], sink[:, None], gaps[:, idx])
    return gaps


def _sole_line_m(
    points_W: np.ndarray, height_m: np.ndarray, normal: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(line (T, k) m, ends (T, 2) int, slope (T,))``: per frame, the highest line under a
    sole's points' heights ``height_m`` (T, k) along its long axis, at each point, the two
    points it passes through and its slope ``|dh/ds|`` (the tangent of its pitch): of the
    lines through two points at least :data:`MIN_SOLE_SPAN_M` apart along the axis that pass
    under every point, and the flat one through the lowest (its ends both that point), the
    highest at the points' centroid (where a sole pitched by a pose error rests). The long
    axis: the principal axis of the points ``points_W`` (T, k, 3) m in the tangent plane of
    their mean ``normal`` (T, k, 3)."""
    from itertools import combinations

    n = normal.mean(axis=1)
    n = n / _length(n)[:, None]
    other = np.where(np.abs(n[:, :1]) < 0.9, [[1.0, 0.0, 0.0]], [[0.0, 1.0, 0.0]])
    e1 = np.cross(n, other)
    e1 = e1 / _length(e1)[:, None]
    rel = points_W - points_W.mean(axis=1, keepdims=True)
    tangent = np.stack([(rel * e1[:, None]).sum(-1), (rel * np.cross(n, e1)[:, None]).sum(-1)], -1)
    axis = np.linalg.eigh(np.einsum("tki,tkj->tij", tangent, tangent))[1][..., -1]  # (T, 2)
    s = (tangent * axis[:, None]).sum(-1)  # (T, k) m along the axis, 0 at the centroid
    best = np.repeat(height_m.min(axis=1, keepdims=True), height_m.shape[1], axis=1)
    best_at_centre = best[:, 0].copy()
    ends = np.repeat(np.argmin(height_m, axis=1)[:, None], 2, axis=1)
    best_slope = np.zeros(len(height_m))
    for i, j in combinations(range(height_m.shape[1]), 2):
        span = s[:, j] - s[:, i]
        spans = np.abs(span) >= MIN_SOLE_SPAN_M
        slope = (height_m[:, j] - height_m[:, i]) / np.where(spans, span, 1.0)
        centre = height_m[:, i] - slope * s[:, i]
        line = centre[:, None] + slope[:, None] * s
        higher = spans & (line <= height_m + 1e-12).all(axis=1) & (centre > best_at_centre)
        best[higher], best_at_centre[higher] = line[higher], centre[higher]
        ends[higher], best_slope[higher] = (i, j), np.abs(slope[higher])
    return best, ends, best_slope


def point_gaps_m(gaps_m: dict | None, sides) -> np.ndarray:
    """(C,) m, each point's hand's gap from :func:`grasp_gap_m` (``gaps_m``, None: none) by
    the points' ``sides``; 0 for a point on no hand that has one."""
    return np.array([(gaps_m or {}).get(side, 0.0) for side in sides], dtype=float)


def surface_moved_out(inputs, gap_m):
    """``inputs`` (these :class:`ContactInputs` or their torch twin) with the surface moved
    ``gap_m`` m (an array of the same kind, (C,) or per frame (T, C)) out along its normal at
    each point: ``x + g n``, ``p̃ − g n``, ``d − g``. The velocity ``ṗ̃`` stays (a rotating
    object's material velocity there changes by ``ω × g n``: 1 cm/s at 0.5 rad/s and 2 cm;
    a per-frame gap's rate, a capture's height error, is not a motion of the surface)."""
    shift = inputs.normal * gap_m[..., None]
    return dataclasses.replace(
        inputs,
        nearest_W=inputs.nearest_W + shift,
        p_rel_m=inputs.p_rel_m - shift,
        signed_distance_m=inputs.signed_distance_m - gap_m,
    )


def sliding_push_N(object_force_W, object_scene, mu: float, law: ContactLawConfig):
    """``(push (..., 3) N world, slides (...) bool)``: the force the human applies to an object
    that slides on the static scene with the known Coulomb friction ``mu`` (0 in frames where
    it does not slide), and the frames where it slides. Written once for NumPy arrays and
    torch tensors alike (``object_scene`` a :class:`ContactInputs` or its torch twin,
    :class:`forcelabel.torch_dyn.geometry.ContactInputs`; leading shape ``(..., C)``).

    ``object_force_W`` (..., 3) N is the total force the object's motion needs,
    ``m (a − g)``. Where the object slides as a whole (the mean tangential velocity of its
    points within ``d0`` of the scene faster than ``law.object_scene_slide_mps``: a corner
    that moves only because capture noise turns the object does not count), the scene gives
    ``N n − μ N v̂`` (``n`` the mean normal of those points, ``v̂`` the mean velocity's
    direction, ``N`` what the needed force asks along ``n``, assuming the human carries none
    of the weight) and the human the rest. Coulomb's direction is noise near zero speed, so
    the push enters linearly from the threshold to twice it (:func:`slide_ramp`). It
    turns the static friction towards what each contact must give
    (:func:`forcelabel.labeling.prepare_stages`): the feet's towards the push's reaction
    (a person pushing a box at constant speed has ``a_com − g`` vertical and the feet no
    direction for the friction that holds them against the push), and the hands' towards
    the push itself instead of the object's ``−(a − g)`` (which points up and let the palms
    on the back of a sliding box lift it by friction, lowering the floor's μ N).
    """
    normal = object_scene.normal
    touching = object_scene.signed_distance_m <= law.d0_m
    mean_n = (normal * touching[..., None]).sum(-2)
    mean_n = mean_n / _length(mean_n).clip(1e-12)[..., None]
    mean_v = slide_velocity(object_scene.v_rel_mps, normal, touching)
    speed = _length(mean_v)
    direction = mean_v / speed.clip(1e-12)[..., None]
    N = (object_force_W * mean_n).sum(-1).clip(0.0)
    scene = N[..., None] * (mean_n - mu * direction)
    ramp = slide_ramp(speed, law.object_scene_slide_mps)  # 0 where it does not slide
    return ramp[..., None] * (object_force_W - scene), speed > law.object_scene_slide_mps


def push_reaction_sources(push_N, slides, body_mass_kg: float, object_mass_kg: float, hand_source):
    """How a sliding object's push (:func:`sliding_push_N`: ``push_N`` (..., 3) N, ``slides``
    (...) bool) turns the static-friction sources (NumPy or torch): ``(body_shift (..., 3),
    hand_source (..., Co, 3))``, m/s². The feet's source ``a_com − g`` gains
    ``push / m_body`` (the feet hold the body against the push's reaction); the hands'
    becomes ``−push / m_object`` where the object slides (the force on the human), else stays
    ``hand_source``."""
    on_hand = -push_N[..., None, :] / object_mass_kg
    condition = slides[..., None, None]
    if isinstance(condition, np.ndarray):
        on_hand = np.where(condition, on_hand, hand_source)
    else:  # torch: self where condition, else the other
        on_hand = on_hand.where(condition, hand_source)
    return push_N / body_mass_kg, on_hand


def _length(v):
    """(...) the Euclidean length of ``v`` (..., 3), NumPy or torch; its square root is
    kept off 0 by 1e-24 (1e-12 in ``v``'s unit) so that a torch gradient at rest is finite."""
    return ((v * v).sum(-1) + 1e-24) ** 0.5


def tangential(v, normal):
    """(..., 3) the part of ``v`` (..., 3) along the surface: its ``normal`` (..., 3, unit)
    component removed (same units as ``v``; NumPy or torch)."""
    return v - (v * normal).sum(-1)[..., None] * normal


def slide_velocity(v_rel_mps, normal, touching):
    """(..., 3) m/s, world: how an object slides as a whole, the mean over its ``touching``
    (..., C) points of their velocities ``v_rel_mps`` (..., C, 3) along the surface
    (``normal`` (..., C, 3) removed); 0 in frames where none touches (NumPy or torch)."""
    v_tangent = tangential(v_rel_mps, normal)
    count = touching.sum(-1).clip(1)[..., None]
    return (v_tangent * touching[..., None]).sum(-2) / count


def slide_ramp(speed_mps, threshold_mps: float):
    """How much of a sliding object's push counts, 0..1: 0 up to ``threshold_mps``, 1 from
    twice it, linear between (m/s in, dimensionless out; NumPy or torch).

    >>> slide_ramp(np.array([0.005, 0.015, 0.03]), 0.01).tolist()
    [0.0, 0.5, 1.0]
    """
    return (speed_mps / threshold_mps - 1.0).clip(0.0, 1.0)
