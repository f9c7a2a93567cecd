"""One sequence from ``seq.npz`` to force labels: every stage in order, and the quality figures.

sequence → body → kinematics → dynamics → geometry → contact inputs → solve → labels. The
labels' names and layouts are the output contract of ``forcelabel solve`` (see
:data:`OUTPUT_KEYS`); every physical array is in world axes and SI units unless its docstring
says otherwise.
"""

from __future__ import annotations

import dataclasses
import json
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from forcelabel import __version__
from forcelabel.body import build_body
from forcelabel.body_mass import mass_record
from forcelabel.config import Config
from forcelabel.contact_geometry import (
    OBJECT_REST_MIN_S,
    SOLE_PARTS,
    ContactInputs,
    grasp_gap_m,
    ground_offset_within,
    hand_contact_inputs,
    object_rest_gap_m,
    object_scene_inputs,
    planted_ground_height_m,
    point_gaps_m,
    push_reaction_sources,
    resting_gaps_m,
    resting_groups,
    scene_contact_inputs,
    sliding_push_N,
    surface_moved_out,
)
from forcelabel.dynamics import JOINTS, body_dynamics, generalized_force, point_motion
from forcelabel.kinematics import body_trajectory, object_trajectory
from forcelabel.layout import (
    GEOMETRY_COLUMNS,
    GEOMETRY_WIDTH,
    HAND_JOINTS,
    TAU_ROOT,
    WRENCH_FORCE,
    WRENCH_TORQUE,
)
from forcelabel.object_model import build_object, object_dynamics
from forcelabel.skeleton import JOINT_GROUPS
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
"""The output contract of ``forcelabel solve`` (issue #4)."""
EXTRA_KEYS = ("normal_force_s", "scene_offset_m")
"""Also written: the signed normal component (T, Cs) N of each scene force (> 0 pushes), and
the rest calibration (T, Cs) m (:attr:`Stages.scene_offset_m`)."""
OBJECT_SCENE_KEYS = ("obj_scene_force", "A_obj", "lambda_obj_s", "points_obj_s", "names_obj_s")
"""Written too when there is an object: its own scene-contact candidates (beyond the paper)."""
CONTACT_THRESHOLD_FRACTION = 0.01
"""A frame "has contact" when some point's normal force exceeds this fraction of body weight."""
QUALITY_MEDIAN_ROOT_FORCE = 0.01
"""Pass/fail threshold: median root residual force, fraction of body weight (physics.md §6)."""
SQUEEZE_FACTOR, SQUEEZE_MARGIN_N = 3.0, 20.0
"""Issue #8's squeeze limit per frame: the hands' summed normal force on the object (N) at
most ``SQUEEZE_FACTOR · m_o (g + ‖a_o‖) + SQUEEZE_MARGIN_N`` (m_o kg, a_o the object's COM
acceleration, m/s², world): three times what carrying it needs, and a firm grip."""


def hand_squeeze(
    hand_normal_N: np.ndarray, obj_mass_kg: float, obj_acc_W: np.ndarray, g: float
) -> tuple[np.ndarray, np.ndarray]:
    """``(squeeze, limit)``, each (T,) N: the hand points' summed compressive normal force
    on the object (``hand_normal_N`` (T, C), N; pulls count as 0) and the squeeze limit of
    :data:`SQUEEZE_FACTOR` for an object of ``obj_mass_kg`` accelerating at ``obj_acc_W``
    (T, 3) m/s² under gravity ``g`` (m/s²)."""
    squeeze = np.maximum(np.asarray(hand_normal_N, dtype=float), 0.0).sum(axis=1)
    acc_norm = np.linalg.norm(np.asarray(obj_acc_W, dtype=float), axis=1)
    return squeeze, SQUEEZE_FACTOR * obj_mass_kg * (g + acc_norm) + SQUEEZE_MARGIN_N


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
    """(T, C, GEOMETRY_WIDTH) the law's inputs, in :data:`forcelabel.layout.GEOMETRY_COLUMNS`'
    order (p_rel, normal, v_rel, friction source)."""
    out = np.zeros(inputs.p_rel_m.shape[:2] + (GEOMETRY_WIDTH,))
    for block, columns in zip(
        (inputs.p_rel_m, inputs.normal, inputs.v_rel_mps, inputs.friction_source),
        GEOMETRY_COLUMNS,
    ):
        out[..., columns] = block
    return out


