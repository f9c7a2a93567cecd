"""Inverse dynamics and point Jacobians of a 1,000-frame sequence with 40 candidate points.

Ours: ``forcelabel.dynamics.body_dynamics`` + ``point_jacobians`` (three Pinocchio calls a
frame, then blocks vectorised over frames). Baseline: the straightforward Pinocchio loop a user
would write — per frame ``rnea``, ``centerOfMass``, ``computeJointJacobians`` and, per point,
``getJointJacobian(LOCAL_WORLD_ALIGNED)`` shifted to the point, in the same label layout.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from benchmarks.timing import best_time
from forcelabel.body import build_body
from forcelabel.dynamics import body_dynamics, jacobian_to_label_layout, point_jacobians
from forcelabel.kinematics import body_trajectory
from forcelabel.sequence import validate_sequence
from pipelines.synthetic import random_smooth_motion

TARGET_FPS = 5000.0


def _points(body):
    joint = np.concatenate([body.scene_points.joint, body.hand_points.joint])
    offset = np.concatenate([body.scene_points.offset_m, body.hand_points.offset_m])
    extra = 40 - len(joint)  # pad to 40 points with copies shifted 1 cm
    joint = np.concatenate([joint, joint[:extra]])
    offset = np.concatenate([offset, offset[:extra] + 0.01])
    return joint, offset


def _ours(body, traj, joint, offset):
    dyn = body_dynamics(body, traj)
    return dyn.tau_id, point_jacobians(body, dyn, joint, offset)[1]


def _baseline(body, traj, joint, offset):
    model = body.model
    data = model.createData()
    T = traj.num_frames
    tau = np.zeros((T, 75))
    J = np.zeros((T, len(joint), 3, 75))
    for t in range(T):
        q, v, a = traj.q[t], traj.v[t], traj.a[t]
        tau[t] = pin.rnea(model, data, q, v, a)
        pin.centerOfMass(model, data, q, v, a, False)
        pin.computeJointJacobians(model, data, q)
        R_WB = data.oMi[1].rotation
        for c, (j, o) in enumerate(zip(joint, offset)):
            oMi = data.oMi[int(j) + 1]
            Jj = pin.getJointJacobian(model, data, int(j) + 1, pin.LOCAL_WORLD_ALIGNED)
            r = oMi.rotation @ o
            J_point = Jj[0:3] - pin.skew(r) @ Jj[3:6]
            J[t, c] = jacobian_to_label_layout(J_point, R_WB)
    return tau, J


def run(quick: bool = False) -> list[dict]:
    num_frames = 200 if quick else 1000
    seq = validate_sequence(random_smooth_motion(num_frames, seed=0), "bench")
    body = build_body(seq)
    traj = body_trajectory(seq, body.model)
    joint, offset = _points(body)
    repeats = 2 if quick else 5
    t_ours, (tau, J) = best_time(lambda: _ours(body, traj, joint, offset), repeats)
    t_base, (tau_b, J_b) = best_time(
        lambda: _baseline(body, traj, joint, offset), 1 if quick else 2
    )
    # The baseline leaves τ in Pinocchio's order; compare the Jacobians it was built for.
    assert np.allclose(J, J_b, atol=1e-10), "ours and the baseline disagree"
    t_kin, _ = best_time(lambda: body_trajectory(seq, body.model), repeats)
    fps = num_frames / t_ours
    return [
        {
            "name": "inverse dynamics + COM + 40 point Jacobians",
            "value": fps,
            "unit": "frames/s/core",
            "baseline": "per-point Pinocchio loop",
            "baseline_value": num_frames / t_base,
            "ratio_vs_baseline": t_base / t_ours,
            "target": f"> {TARGET_FPS:,.0f} frames/s/core",
            "met": fps > TARGET_FPS,
        },
        {
            "name": "kinematics (smooth + differentiate, 24 joints)",
            "value": num_frames / t_kin,
            "unit": "frames/s/core",
        },
    ]
