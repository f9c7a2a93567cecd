"""The paper's dynamic-consistency loss ``L_dyn`` in PyTorch: differentiable, batched.

:class:`DynamicLoss` is built once per sequence description (body, static scene, object mesh:
a :class:`forcelabel.sequence.Sequence`, e.g. a ``seq.npz`` or
:func:`forcelabel.dyn_loss.template_from_store`) and window length. For motions ``Q``
(B, T, 75) in the loader's layout (:func:`forcelabel.data.pack_q`: pose_body rad,
root_orient rad, root_pos m), labels ``τ`` (B, T, 75) in the label layout, ``A``
(B, T, Cs, 4) and ``B`` (B, T, Co, 4), and the object's pose per frame, it returns the
Euler–Lagrange residual of every frame,

    r = M(q) q̈ + C(q, q̇) + G(q) − J_hsᵀ λ_s(A) − J_hoᵀ λ_o(B) − τ

(label layout: joints N·m joint-local, root torque N·m world about the pelvis, root force N
world; the root rows of ``τ`` count only with ``root_actuated``), the paper's
``L_dyn = Σ_t ‖r_t‖₁`` and the body-weight-normalised mean square, all differentiable with
respect to ``Q``, ``τ``, ``A`` and ``B``. Every piece is the labeller's physics, called, not
rewritten: the smoothing and differentiation filter (:class:`MotionFilter`, the labeller's
weights), forward kinematics and inverse dynamics of the body (:class:`TorchBody`, equal to
Pinocchio's RNEA), the contact geometry (:mod:`forcelabel.torch_dyn.geometry`: the ground
plane exactly, meshes and voxel grids as signed distances sampled once by the labeller's
geometry code) and the contact law (:mod:`forcelabel.torch_dyn.law`, the one definition of
:mod:`forcelabel.contact_law` over the torch namespace). :func:`forcelabel.dyn_loss.
dynamic_residual` is the NumPy reference it is tested against.

What the labeller decides from the whole captured motion is given here instead: the ground
calibration (``ground_offset_m``, a label store's ``meta["ground_offset_m"]``), the hand
calibration (``hand_offset_m``, ``meta["hand_offset_m"]``) and, per frame, the rest
calibration (``forward``'s ``scene_offset_m``, the labels' ``scene_offset_m``; none by default:
a generated motion has no capture drift to calibrate). With a known object–scene
friction (the template's ``obj_scene_friction``, else ``[contact_law] object_scene_mu``) the
push that a sliding object needs turns the feet's and the hands' static friction as in the
labeller (:func:`forcelabel.contact_geometry.sliding_push_N`, the same function on tensors),
from the object's motion in the batch.
"""

from __future__ import annotations

import dataclasses
from typing import NamedTuple

import numpy as np
import torch
from torch import nn

from forcelabel.config import Config
from forcelabel.contact_geometry import (
    point_gaps_m,
    push_reaction_sources,
    sliding_push_N,
    surface_moved_out,
)
from forcelabel.dynamics import ROOT_FORCE, ROOT_TORQUE
from forcelabel.torch_dyn.body import TorchBody
from forcelabel.torch_dyn.contact import ContactForces
from forcelabel.torch_dyn.filter import MotionFilter, quat_log, quat_to_matrix
from forcelabel.torch_dyn.geometry import (
    MovingSurface,
    RigidMotion,
    StaticScene,
    hand_contact_inputs,
    object_scene_inputs,
    scene_contact_inputs,
)

__all__ = ["DynamicLoss", "DynamicLossOutput", "matrix_to_quat"]

TORQUE_LENGTH_M = 1.0
"""Torques are normalised by body weight × this length (as :mod:`forcelabel.dyn_loss`)."""


class DynamicLossOutput(NamedTuple):
    """What :class:`DynamicLoss` returns.

    Attributes
    ----------
    residual : (B, T, 75) label layout, N·m / N.
    l1 : () the paper's ``Σ_t ‖r_t‖₁`` over the masked frames, averaged over the batch
        (N and N·m summed, as :attr:`forcelabel.dyn_loss.DynamicResidual.l1` per window).
    mse_bw : () mean over the masked frames and the 75 rows of the squared residual over
        body weight (torques over weight × 1 m), dimensionless
        (:attr:`forcelabel.dyn_loss.DynamicResidual.mse_bw`).
    lambda_s : (B, T, Cs, 3) N, world, the scene forces of ``A``.
    lambda_o : (B, T, Co, 3) N, world, the hand–object forces of ``B`` (None without object).
    """

    residual: torch.Tensor
    l1: torch.Tensor
    mse_bw: torch.Tensor
    lambda_s: torch.Tensor
    lambda_o: torch.Tensor | None