@dataclass
class Stages:
    """What the stages before the solve produced for one sequence: the body and its
    dynamics, body weight (N), the contact inputs of each group, and with an object its body,
    dynamics and weight (N). Shared with :mod:`forcelabel.dyn_loss` (same physics)."""

    body: object
    dyn: object
    weight_N: float
    scene_in: ContactInputs
    scene_offset_m: np.ndarray
    """(T, Cs) m, per frame how far the scene's surface was moved out to each scene point
    (< 0: in) where its part (a foot, the buttocks, a thigh) rests on the scene but floats
    above it, rests pitched (a sole) or sinks deep into it: the rest calibration
    (:func:`forcelabel.contact_geometry.resting_gaps_m`), after ``ground_offset_m``;
    ``scene_in`` is already moved."""
    hand_in: ContactInputs | None = None
    obj_body: object = None
    obj_dyn: object = None
    obj_scene_in: ContactInputs | None = None
    obj_weight_N: float = 1.0
    ground_offset_m: float = 0.0
    """How far the static scene (ground plane, mesh, grid) was moved to the planted points
    (m, up > 0; :meth:`forcelabel.geometry.scene.Scene.shifted`)."""
    planted_height_m: float | None = None
    """How far above the ground plane the planted points rest, m, before the ground
    calibration and whatever its limits (None: no planted point on it;
    :func:`forcelabel.contact_geometry.planted_ground_height_m`)."""
    hand_offset_m: dict | None = None
    """Per hand (``"left"``, ``"right"``), how far the object's surface was moved out to it,
    m (:func:`forcelabel.contact_geometry.grasp_gap_m`); None without an object."""
    object_offset_m: float = 0.0
    """How far the object's scene surface was moved out to it, m, in every frame
    (:func:`forcelabel.contact_geometry.object_rest_gap_m`); 0 without an object."""
    object_scene_mu: float | None = None
    """The known object–scene Coulomb friction (None: unknown), from
    :func:`object_scene_friction`; ``object_scene_mu_source`` says where it came from."""
    object_scene_mu_source: str | None = None


def object_scene_friction(seq, cfg: Config) -> tuple[float | None, str | None]:
    """``(μ, source)``: the object–scene friction coefficient the solve is given, and where
    it came from — the sequence's ``obj_scene_friction`` (it wins), else ``[contact_law]
    object_scene_mu``, else ``(None, None)`` (unknown: the solve leaves it free)."""
    if seq.obj is None:
        return None, None
    if seq.obj.scene_friction is not None:
        return seq.obj.scene_friction, "seq.npz obj_scene_friction"
    if cfg.contact_law.object_scene_mu is not None:
        return float(cfg.contact_law.object_scene_mu), "config contact_law.object_scene_mu"
    return None, None


