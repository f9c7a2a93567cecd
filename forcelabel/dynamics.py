"""Inverse dynamics, centre of mass and point Jacobians of the body, in the label layout.

Label layout of a generalized force (physics.md §2), 75 entries: joints 1..23 × 3 (N·m, in the
joint's local frame), then the root torque (3, N·m, world axes, about the pelvis joint), then
the root force (3, N, world). Its power-conjugate generalized velocity ``u`` is: joint angular
velocities (local, rad/s), root angular velocity (world, rad/s), velocity of the pelvis joint
(world, m/s). With Pinocchio's free-flyer ``v = (v_B, ω_B)`` in the pelvis frame B,

    u = P(q) v,   P = [[0, 0, I₆₉], [0, R_WB, 0], [R_WB, 0, 0]],   τ_label = P τ_pin,

and, P being orthogonal, ``J_label = J_pin Pᵀ`` for any Jacobian, so
``τ_label = (M q̈ + C + G)_label`` and ``J_labelᵀ f`` are the same physics as Pinocchio's.

Frames (monogram): W world, B pelvis, J_j joint j, C a contact point. ``p_WC`` is the world
position of point C, ``J_WC`` the (3, 75) Jacobian of its world velocity w.r.t. ``u``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from forcelabel.body import Body, pin_joint_id
from forcelabel.kinematics import Trajectory
from forcelabel.layout import TAU_JOINTS as JOINTS
from forcelabel.layout import TAU_ROOT_FORCE as ROOT_FORCE
from forcelabel.layout import TAU_ROOT_TORQUE as ROOT_TORQUE
from forcelabel.skeleton import NUM_JOINTS, NV


def to_label_layout(x_pin: np.ndarray, R_WB: np.ndarray) -> np.ndarray:
    """Map (..., 75) Pinocchio-ordered forces/velocities to the label layout (see module doc).

    ``R_WB`` (..., 3, 3) is the pelvis orientation. Works for ``τ`` and ``v`` alike (P is
    orthogonal); for Jacobians use :func:`jacobian_to_label_layout`.
    """
    out = np.zeros_like(x_pin)
    out[..., JOINTS] = x_pin[..., 6:]
    out[..., ROOT_TORQUE.start : ROOT_FORCE.stop] = free_flyer_to_world(x_pin[..., 0:6], R_WB)
    return out


def free_flyer_to_world(x_local: np.ndarray, R_WB: np.ndarray) -> np.ndarray:
    """(..., 6) a free-flyer's Pinocchio entries ``(linear, angular)`` in its local frame B →
    ``(angular, linear)`` in world axes: ``(R_WB x[3:6], R_WB x[0:3])``.

    For the free-flyer rows of ``M q̈ + C + G`` this is the wrench ``(torque about B's origin,
    N·m; force, N)`` in world axes (the body's root entries, an object's required wrench);
    ``R_WB`` (..., 3, 3) is B's orientation.
    """
    return np.concatenate(
        [
            np.einsum("...ij,...j->...i", R_WB, x_local[..., 3:6]),
            np.einsum("...ij,...j->...i", R_WB, x_local[..., 0:3]),
        ],
        axis=-1,
    )


def inverse_dynamics(
    model: pin.Model, traj: Trajectory, joint_jacobians: bool = False
) -> tuple[np.ndarray, ...]:
    """Per frame of ``traj``, Pinocchio's ``M q̈ + C + G`` (T, nv) (RNEA, Pinocchio ordering)
    and the centre of mass (T, 3) m and its acceleration (T, 3) m/s², world; with
    ``joint_jacobians`` also the stacked joint Jacobians ``data.J`` (T, 6, nv) and their time
    derivative (T, 6, nv), world-aligned, in the same pass over the frames (one loop: the
    separate pass cost 20 % of :func:`body_dynamics`)."""
    data = model.createData()
    num_frames = traj.num_frames
    tau_pin = np.zeros((num_frames, model.nv))
    com = np.zeros((num_frames, 3))
    acom = np.zeros((num_frames, 3))
    if joint_jacobians:
        jac = np.zeros((num_frames, 6, model.nv))
        djac = np.zeros((num_frames, 6, model.nv))
    for t in range(num_frames):
        q, v, a = traj.q[t], traj.v[t], traj.a[t]
        tau_pin[t] = pin.rnea(model, data, q, v, a)
        com[t] = pin.centerOfMass(model, data, q, v, a, False)
        acom[t] = data.acom[0]
        if joint_jacobians:
            djac[t] = pin.computeJointJacobiansTimeVariation(model, data, q, v)
            jac[t] = data.J
    if joint_jacobians:
        return tau_pin, com, acom, jac, djac
    return tau_pin, com, acom


def jacobian_to_label_layout(J_pin: np.ndarray, R_WB: np.ndarray) -> np.ndarray:
    """``J_label = J_pin Pᵀ`` for Jacobians (..., k, 75); ``R_WB`` (..., 3, 3) broadcastable."""
    out = np.zeros_like(J_pin)
    out[..., JOINTS] = J_pin[..., 6:]
    out[..., ROOT_TORQUE] = J_pin[..., 3:6] @ np.swapaxes(R_WB, -1, -2)
    out[..., ROOT_FORCE] = J_pin[..., 0:3] @ np.swapaxes(R_WB, -1, -2)
    return out


@dataclass(frozen=True)
class BodyDynamics:
    """Per-frame dynamics of the body along a trajectory.

    Attributes
    ----------
    tau_id : (T, 75) ``M q̈ + C + G`` in the label layout (N·m / N): the generalized force the
        joints and the root would need with no external force at all.
    com_W : (T, 3) m, whole-body centre of mass, world.
    acom_W : (T, 3) m/s², its acceleration, world.
    R_WB : (T, 3, 3) pelvis orientation.
    joint_pos_W : (T, 24, 3) m, joint positions, world.
    joint_rot_W : (T, 24, 3, 3) joint frame orientations, world.
    jacobian_W : (T, 6, 75) Pinocchio's stacked joint Jacobian (``data.J``): column i is the
        spatial velocity (linear at the world origin, then angular; world axes) of velocity
        entry i, Pinocchio ordering. Input of :func:`point_jacobians`.
    djacobian_W : (T, 6, 75) its time derivative (``data.dJ``), 1/s.
    v, a : (T, 75) the trajectory's Pinocchio velocities and accelerations.
    """

    tau_id: np.ndarray
    com_W: np.ndarray
    acom_W: np.ndarray
    R_WB: np.ndarray
    joint_pos_W: np.ndarray
    joint_rot_W: np.ndarray
    jacobian_W: np.ndarray
    djacobian_W: np.ndarray
    v: np.ndarray
    a: np.ndarray


def rotation_columns(model: pin.Model) -> np.ndarray:
    """(24, 3) Pinocchio velocity indices of each SMPL joint's angular velocity."""
    cols = [model.joints[pin_joint_id(j)].idx_v for j in range(NUM_JOINTS)]
    cols[0] += 3  # free-flyer: (linear, angular)
    return np.array(cols)[:, None] + np.arange(3)[None, :]


