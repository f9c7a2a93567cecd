"""One sequence from ``seq.npz`` to force labels: every stage in order, and the quality figures.

sequence → body → kinematics → dynamics → geometry → contact inputs → solve → labels. The
labels' names and layouts are the output contract of ``forcelabel solve`` (see
:data:`OUTPUT_KEYS`); every physical array is in world axes and SI units unless its docstring
says otherwise.
"""

from __future__ import annotations

import json
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from forcelabel import __version__
from forcelabel.body import build_body
from forcelabel.config import Config
from forcelabel.contact_geometry import ContactInputs, hand_contact_inputs, scene_contact_inputs
from forcelabel.contact_law import evaluate
from forcelabel.dynamics import JOINTS, body_dynamics
from forcelabel.kinematics import body_trajectory, object_trajectory
from forcelabel.object_model import build_object, contact_wrench_W, object_dynamics
from forcelabel.solve import ProblemData, SolveResult, solve_coefficients

OUTPUT_KEYS = (
    "tau",
    "lambda_s",
    "lambda_o",
    "A",
    "B",
    "H",
    "points_s",
    "points_o",
    "names_s",
    "names_o",
    "residual_root",
    "residual_obj",
    "meta",
)
CONTACT_THRESHOLD_FRACTION = 0.01
"""A frame "has contact" when some point's normal force exceeds this fraction of body weight."""
QUALITY_MEDIAN_ROOT_FORCE = 0.01
"""Pass/fail threshold: median root residual force, fraction of body weight (physics.md §6)."""


@dataclass
class Labels:
    """The labels of one sequence (arrays named as in the output contract) and its summary."""

    arrays: dict
    quality: dict
    meta: dict

    def save(self, path: str | Path) -> Path:
        """Write ``.npz`` (all arrays plus ``meta`` as a JSON string)."""
        path = Path(path)
        np.savez(path, **self.arrays, meta=np.array(json.dumps(self.meta)))
        return path


def _geometry_columns(inputs: ContactInputs) -> np.ndarray:
    return np.concatenate(
        [inputs.p_rel_m, inputs.normal, inputs.v_rel_mps, inputs.friction_source], axis=2
    )


def _object_stage(seq, cfg: Config):
    from forcelabel.geometry.mesh import TriangleMesh
    from forcelabel.geometry.moving import MovingRigidMesh

    obj = seq.obj
    obj_body = build_object(obj, seq.gravity_mps2, seq.source)
    traj = object_trajectory(obj, seq.fps_hz, cfg.filter)
    dyn = object_dynamics(obj_body, traj)
    m = dyn.motion
    mesh = TriangleMesh.cached(obj.verts_m, obj.faces)
    scale = np.full(traj.num_frames, obj_body.scale)
    moving = MovingRigidMesh(
        mesh, m["R_WB"], m["p_W"], scale, m["v_W"], m["w_W"], m["a_W"], m["dw_W"]
    )
    return obj_body, dyn, moving


def label_sequence(seq, cfg: Config = Config(), body_model_file=None) -> Labels:
    """Solve a :class:`forcelabel.sequence.Sequence` and assemble its labels."""
    from forcelabel.geometry.scene import Scene

    start = time.perf_counter()
    body = build_body(seq, body_model_file=body_model_file)
    traj = body_trajectory(seq, body.model, cfg.filter)
    dyn = body_dynamics(body, traj)
    weight = body.total_mass_kg * float(np.linalg.norm(seq.gravity_mps2))
    scene = Scene.from_sequence(seq)
    scene_in = scene_contact_inputs(body, dyn, scene)
    T = seq.num_frames
    if seq.obj is not None:
        obj_body, obj_dyn, moving = _object_stage(seq, cfg)
        hand_in = hand_contact_inputs(body, dyn, moving, obj_dyn.acom_W, seq.gravity_mps2)
        obj_weight = obj_body.mass_kg * float(np.linalg.norm(seq.gravity_mps2))
        parts = [scene_in, hand_in]
        obj_wrench = obj_dyn.wrench_W
        lever_obj = hand_in.nearest_W - obj_dyn.origin_W[:, None, :]
    else:
        obj_body = obj_dyn = hand_in = None
        obj_weight = 1.0
        parts = [scene_in]
        obj_wrench = np.zeros((T, 6))
        lever_obj = np.zeros((T, 0, 3))
    pelvis = dyn.joint_pos_W[:, None, 0]
    data = ProblemData(
        geometry=np.concatenate([_geometry_columns(p) for p in parts], axis=1),
        lever_root_m=np.concatenate([p.points_W for p in parts], axis=1) - pelvis,
        joint_map=np.concatenate([p.jacobian[..., JOINTS] for p in parts], axis=1),
        tau_id=dyn.tau_id,
        obj_wrench=obj_wrench,
        lever_obj_m=lever_obj,
        weight_N=weight,
        obj_weight_N=obj_weight,
        num_scene=len(scene_in.names),
        num_hand=0 if hand_in is None else len(hand_in.names),
        has_object=hand_in is not None,
    )
    result = solve_coefficients(data, cfg)
    return _assemble(
        seq,
        cfg,
        body,
        dyn,
        scene_in,
        hand_in,
        obj_body,
        obj_dyn,
        result,
        weight,
        obj_weight,
        time.perf_counter() - start,
    )