def prepare_stages(seq, cfg: Config, body_model_file) -> Stages:
    """Body, kinematics, dynamics, geometry and contact inputs of ``seq`` (every stage before
    the solve)."""
    from forcelabel.geometry.mesh import TriangleMesh
    from forcelabel.geometry.moving import MovingRigidMesh
    from forcelabel.geometry.scene import Scene
    from forcelabel.object_model import object_candidate_points

    body = build_body(seq, body_model_file=body_model_file)
    dyn = body_dynamics(body, body_trajectory(seq, body.model, cfg.filter))
    g = float(np.linalg.norm(seq.gravity_mps2))
    points = body.scene_points
    motion = point_motion(body, dyn, points.joint, points.offset_m)  # p, ṗ, p̈ (W)
    law = cfg.contact_law
    offset, limit, planted_height = 0.0, law.ground_calibration_m, None
    scene = Scene.from_sequence(seq)
    if seq.scene.ground_z_m is not None and limit > 0:
        # the capture's height error, from the planted points resting on the ground plane
        # (the scene's first surface; not those on a seat or a step), moves the whole scene
        on_ground = scene.nearest_surface(motion[0]) == 0
        ground_z = seq.scene.ground_z_m
        # a capture under the floor is calibrated as deep as a part may be sunk into it
        below = max(limit, law.sink_calibration_m)
        planted_height = planted_ground_height_m(motion[0], motion[1], ground_z, on_ground)
        offset = ground_offset_within(planted_height, limit, below)
        scene = scene.shifted(offset)
    source = law.scene_friction_source
    scene_in = scene_contact_inputs(body, dyn, scene, source, motion)
    groups = resting_groups(points.part, points.side)
    soles = {g for g, part in zip(groups, points.part) if part in SOLE_PARTS}
    rest_gaps = resting_gaps_m(scene_in, groups, law, cfg.solver.touch_tolerance_m, soles)
    scene_in = surface_moved_out(scene_in, rest_gaps)
    stages = Stages(body, dyn, body.total_mass_kg * g, scene_in, rest_gaps,
                    ground_offset_m=offset, planted_height_m=planted_height)  # fmt: skip
    obj = seq.obj
    if obj is None:
        return stages
    obj_body = build_object(obj, seq.gravity_mps2, seq.source)
    obj_dyn = object_dynamics(obj_body, object_trajectory(obj, seq.fps_hz, cfg.filter))
    m = obj_dyn.motion
    moving = MovingRigidMesh(
        TriangleMesh.cached(obj.verts_m, obj.faces),
        m["R_WO"],
        m["p_W"],
        np.full(seq.num_frames, obj_body.scale),
        m["v_W"],
        m["w_W"],
        m["a_W"],
        m["dw_W"],
    )
    hand_in = hand_contact_inputs(body, dyn, moving, obj_dyn.acom_W, seq.gravity_mps2)
    candidates = object_candidate_points(obj_body, obj.verts_m, obj.faces)
    obj_scene_in = object_scene_inputs(obj_dyn, candidates, scene)
    # an object floating over the scene it rests on: its scene surface moved out to it
    min_frames = int(round(OBJECT_REST_MIN_S * seq.fps_hz))
    stages.object_offset_m = object_rest_gap_m(obj_scene_in, law.object_calibration_m, min_frames)
    stages.obj_scene_in = surface_moved_out(
        obj_scene_in, np.full(len(obj_scene_in.names), stages.object_offset_m)
    )
    # a hand floating off a carried object: its grasped surface moved out to it
    carried = stages.obj_scene_in.signed_distance_m.min(axis=1) > law.d0_m
    sides = body.hand_points.side
    stages.hand_offset_m = grasp_gap_m(hand_in, sides, carried, law.hand_calibration_m)
    stages.hand_in = surface_moved_out(hand_in, point_gaps_m(stages.hand_offset_m, sides))
    stages.obj_body, stages.obj_dyn = obj_body, obj_dyn
    stages.object_scene_mu, stages.object_scene_mu_source = object_scene_friction(seq, cfg)
    if stages.object_scene_mu is not None and source == "required_force":
        # the feet's friction holds the body against a push the known friction fixes
        push, slides = sliding_push_N(obj_dyn.wrench_W[:, WRENCH_FORCE], stages.obj_scene_in,
                                      stages.object_scene_mu, law)  # fmt: skip
        shift, on_hand = push_reaction_sources(
            push, slides, body.total_mass_kg, obj_body.mass_kg, stages.hand_in.friction_source
        )
        shifted = scene_in.friction_source + shift[:, None, :]
        stages.scene_in = dataclasses.replace(scene_in, friction_source=shifted)
        stages.hand_in = dataclasses.replace(stages.hand_in, friction_source=on_hand)
    stages.obj_weight_N = obj_body.mass_kg * g
    return stages