def matrix_to_quat(R: torch.Tensor) -> torch.Tensor:
    """Unit quaternions (…, 4) (x, y, z, w; w ≥ 0) of rotation matrices (…, 3, 3): the
    largest of the four squared components is taken as the pivot (Shepperd's method), so no
    branch divides by a small number."""
    m00, m11, m22 = R[..., 0, 0], R[..., 1, 1], R[..., 2, 2]
    squares = torch.stack(
        [1 + m00 - m11 - m22, 1 - m00 + m11 - m22, 1 - m00 - m11 + m22, 1 + m00 + m11 + m22],
        dim=-1,
    )  # 4 x², 4 y², 4 z², 4 w²
    pivot = torch.argmax(squares, dim=-1, keepdim=True)
    root = torch.sqrt(torch.clamp(torch.gather(squares, -1, pivot), min=1e-12))  # 2 |c|
    sx = R[..., 2, 1] - R[..., 1, 2]  # 4 w x
    sy = R[..., 0, 2] - R[..., 2, 0]
    sz = R[..., 1, 0] - R[..., 0, 1]
    pxy = R[..., 0, 1] + R[..., 1, 0]  # 4 x y
    pxz = R[..., 0, 2] + R[..., 2, 0]
    pyz = R[..., 1, 2] + R[..., 2, 1]
    r = root[..., 0]
    candidates = torch.stack(
        [
            torch.stack([r * r, pxy, pxz, sx], dim=-1),  # pivot x: 4x·(x, y, z, w)
            torch.stack([pxy, r * r, pyz, sy], dim=-1),
            torch.stack([pxz, pyz, r * r, sz], dim=-1),
            torch.stack([sx, sy, sz, r * r], dim=-1),
        ],
        dim=-2,
    )  # (…, 4 pivots, 4)
    index = pivot.unsqueeze(-1).expand(*pivot.shape[:-1], 1, 4)
    q = torch.gather(candidates, -2, index).squeeze(-2) / (2.0 * root)
    q = q / torch.linalg.norm(q, dim=-1, keepdim=True)
    return torch.where(q[..., 3:4] < 0, -q, q)