def _assemble(
    seq,
    cfg,
    body,
    dyn,
    scene_in,
    hand_in,
    obj_body,
    obj_dyn,
    result: SolveResult,
    weight,
    obj_weight,
    wall_s,
) -> Labels:
    T = seq.num_frames
    Cs = len(scene_in.names)
    A = result.coeff[:, :Cs]
    lambda_s, normal_s = evaluate(
        cfg.contact_law,
        A,
        scene_in.p_rel_m,
        scene_in.normal,
        scene_in.v_rel_mps,
        scene_in.friction_source,
    )
    contacts = [(scene_in, lambda_s)]
    if hand_in is not None:
        B = result.coeff[:, Cs:]
        lambda_o, normal_o = evaluate(
            cfg.contact_law,
            B,
            hand_in.p_rel_m,
            hand_in.normal,
            hand_in.v_rel_mps,
            hand_in.friction_source,
        )
        contacts.append((hand_in, lambda_o))
        obj_applied = contact_wrench_W(obj_dyn.origin_W, hand_in.nearest_W, -lambda_o)
        residual_obj = obj_dyn.wrench_W - obj_applied
        points_o, names_o = hand_in.points_W, hand_in.names
    else:
        Co = len(body.hand_points)
        B = np.zeros((T, Co, 4))
        lambda_o = np.zeros((T, Co, 3))
        normal_o = np.zeros((T, Co))
        residual_obj = np.zeros((T, 6))
        points_o, names_o = np.zeros((T, Co, 3)), body.hand_points.names
    generalized = sum(np.einsum("tcik,tci->tk", inp.jacobian, lam) for inp, lam in contacts)
    tau = dyn.tau_id - generalized  # joints: the torques; root: what no contact explains
    residual_root = tau[:, 69:75]
    H = np.concatenate([dyn.joint_pos_W[:, 22], dyn.joint_pos_W[:, 23]], axis=1)
    arrays = {
        "tau": tau,
        "lambda_s": lambda_s,
        "lambda_o": lambda_o,
        "A": A,
        "B": B,
        "H": H,
        "points_s": scene_in.points_W,
        "points_o": points_o,
        "names_s": np.array(scene_in.names),
        "names_o": np.array(names_o),
        "residual_root": residual_root,
        "residual_obj": residual_obj,
    }
    quality = quality_summary(
        residual_root,
        residual_obj,
        np.concatenate([normal_s, normal_o], axis=1),
        weight,
        obj_weight,
        hand_in is not None,
        result,
        wall_s,
        T,
    )
    meta = {
        "forcelabel_version": __version__,
        "source": seq.source,
        "seq_name": seq.seq_name,
        "fps_hz": seq.fps_hz,
        "config": cfg.to_dict(),
        "config_digest": cfg.digest(),
        "body": body.describe(),
        "object": None if obj_body is None else obj_body.describe(),
        "solver": {
            "status": result.status,
            "iterations": result.iterations,
            "converged": result.converged,
            "solve_s": result.wall_s,
            "build_s": result.build_s,
        },
        "quality": quality,
    }
    return Labels(arrays, quality, meta)


def quality_summary(
    residual_root,
    residual_obj,
    normal_N,
    weight,
    obj_weight,
    has_object,
    result: SolveResult,
    wall_s: float,
    num_frames: int,
) -> dict:
    """Per-sequence quality figures (physics.md §6), JSON-ready."""
    f_root = np.linalg.norm(residual_root[:, 3:6], axis=1)
    t_root = np.linalg.norm(residual_root[:, 0:3], axis=1)
    f_obj = np.linalg.norm(residual_obj[:, 3:6], axis=1)
    median_root = float(np.median(f_root) / weight)
    return {
        "frames": int(num_frames),
        "wall_s": float(wall_s),
        "frames_per_s": float(num_frames / wall_s) if wall_s > 0 else float("inf"),
        "ipopt_status": list(result.status),
        "converged": bool(result.converged),
        "root_force_pct_bw_median": 100 * median_root,
        "root_force_pct_bw_p95": float(100 * np.percentile(f_root, 95) / weight),
        "root_torque_Nm_median": float(np.median(t_root)),
        "root_torque_Nm_p95": float(np.percentile(t_root, 95)),
        "object_force_pct_weight_median": float(100 * np.median(f_obj) / obj_weight)
        if has_object
        else None,
        "max_normal_force_N": float(normal_N.max()) if normal_N.size else 0.0,
        "min_normal_force_N": float(normal_N.min()) if normal_N.size else 0.0,
        "contact_frame_share": float(
            np.mean((normal_N > CONTACT_THRESHOLD_FRACTION * weight).any(axis=1))
        ),
        "passed": bool(result.converged and median_root <= QUALITY_MEDIAN_ROOT_FORCE),
        "pass_rule": "converged and median root residual force <= "
        f"{100 * QUALITY_MEDIAN_ROOT_FORCE:g} % body weight",
    }