def _problem(st: Stages, T: int) -> ProblemData:
    human = [st.scene_in] + ([st.hand_in] if st.hand_in is not None else [])
    groups = human + ([st.obj_scene_in] if st.obj_scene_in is not None else [])
    if st.obj_dyn is not None:
        origin = st.obj_dyn.origin_W[:, None, :]
        lever_obj = np.concatenate(
            [st.hand_in.nearest_W - origin, st.obj_scene_in.points_W - origin], axis=1
        )
        obj_wrench = st.obj_dyn.wrench_W
    else:
        lever_obj, obj_wrench = np.zeros((T, 0, 3)), np.zeros((T, 6))
    return ProblemData(
        geometry=np.concatenate([_geometry_columns(g) for g in groups], axis=1),
        lever_root_m=np.concatenate([g.points_W for g in human], axis=1)
        - st.dyn.joint_pos_W[:, None, 0],
        joint_map=np.concatenate([g.jacobian[..., JOINTS] for g in human], axis=1),
        tau_id=st.dyn.tau_id,
        obj_wrench=obj_wrench,
        lever_obj_m=lever_obj,
        weight_N=st.weight_N,
        obj_weight_N=st.obj_weight_N,
        num_scene=len(st.scene_in.names),
        num_hand=0 if st.hand_in is None else len(st.hand_in.names),
        has_object=st.hand_in is not None,
        num_obj_scene=0 if st.obj_scene_in is None else len(st.obj_scene_in.names),
        hand_side=None if st.hand_in is None else hand_sides(st.body.hand_points.joint),
        object_scene_mu=st.object_scene_mu,
    )


def hand_sides(joint: np.ndarray) -> np.ndarray:
    """(C,) 0 for points on the left arm, 1 on the right, −1 elsewhere
    (:data:`forcelabel.skeleton.JOINT_GROUPS`)."""
    joint = np.asarray(joint)
    right = np.where(np.isin(joint, JOINT_GROUPS["right arm"]), 1, -1)
    return np.where(np.isin(joint, JOINT_GROUPS["left arm"]), 0, right)


def label_sequence(seq, cfg: Config = Config(), body_model_file=None) -> Labels:
    """Solve a :class:`forcelabel.sequence.Sequence` and assemble its labels."""
    start = time.perf_counter()
    stages = prepare_stages(seq, cfg, body_model_file)
    data = _problem(stages, seq.num_frames)
    result = solve_coefficients(data, cfg)
    return _assemble(seq, cfg, stages, data, result, time.perf_counter() - start)