def support_mask(model: pin.Model) -> np.ndarray:
    """(24, 24) bool: ``[j, k]`` is True when joint k moves joint j's frame (k ancestor or j)."""
    mask = np.zeros((NUM_JOINTS, NUM_JOINTS), dtype=bool)
    for j in range(NUM_JOINTS):
        for joint_id in model.supports[pin_joint_id(j)]:
            if joint_id > 0:
                mask[j, joint_id - 1] = True
    return mask


def joint_poses_from_jacobian(model: pin.Model, jacobian_W: np.ndarray):
    """Joint orientations (T, 24, 3, 3) and positions (T, 24, 3) read off ``data.J``.

    For a rotational joint k at ``o_k`` with world orientation ``R_k``, its WORLD-frame Jacobian
    columns are ``(J_lin; J_ang) = ([o_k]× R_k; R_k)`` (a rotation about ``o_k`` seen at the
    world origin), so ``R_k = J_ang`` and ``[o_k]× = J_lin R_kᵀ``. Reading them here saves 48
    Python-level ``data.oMi`` accesses per frame (≈ 28 µs, 10× the RNEA itself).
    """
    cols = rotation_columns(model)  # (24, 3)
    R = np.swapaxes(jacobian_W[:, 3:6, cols], 1, 2)  # (T, 24, 3, 3): [t, j] = J_ang[:, cols_j]
    L = np.swapaxes(jacobian_W[:, 0:3, cols], 1, 2)
    S = L @ np.swapaxes(R, -1, -2)  # [o]×
    o = 0.5 * np.stack(
        [S[..., 2, 1] - S[..., 1, 2], S[..., 0, 2] - S[..., 2, 0], S[..., 1, 0] - S[..., 0, 1]],
        axis=-1,
    )
    return R, o


def body_dynamics(body: Body, traj: Trajectory) -> BodyDynamics:
    """Inverse dynamics, COM and joint Jacobians of every frame (three Pinocchio calls a frame)."""
    model = body.model
    tau_pin, com, acom, jac, djac = inverse_dynamics(model, traj, joint_jacobians=True)
    joint_rot, joint_pos = joint_poses_from_jacobian(model, jac)
    R_WB = joint_rot[:, 0]
    return BodyDynamics(
        to_label_layout(tau_pin, R_WB),
        com,
        acom,
        R_WB,
        joint_pos,
        joint_rot,
        jac,
        djac,
        traj.v,
        traj.a,
    )


def point_positions(dyn: BodyDynamics, joint: np.ndarray, offset_m: np.ndarray) -> np.ndarray:
    """World positions ``p_WC`` (T, C, 3) m of points fixed at ``offset_m`` (C, 3) in joints."""
    return dyn.joint_pos_W[:, joint] + np.einsum(
        "tcij,cj->tci", dyn.joint_rot_W[:, joint], offset_m
    )