class DynamicLoss(nn.Module):
    """``L_dyn`` for windows of ``num_frames`` frames of one sequence description.

    Parameters
    ----------
    template : the :class:`forcelabel.sequence.Sequence` the labels were made for (its body,
        static scene, object mesh, mass and scale; its own motion is not used).
    num_frames : T, frames per window.
    cfg : the labelling configuration (filter and contact law; a label store's:
        :func:`forcelabel.dyn_loss.labelling_config`).
    ground_offset_m : the labeller's ground calibration of the sequence, m (meta
        ``ground_offset_m``; 0: none).
    hand_offset_m : the labeller's hand calibration, per hand (``"left"``, ``"right"``) how
        far the object's surface was moved out to it, m (meta ``hand_offset_m``; None: none).
    object_offset_m : the labeller's object calibration, how far the object's scene surface
        was moved out to it, m (meta ``object_offset_m``; 0: none). It matters where the
        object slides with a known friction (the push's reaction).
    root_actuated : count ``τ``'s root rows (default False: the root has no actuator).
    grid_spacing_m : the signed-distance grids' spacing for meshes and voxel scenes, m.
    body_model_file : as for :func:`forcelabel.labeling.label_sequence`.
    """

    def __init__(
        self,
        template,
        num_frames: int,
        cfg: Config = Config(),
        *,
        ground_offset_m: float = 0.0,
        hand_offset_m: dict | None = None,
        object_offset_m: float = 0.0,
        root_actuated: bool = False,
        grid_spacing_m: float = 0.01,
        body_model_file=None,
    ):
        super().__init__()
        from forcelabel.body import build_body
        from forcelabel.labeling import object_scene_friction
        from forcelabel.object_model import build_object, object_candidate_points

        body = build_body(template, body_model_file=body_model_file)
        self.cfg = cfg
        self.root_actuated = bool(root_actuated)
        self.filter = MotionFilter(num_frames, template.fps_hz, cfg.filter)
        self.body = TorchBody(body)
        self.scene = StaticScene.from_sequence(template, ground_offset_m, grid_spacing_m)
        self.contacts = ContactForces(cfg.contact_law)
        self.weight_N = float(body.total_mass_kg * np.linalg.norm(template.gravity_mps2))
        self.register_buffer("gravity_W", torch.as_tensor(template.gravity_mps2))
        normaliser = np.full(75, self.weight_N * TORQUE_LENGTH_M)
        normaliser[ROOT_FORCE] = self.weight_N
        self.register_buffer("normaliser", torch.as_tensor(normaliser))
        actuated = np.ones(75)
        if not root_actuated:
            actuated[ROOT_TORQUE] = actuated[ROOT_FORCE] = 0.0
        self.register_buffer("actuated", torch.as_tensor(actuated))
        self.object_surface = None
        self.object_scene_mu = None  # a known object–scene friction (the push's reaction)
        if template.obj is not None:
            obj = template.obj
            obj_body = build_object(obj, template.gravity_mps2, template.source)
            self.object_surface = MovingSurface.from_mesh((obj.verts_m, obj.faces), grid_spacing_m)
            self.object_scale = float(obj_body.scale)
            self.object_mass_kg = float(obj_body.mass_kg)
            self.body_mass_kg = float(body.total_mass_kg)
            self.register_buffer("object_com_O_m", torch.as_tensor(obj_body.com_O_m))
            mu, _ = object_scene_friction(template, cfg)
            if mu is not None and cfg.contact_law.scene_friction_source == "required_force":
                self.object_scene_mu = float(mu)
                candidates = object_candidate_points(obj_body, obj.verts_m, obj.faces)
                self.register_buffer("object_points_O_m", torch.as_tensor(candidates))
        self.object_offset_m = float(object_offset_m)
        gaps = point_gaps_m(hand_offset_m, body.hand_points.side)
        self.register_buffer("hand_gap_m", torch.as_tensor(gaps))

    @property
    def num_scene_points(self) -> int:
        return int(self.body.scene_point_joint.shape[0])

    @property
    def num_hand_points(self) -> int:
        return int(self.body.hand_point_joint.shape[0])

    def object_motion(self, obj_rot: torch.Tensor, obj_trans_m: torch.Tensor):
        """The object's smoothed motion, its frame origin as the labeller's
        :func:`forcelabel.kinematics.object_trajectory` and
        :func:`forcelabel.kinematics.world_motion` (the same filter: a free flyer), and its
        COM acceleration (B, T, 3) m/s², world. ``obj_rot`` (B, T, 3, 3) object → world,
        ``obj_trans_m`` (B, T, 3) m, world."""
        rotvec = quat_log(matrix_to_quat(obj_rot))  # (B, T, 3) rad
        zeros = torch.zeros(*obj_trans_m.shape[:-1], 69, dtype=obj_trans_m.dtype,
                            device=obj_trans_m.device)  # fmt: skip
        q, v, a = self.filter(torch.cat([zeros, rotvec, obj_trans_m], dim=-1))
        R = quat_to_matrix(q[..., 3:7])
        v_B, w_B, a_B, dw_B = v[..., 0:3], v[..., 3:6], a[..., 0:3], a[..., 3:6]

        def rotate(x):
            return (R @ x.unsqueeze(-1)).squeeze(-1)

        motion = RigidMotion(
            rot=R,
            trans_m=q[..., 0:3],
            scale=torch.full(q.shape[:-1], self.object_scale, dtype=q.dtype, device=q.device),
            v_W=rotate(v_B),
            w_W=rotate(w_B),
            a_W=rotate(a_B + torch.linalg.cross(w_B, v_B, dim=-1)),
            dw_W=rotate(dw_B),
        )
        r_com = rotate(self.object_com_O_m.to(q.dtype).expand_as(v_B))
        _, a_com = motion.material_motion(r_com.unsqueeze(-2))
        return motion, a_com.squeeze(-2)

    def forward(
        self,
        Q: torch.Tensor,
        tau: torch.Tensor,
        A: torch.Tensor,
        B: torch.Tensor | None = None,
        obj_rot: torch.Tensor | None = None,
        obj_trans_m: torch.Tensor | None = None,
        mask: torch.Tensor | None = None,
        scene_offset_m: torch.Tensor | None = None,
    ) -> DynamicLossOutput:
        """The residual and the losses (see the module docstring).

        ``Q`` (B, T, 75), ``tau`` (B, T, 75), ``A`` (B, T, Cs, 4); with an object ``B``
        (B, T, Co, 4), ``obj_rot`` (B, T, 3, 3) and ``obj_trans_m`` (B, T, 3) m (the loader's
        ``obj_rot6d`` → :func:`forcelabel.data.rotation_from_6d`); ``mask`` (B, T) bool, the
        frames the scalar losses count (default all); ``scene_offset_m`` (B, T, Cs) m, the
        labeller's rest calibration of those frames (the labels' ``scene_offset_m``; default
        none: a generated motion has no capture drift to calibrate).
        """
        traj = self.filter(Q)
        motion = self.body.motion_of(traj)
        tau_id = self.body.inverse_dynamics(motion)
        body = self.body
        p, p_dot, p_ddot = body.point_motion(motion, body.scene_point_joint,
                                             body.scene_point_offset_m)  # fmt: skip
        body_source = body.acom_minus_gravity(motion)  # m/s², the feet's friction source
        hand_in = None
        if self.object_surface is not None:
            if B is None or obj_rot is None or obj_trans_m is None:
                raise ValueError("the template has an object: B, obj_rot and obj_trans_m needed")
            obj_motion, a_com = self.object_motion(obj_rot, obj_trans_m)
            gravity = self.gravity_W.to(a_com.dtype)
            h, h_dot, _ = body.point_motion(motion, body.hand_point_joint, body.hand_point_offset_m)
            hand_in = hand_contact_inputs(self.object_surface, obj_motion, h, h_dot, a_com, gravity)
            if bool(self.hand_gap_m.any()):
                hand_in = surface_moved_out(hand_in, self.hand_gap_m.to(h.dtype))
            if self.object_scene_mu is not None:  # a sliding object's push turns the friction
                points = self.object_points_O_m.to(a_com.dtype)
                on_scene = object_scene_inputs(obj_motion, points, self.scene)
                if self.object_offset_m:
                    gap = torch.full(points.shape[:1], self.object_offset_m, dtype=a_com.dtype,
                                     device=a_com.device)  # fmt: skip
                    on_scene = surface_moved_out(on_scene, gap)
                push, slides = sliding_push_N(
                    self.object_mass_kg * (a_com - gravity), on_scene, self.object_scene_mu,
                    self.cfg.contact_law,
                )  # fmt: skip
                shift, on_hand = push_reaction_sources(
                    push, slides, self.body_mass_kg, self.object_mass_kg, hand_in.friction_source
                )
                body_source = body_source + shift
                hand_in = dataclasses.replace(hand_in, friction_source=on_hand)
        scene_in = scene_contact_inputs(
            self.scene, p, p_dot, p_ddot, body_source, self.cfg.contact_law.scene_friction_source
        )
        if scene_offset_m is not None:
            scene_in = surface_moved_out(scene_in, scene_offset_m.to(p.dtype))
        lambda_s, lambda_o = self.contacts(scene_in, A, hand_in, B if hand_in is not None else None)
        generalized = body.generalized_force(motion, body.scene_point_joint,
                                             body.scene_point_offset_m, lambda_s)  # fmt: skip
        if lambda_o is not None:
            generalized = generalized + body.generalized_force(
                motion, body.hand_point_joint, body.hand_point_offset_m, lambda_o
            )
        residual = tau_id - generalized - tau * self.actuated.to(tau.dtype)
        if mask is None:
            mask = torch.ones(residual.shape[:-1], dtype=torch.bool, device=residual.device)
        weight = mask.to(residual.dtype)
        frames = weight.sum().clamp(min=1.0)
        l1 = (residual.abs().sum(-1) * weight).sum() / residual.shape[0]
        normalised = residual / self.normaliser.to(residual.dtype)
        mse = ((normalised**2).mean(-1) * weight).sum() / frames
        return DynamicLossOutput(residual, l1, mse, lambda_s, lambda_o)