def _assemble(
    seq, cfg: Config, st: Stages, data: ProblemData, result: SolveResult, wall_s: float
) -> Labels:
    T = seq.num_frames
    Cs = len(st.scene_in.names)
    A = result.coeff[:, :Cs]
    lambda_s, normal_s = st.scene_in.forces(cfg.contact_law, A)
    law_forces = [lambda_s]  # every point's, in the solve's order
    generalized = generalized_force(st.scene_in.jacobian, lambda_s)
    arrays = {}
    normals = [normal_s]
    if st.hand_in is not None:
        Co = len(st.hand_in.names)
        B = result.coeff[:, Cs : Cs + Co]
        lambda_o, normal_o = st.hand_in.forces(cfg.contact_law, B)
        generalized = generalized + generalized_force(st.hand_in.jacobian, lambda_o)
        A_obj = result.coeff[:, Cs + Co :]
        lambda_obj_s, normal_obj_s = st.obj_scene_in.forces(cfg.contact_law, A_obj)
        law_forces += [lambda_o, lambda_obj_s]
        residual_obj = data.object_residual(np.concatenate(law_forces, axis=1))
        points_o, names_o = st.hand_in.points_W, st.hand_in.names
        normals.append(normal_o)
        g = float(np.linalg.norm(seq.gravity_mps2))
        squeeze = hand_squeeze(normal_o, st.obj_body.mass_kg, st.obj_dyn.acom_W, g)
        arrays.update(
            obj_scene_force=lambda_obj_s.sum(axis=1),
            A_obj=A_obj,
            lambda_obj_s=lambda_obj_s,
            points_obj_s=st.obj_scene_in.points_W,
            names_obj_s=np.array(st.obj_scene_in.names),
        )
    else:
        Co = len(st.body.hand_points)
        B, lambda_o = np.zeros((T, Co, 4)), np.zeros((T, Co, 3))
        residual_obj = np.zeros((T, 6))
        points_o, names_o = np.zeros((T, Co, 3)), st.body.hand_points.names
        squeeze = None
    tau = st.dyn.tau_id - generalized  # joints: the torques; root: what no contact explains
    misfit = None
    if result.forces_N is not None:  # the forces the solve settled, against the law's at A, B
        law = np.concatenate(law_forces, axis=1)
        misfit = float(np.abs(law - result.forces_N).max(initial=0.0))
    dyn = st.dyn
    arrays.update(
        tau=tau,
        lambda_s=lambda_s,
        lambda_o=lambda_o,
        A=A,
        B=B,
        H=np.concatenate([dyn.joint_pos_W[:, j] for j in HAND_JOINTS], axis=1),
        points_s=st.scene_in.points_W,
        points_o=points_o,
        names_s=np.array(st.scene_in.names),
        names_o=np.array(names_o),
        residual_root=tau[:, TAU_ROOT],
        residual_obj=residual_obj,
        normal_force_s=normal_s,
        scene_offset_m=st.scene_offset_m,
    )
    quality = quality_summary(
        tau[:, TAU_ROOT],
        residual_obj,
        np.concatenate(normals, axis=1),
        st.weight_N,
        st.obj_weight_N,
        st.hand_in is not None,
        result,
        wall_s,
        T,
        squeeze,
    )
    meta = {
        "forcelabel_version": __version__,
        "source": seq.source,
        "seq_name": seq.seq_name,
        "fps_hz": seq.fps_hz,
        "filter": cfg.filter.window(seq.fps_hz).describe(),
        "config": cfg.to_dict(),
        "config_digest": cfg.digest(),
        "body": st.body.describe(),
        "body_mass": mass_record(st.body.segments, st.body.total_mass_kg),
        "object": None if st.obj_body is None else st.obj_body.describe(),
        "ground_offset_m": st.ground_offset_m,
        "planted_height_m": st.planted_height_m,
        "hand_offset_m": st.hand_offset_m,
        "object_offset_m": st.object_offset_m,
        "object_scene_mu": st.object_scene_mu,
        "object_scene_mu_source": st.object_scene_mu_source,
        "solver": {
            "method": result.method,
            "status": result.status,
            "law_misfit_N_max": misfit,
            "failed_frames": result.failed_frames,
            "iterations": result.iterations,
            "retried_windows": result.retried,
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
    squeeze=None,
) -> dict:
    """Per-sequence quality figures (physics.md §6), JSON-ready; ``squeeze``: the hands'
    ``(squeeze, limit)`` on the object (:func:`hand_squeeze`), None without one."""
    f_root = np.linalg.norm(residual_root[:, WRENCH_FORCE], axis=1)
    t_root = np.linalg.norm(residual_root[:, WRENCH_TORQUE], axis=1)
    f_obj = np.linalg.norm(residual_obj[:, WRENCH_FORCE], axis=1)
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
        "hand_squeeze_N_max": None if squeeze is None else float(squeeze[0].max()),
        "hand_squeeze_ratio_max": None
        if squeeze is None
        else float((squeeze[0] / squeeze[1]).max()),
        "passed": bool(result.converged and median_root <= QUALITY_MEDIAN_ROOT_FORCE),
        "pass_rule": "converged and median root residual force <= "
        f"{100 * QUALITY_MEDIAN_ROOT_FORCE:g} % body weight",
    }