def point_jacobians(
    body: Body, dyn: BodyDynamics, joint: np.ndarray, offset_m: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """World positions (T, C, 3) m and label-layout Jacobians ``J_WC`` (T, C, 3, 75) of points.

    ``J_WC u`` is the world velocity (m/s) of point C, and ``J_WCᵀ f`` the label-layout
    generalized force of a world force ``f`` (N) applied at C. Each block comes from Pinocchio's
    WORLD-frame joint Jacobian ``(J_lin; J_ang)``: ``J_WC = J_lin − [p_WC]× J_ang`` on the
    columns of the joints that move C (zero elsewhere), then ``Pᵀ`` on the right.
    """
    joint = np.asarray(joint, dtype=np.int64)
    p = point_positions(dyn, joint, offset_m)
    num_frames, num_points = p.shape[:2]
    J_out = np.zeros((num_frames, num_points, 3, NV))
    support = support_mask(body.model)[joint]  # (C, 24)
    for k in range(NUM_JOINTS):
        idx = np.nonzero(support[:, k])[0]
        if idx.size == 0:
            continue
        jv = body.model.joints[pin_joint_id(k)].idx_v
        nv = body.model.joints[pin_joint_id(k)].nv
        J_lin = dyn.jacobian_W[:, None, 0:3, jv : jv + nv]  # (T, 1, 3, nv)
        J_ang = dyn.jacobian_W[:, None, 3:6, jv : jv + nv]
        p_sel = p[:, idx, :, None]  # (T, n, 3, 1)
        cross = np.stack(
            [
                p_sel[:, :, 1] * J_ang[:, :, 2] - p_sel[:, :, 2] * J_ang[:, :, 1],
                p_sel[:, :, 2] * J_ang[:, :, 0] - p_sel[:, :, 0] * J_ang[:, :, 2],
                p_sel[:, :, 0] * J_ang[:, :, 1] - p_sel[:, :, 1] * J_ang[:, :, 0],
            ],
            axis=2,
        )  # (T, n, 3, nv) = [p]× J_ang
        block = J_lin - cross
        if k == 0:  # free-flyer: local (v_B, ω_B) columns → world root force / torque columns
            R_T = np.ascontiguousarray(np.swapaxes(dyn.R_WB, -1, -2))[:, None]
            J_out[:, idx, :, ROOT_FORCE] = np.ascontiguousarray(block[..., 0:3]) @ R_T
            J_out[:, idx, :, ROOT_TORQUE] = np.ascontiguousarray(block[..., 3:6]) @ R_T
        else:
            J_out[:, idx, :, jv - 6 : jv - 6 + nv] = block
    return p, J_out


def point_motion(
    body: Body, dyn: BodyDynamics, joint: np.ndarray, offset_m: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """World position (m), velocity (m/s) and classical acceleration (m/s²) of body points.

    Each joint's WORLD spatial velocity ``(v_O, ω)`` is the sum over the joints that move it of
    ``J_k v_k``, and its spatial acceleration ``(v̇_O, ω̇)`` of ``J_k a_k + J̇_k v_k``; then
    ``ṗ = v_O + ω × p`` and ``p̈ = v̇_O + ω̇ × p + ω × ṗ``. Shapes (T, C, 3).
    """
    joint = np.asarray(joint, dtype=np.int64)
    model = body.model
    contrib_v = np.zeros((dyn.v.shape[0], NUM_JOINTS, 6))
    contrib_a = np.zeros_like(contrib_v)
    for k in range(NUM_JOINTS):
        jm = model.joints[pin_joint_id(k)]
        cols = slice(jm.idx_v, jm.idx_v + jm.nv)
        J, dJ = dyn.jacobian_W[:, :, cols], dyn.djacobian_W[:, :, cols]
        contrib_v[:, k] = np.einsum("tij,tj->ti", J, dyn.v[:, cols])
        contrib_a[:, k] = np.einsum("tij,tj->ti", J, dyn.a[:, cols]) + np.einsum(
            "tij,tj->ti", dJ, dyn.v[:, cols]
        )
    support = support_mask(model)[joint].astype(float)  # (C, 24)
    V, A = support @ contrib_v, support @ contrib_a  # (T, C, 6): Σ over the joints that move C
    p = point_positions(dyn, joint, offset_m)
    w = V[..., 3:6]
    p_dot = V[..., 0:3] + np.cross(w, p)
    p_ddot = A[..., 0:3] + np.cross(A[..., 3:6], p) + np.cross(w, p_dot)
    return p, p_dot, p_ddot


def generalized_force(J_WC: np.ndarray, f_W: np.ndarray) -> np.ndarray:
    """Label-layout generalized force (T, 75) of world forces ``f_W`` (T, C, 3) N at points."""
    return np.einsum("tcik,tci->tk", J_WC, f_W)
