"""What a force solve is given: every per-frame number of one sequence, and the linear maps
from contact forces to the residuals that both solve methods and the labels use.

Points come in three groups, in this order (:data:`forcelabel.contact_law.CONTACT_GROUPS`):
human–scene (``num_scene``), hand–object (``num_hand``) and object–scene (``num_obj_scene``:
fixed on the object, touching the static scene). The first two act on the human (H points),
the last two on the object.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from functools import cached_property

import numpy as np

from forcelabel.contact_law import (
    CONTACT_GROUPS,
    ContactLawConfig,
    linear_form_function,
    map_points,
)
from forcelabel.layout import (
    GEO_FRICTION_SOURCE,
    GEO_NORMAL,
    GEO_P_REL,
    GEO_V_REL,
    GEOMETRY_WIDTH,
    JOINT_DOFS,
)

OUT_OF_REACH_GATE = 1e-6
"""A point whose distance gate (the law's ``distance_gate``,
:func:`forcelabel.contact_law.linear_form_function`) stays below this makes no force."""
ADHESION_LIMIT_N = 1.0
"""The most a contact may pull a body point towards the surface, N (the NLP's bound; the
force stage allows no pull at all)."""


def skew(v: np.ndarray) -> np.ndarray:
    """(..., 3, 3) cross-product matrices: ``skew(a) @ b == a × b``."""
    z = np.zeros(v.shape[:-1])
    x, y, w = v[..., 0], v[..., 1], v[..., 2]
    return np.stack(
        [np.stack([z, -w, y], -1), np.stack([w, z, -x], -1), np.stack([-y, x, z], -1)], -2
    )


def wrench_map(lever_m: np.ndarray) -> np.ndarray:
    """(..., 6, 3) the wrench ``(torque, force)`` of a force at lever ``lever_m`` (..., 3) m:
    ``[[lever]×; I]`` (N·m and N per N)."""
    eye = np.broadcast_to(np.eye(3), lever_m.shape[:-1] + (3, 3))
    return np.concatenate([skew(lever_m), eye], axis=-2)


@dataclass(frozen=True)
class LinearForms:
    """The contact law at each point's fixed geometry (T frames, C points), where it is
    linear (:func:`forcelabel.contact_law.linear_form_function`).

    Attributes
    ----------
    gated_basis : (T, C, 3, 4) force on the human (world, N) per unit of ``(κ, δ, ρ, m)``.
    spring_row : (T, C, 2) the normal scalar ``k`` (N) per unit of ``(κ, δ)``: m, m/s.
    gate : (T, C) the law's distance gates.
    stick : (T, C) its static-friction fades ``h_s`` (1 at rest, 0 sliding).
    distance_gate : (T, C) the gates' distance factors ``h(−α (d − d0))``: at least 1/2
        within the contact buffer ``d0`` of the surface.
    """

    gated_basis: np.ndarray
    spring_row: np.ndarray
    gate: np.ndarray
    stick: np.ndarray
    distance_gate: np.ndarray


@dataclass(frozen=True)
class ProblemData:
    """Every per-frame number a solve needs, for the whole sequence (T frames, C points).

    Attributes
    ----------
    geometry : (T, C, 12) law inputs of every point (groups as in the module docstring).
    lever_root_m : (T, H, 3) m, ``p_c − p_pelvis`` of the H human points, world.
    joint_map : (T, H, 3, 69) joint columns of their label-layout point Jacobians.
    tau_id : (T, 75) label-layout ``M q̈ + C + G`` of the body.
    obj_wrench : (T, 6) (torque about o, force) the object's motion needs, world (zeros if none).
    lever_obj_m : (T, Co + Cos, 3) m, from the object origin o to where each hand and
        object–scene force acts on the object, world.
    weight_N : body weight m g. obj_weight_N : object weight (1 if none).
    hand_side : (Co,) int, which hand each hand–object point belongs to: 0 left, 1 right,
        −1 neither (None: no hand points).
    object_scene_mu : the known Coulomb friction coefficient of the object–scene points
        (None: unknown; :func:`forcelabel.labeling.object_scene_friction`).
    """

    geometry: np.ndarray
    lever_root_m: np.ndarray
    joint_map: np.ndarray
    tau_id: np.ndarray
    obj_wrench: np.ndarray
    lever_obj_m: np.ndarray
    weight_N: float
    obj_weight_N: float
    num_scene: int
    num_hand: int
    has_object: bool
    num_obj_scene: int = 0
    hand_side: np.ndarray | None = None
    object_scene_mu: float | None = None

    @property
    def num_frames(self) -> int:
        return self.tau_id.shape[0]

    def frames(self, frames: slice) -> ProblemData:
        """The same problem on ``frames`` only (every per-frame array sliced)."""
        per_frame = ("geometry", "lever_root_m", "joint_map", "tau_id", "obj_wrench",
                     "lever_obj_m")  # fmt: skip
        return replace(self, **{name: getattr(self, name)[frames] for name in per_frame})

    @property
    def num_points(self) -> int:
        return self.geometry.shape[1]

    @property
    def num_human(self) -> int:
        """Points whose forces act on the human (scene and hand points)."""
        return self.num_scene + self.num_hand

    @property
    def groups(self) -> tuple[tuple[str, slice], ...]:
        """``(group, points)`` of every non-empty contact group, in the points' order."""
        H = self.num_human
        spans = (slice(0, self.num_scene), slice(self.num_scene, H), slice(H, self.num_points))
        return tuple((g, s) for g, s in zip(CONTACT_GROUPS, spans) if s.stop > s.start)

    @property
    def object_sign(self) -> np.ndarray:
        """(Co + Cos,) the force on the object per unit of the law's force: −1 for hand
        points (Newton's third law: the law gives the force on the human), +1 for the
        object's own scene points."""
        return np.concatenate([-np.ones(self.num_hand), np.ones(self.num_obj_scene)])

    @cached_property
    def joint_coupling(self) -> tuple[bool, ...]:
        """Row-major (H, H): whether two human points move a common joint in any frame."""
        moves = np.any(self.joint_map != 0, axis=(0, 2))  # (H, 69): point moves joint column
        coupling = (moves.astype(int) @ moves.T.astype(int)) > 0
        return tuple(bool(c) for c in coupling.ravel())

    def out_of_reach(self, start: int, stop: int, law: ContactLawConfig) -> np.ndarray:
        """(C,) whether each point is beyond the law's reach in every frame of [start, stop):
        its distance gate below :data:`OUT_OF_REACH_GATE`, so it makes no force."""
        frames = slice(start, stop)
        reach = np.zeros(self.geometry[frames].shape[:2])
        for group, points in self.groups:
            outputs = self._linear_form_outputs(law, group, frames, points)
            reach[:, points] = np.asarray(outputs[4]).reshape(reach[:, points].shape)
        return np.all(reach < OUT_OF_REACH_GATE, axis=0)

    def _linear_form_outputs(self, law: ContactLawConfig, group: str, frames: slice, points):
        """:func:`forcelabel.contact_law.linear_form_function`'s outputs at ``frames`` ×
        ``points`` (of one ``group``), a column per point and frame, frame-major."""
        geo = self.geometry[frames, points]
        n = geo.shape[0] * geo.shape[1]
        if n == 0:
            return [np.zeros((0, 0))] * 5
        geo = geo.reshape(n, GEOMETRY_WIDTH).T
        return map_points(
            linear_form_function(law, group),
            geo[GEO_P_REL], geo[GEO_NORMAL], geo[GEO_V_REL], geo[GEO_FRICTION_SOURCE],
        )  # fmt: skip

    def linear_forms(self, law: ContactLawConfig) -> LinearForms:
        """The law's linear form at every point and frame (:class:`LinearForms`)."""
        T, C = self.num_frames, self.num_points
        basis, spring = np.zeros((T, C, 3, 4)), np.zeros((T, C, 2))
        gate, stick, reach = np.zeros((T, C)), np.zeros((T, C)), np.zeros((T, C))
        for group, points in self.groups:
            b, k, g, h, r = self._linear_form_outputs(law, group, slice(None), points)
            basis[:, points] = np.asarray(b).reshape(3, T, -1, 4).transpose(1, 2, 0, 3)
            spring[:, points] = np.asarray(k).T.reshape(T, -1, 2)
            gate[:, points] = np.asarray(g).reshape(T, -1)
            stick[:, points] = np.asarray(h).reshape(T, -1)
            reach[:, points] = np.asarray(r).reshape(T, -1)
        return LinearForms(basis, spring, gate, stick, reach)

    def object_residual(self, forces_N: np.ndarray) -> np.ndarray:
        """(T, 6) the object's residual ``r_obj = obj_wrench − Σ_c object[c] λ_c`` (torque about
        its origin, N·m, and force, N; world) of the law's forces ``forces_N`` (T, C, 3) of
        every point (:meth:`residual_maps`)."""
        return self.obj_wrench - np.einsum("tcri,tci->tr", self.object_map(), forces_N)

    def object_map(self) -> np.ndarray:
        """(T, C, 6, 3) the wrench about the object origin each point's force gives the object
        (:meth:`residual_maps`)."""
        obj = np.zeros((self.num_frames, self.num_points, 6, 3))
        if self.has_object and self.num_points > self.num_scene:
            obj[:, self.num_scene :] = (
                wrench_map(self.lever_obj_m) * self.object_sign[None, :, None, None]
            )
        return obj

    def residual_maps(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """How each point's force (the law's, world N) enters the residuals, per frame:

        - root (T, C, 6, 3): the wrench about the pelvis it gives the human (zero for
          object–scene points): ``r_root = tau_id[root] − Σ_c root[c] λ_c``;
        - object (T, C, 6, 3): the wrench about the object origin it gives the object (zero
          for human–scene points; the hands' with the third law's sign):
          ``r_obj = obj_wrench − Σ_c object[c] λ_c``;
        - joints (T, C, 69, 3): ``Jᵀ`` of its label-layout Jacobian's joint columns:
          ``τ_joint = tau_id[joints] − Σ_c joints[c] λ_c``.
        """
        T, C, H = self.num_frames, self.num_points, self.num_human
        root = np.zeros((T, C, 6, 3))
        root[:, :H] = wrench_map(self.lever_root_m)
        joints = np.zeros((T, C, JOINT_DOFS, 3))
        joints[:, :H] = self.joint_map.transpose(0, 1, 3, 2)
        return root, self.object_map(), joints
