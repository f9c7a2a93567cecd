"""The paper's dynamic-consistency loss ``L_dyn`` on the labeller's own physics (NumPy).

For a motion ``Q`` (T, 75) (:func:`forcelabel.data.pack_q`: pose_body, root_orient, root_pos)
at ``fps_hz`` and predicted labels ``τ`` (T, 75), ``A`` (T, Cs, 4), ``B`` (T, Co, 4), the
Euler–Lagrange residual of every frame, in the label layout (N·m for the joints and the root
torque, N for the root force), is

    r_t = M(q_t) q̈_t + C(q_t, q̇_t) + G(q_t) − J_hs(t)ᵀ λ_s(a_t) − J_ho(t)ᵀ λ_o(b_t) − τ_t

and the paper's stage-2 loss ``L_dyn = Σ_t ‖r_t‖₁``. Every term comes from the code that made
the labels, called, not rewritten: the body (:func:`forcelabel.body.build_body` of the same
sequence description), q̇ and q̈ from ``Q`` through the labeller's smoothing filter
(:func:`forcelabel.kinematics.body_trajectory`), ``M q̈ + C + G`` and the point Jacobians
(:func:`forcelabel.dynamics.body_dynamics`), the contact geometry against the sequence's scene
and moving object (:mod:`forcelabel.contact_geometry`), the forces of the contact law
(:meth:`ContactInputs.forces`, :func:`forcelabel.contact_law.evaluate`) and
:func:`forcelabel.dynamics.generalized_force`; the stages are assembled by the labeller's
own stage function, so the residual of the labels' ground truth is the labeller's.

The root is not actuated: by default the root rows of ``τ`` are taken as zero
(``root_actuated=False``), so the root rows of ``r`` are the root wrench no contact explains
and the joint rows what the joint torques leave. For the labels themselves the joint rows
vanish (the labels' joint torques are what the contacts leave) and the root rows equal
``residual_root``; a motion or labels that do not fit each other leave a residual.

**Not differentiable.** This is NumPy/Pinocchio/CasADi numerics: it scores a prediction (or
selects, or filters), but gives no gradient to a torch model. A stage-2 trainer needs the
same chain in an autodiff framework: the smoothing filter is a fixed linear map per frame
(:func:`forcelabel.kinematics.fit_weights`, a convolution in torch); RNEA and the point
Jacobians differentiably (Pinocchio's CasADi bindings ``pinocchio.casadi`` exported as a
CasADi ``Function`` with its reverse-mode derivative, wrapped in a ``torch.autograd.Function``,
or a torch re-implementation checked against :func:`body_dynamics`); the nearest surface
point's derivative (for the ground plane trivial; for meshes the tangent projection); and the
contact law, which is already a CasADi ``Function``
(:func:`forcelabel.contact_law.contact_force_function`, with exact Jacobians).
"""

from __future__ import annotations

import dataclasses
import json
from dataclasses import dataclass

import numpy as np

from forcelabel.config import Config
from forcelabel.data import DataError, unpack_q
from forcelabel.dynamics import JOINTS, ROOT_FORCE, ROOT_TORQUE, generalized_force
from forcelabel.label_store import LabelDataset
from forcelabel.labeling import prepare_stages as _labeller_stages
from forcelabel.sequence import Sequence, validate_sequence

__all__ = [
    "DynamicResidual",
    "dynamic_residual",
    "labelling_config",
    "motion_sequence",
    "template_from_store",
]

TORQUE_LENGTH_M = 1.0
"""Torques are normalised by body weight × this length (as the solver's weights are)."""


@dataclass(frozen=True)
class DynamicResidual:
    """The Euler–Lagrange residual of a motion and its labels.

    Attributes
    ----------
    residual : (T, 75) label layout: joints (N·m, joint-local), root torque (N·m, world,
        about the pelvis joint), root force (N, world).
    weight_N : body weight m·|g|, N.
    mask : (T,) bool, the frames the scalar losses average over.
    lambda_s : (T, Cs, 3) N, world: the scene forces of ``A`` on this motion.
    lambda_o : (T, Co, 3) N, world: the object forces of ``B`` (zeros without an object).
    """

    residual: np.ndarray
    weight_N: float
    mask: np.ndarray
    lambda_s: np.ndarray
    lambda_o: np.ndarray

    @property
    def normalized(self) -> np.ndarray:
        """(T, 75) ``residual`` / body weight (torques / (weight × 1 m)), dimensionless."""
        return self.residual / (self.weight_N * np.where(_is_force(), 1.0, TORQUE_LENGTH_M))

    @property
    def per_frame(self) -> np.ndarray:
        """(T,) mean over the 75 entries of the squared normalised residual."""
        return np.mean(self.normalized**2, axis=1)

    @property
    def mse_bw(self) -> float:
        """Mean of :attr:`per_frame` over the masked frames: the loss, normalised by weight."""
        return float(np.mean(self.per_frame[self.mask]))

    @property
    def l1(self) -> float:
        """The paper's ``L_dyn = Σ_t ‖r_t‖₁`` over the masked frames (N and N·m summed)."""
        return float(np.abs(self.residual[self.mask]).sum())

    @property
    def root_force_bw(self) -> np.ndarray:
        """(T,) root residual force in fractions of body weight (the labeller's quality)."""
        return np.linalg.norm(self.residual[:, ROOT_FORCE], axis=1) / self.weight_N

    @property
    def joint_rms_Nm(self) -> float:
        """RMS of the joint rows over the masked frames, N·m."""
        return float(np.sqrt(np.mean(self.residual[self.mask][:, JOINTS] ** 2)))


def _is_force() -> np.ndarray:
    out = np.zeros(75, dtype=bool)
    out[ROOT_FORCE] = True
    return out


def motion_sequence(
    template: Sequence, Q: np.ndarray, fps_hz: float | None = None, start: int = 0
) -> Sequence:
    """``template`` (body, scene, object; a :class:`Sequence`) moving as ``Q`` (T, 75).

    The object track, when there is one, is cut to frames ``start : start + T`` of the
    template (a window of the template's sequence).
    """
    Q = np.asarray(Q, dtype=float)
    if Q.ndim != 2 or Q.shape[1] != 75:
        raise DataError(f"Q: shape {Q.shape}, expected (T, 75)")
    if not np.all(np.isfinite(Q)):
        raise DataError("Q: not finite")
    T = Q.shape[0]
    parts = unpack_q(Q)
    obj = template.obj
    if obj is not None:
        if start < 0 or start + T > obj.rot.shape[0]:
            raise DataError(
                f"{template.source}: frames {start}:{start + T} are outside the template's "
                f"object track of {obj.rot.shape[0]} frames"
            )
        cut = slice(start, start + T)
        obj = dataclasses.replace(
            obj, rot=obj.rot[cut], trans_m=obj.trans_m[cut], scale=obj.scale[cut]
        )
    return dataclasses.replace(
        template,
        fps_hz=float(template.fps_hz if fps_hz is None else fps_hz),
        root_pos_m=np.ascontiguousarray(parts["root_pos"]),
        root_orient=np.ascontiguousarray(parts["root_orient"]),
        pose_body=np.ascontiguousarray(parts["pose_body"]),
        obj=obj,
    )


def dynamic_residual(
    template: Sequence,
    Q: np.ndarray,
    tau: np.ndarray,
    A: np.ndarray,
    B: np.ndarray | None = None,
    *,
    fps_hz: float | None = None,
    start: int = 0,
    cfg: Config | None = None,
    mask: np.ndarray | None = None,
    root_actuated: bool = False,
    body_model_file=None,
) -> DynamicResidual:
    """The Euler–Lagrange residual of motion ``Q`` under labels ``tau``, ``A``, ``B``.

    Parameters
    ----------
    template : Sequence
        The sequence description the labels were made for (body: ``rest_offsets``,
        ``body_mass`` or segment arrays, contact points; the static scene; the object's mesh,
        mass and track). Its own motion is ignored. :func:`template_from_store` builds one
        for a body-only sequence of a label store.
    Q : (T, 75) the motion (:func:`forcelabel.data.pack_q`), rad and m.
    tau : (T, 75) label layout, N·m / N; its root rows count only with ``root_actuated``.
    A : (T, Cs, 4) scene contact coefficients (κ, δ, ρ, μ).
    B : (T, Co, 4) hand–object coefficients; ignored without an object; None: zeros.
    fps_hz : frame rate of ``Q`` (default the template's), 1/s.
    start : first frame of ``Q`` in the template's object track (for windows).
    cfg : the labelling configuration (filter and contact law); default ``Config()``; for
        labels from a store use :func:`labelling_config`.
    mask : (T,) bool frames that the scalar losses average over (default all). The filter's
        half window (5 frames by default) at each end of ``Q`` is differentiated one-sided:
        a window cut from a longer sequence differs there from the labels.
    root_actuated : count ``tau``'s root rows (default False: the root has no actuator).
    body_model_file : as for :func:`forcelabel.labeling.label_sequence`.

    Returns
    -------
    DynamicResidual
    """
    cfg = Config() if cfg is None else cfg
    seq = motion_sequence(template, Q, fps_hz, start)
    T = seq.num_frames
    stages = _labeller_stages(seq, cfg, body_model_file)
    Cs = len(stages.scene_in.names)
    Co = len(stages.body.hand_points)
    tau = _checked("tau", tau, (T, 75))
    A = _checked("A", A, (T, Cs, 4))
    lambda_s, _ = stages.scene_in.forces(cfg.contact_law, A)
    generalized = generalized_force(stages.scene_in.jacobian, lambda_s)
    lambda_o = np.zeros((T, Co, 3))
    if stages.hand_in is not None:
        Co = len(stages.hand_in.names)
        B = np.zeros((T, Co, 4)) if B is None else _checked("B", B, (T, Co, 4))
        lambda_o, _ = stages.hand_in.forces(cfg.contact_law, B)
        generalized = generalized + generalized_force(stages.hand_in.jacobian, lambda_o)
    applied = tau.copy()
    if not root_actuated:
        applied[:, ROOT_TORQUE] = 0.0
        applied[:, ROOT_FORCE] = 0.0
    residual = stages.dyn.tau_id - generalized - applied
    mask = np.ones(T, dtype=bool) if mask is None else np.asarray(mask, dtype=bool)
    if mask.shape != (T,) or not mask.any():
        raise DataError(f"mask: shape {mask.shape} with {int(mask.sum())} frames; expected ({T},)")
    return DynamicResidual(residual, float(stages.weight_N), mask, lambda_s, lambda_o)


def _checked(what: str, value, shape: tuple[int, ...]) -> np.ndarray:
    arr = np.asarray(value, dtype=float)
    if arr.shape != shape:
        raise DataError(f"{what}: shape {arr.shape}, expected {shape}")
    if not np.all(np.isfinite(arr)):
        raise DataError(f"{what}: not finite")
    return arr


def labelling_config(ds: LabelDataset) -> Config:
    """The :class:`Config` every sequence of a label store was labelled with."""
    return Config.from_dict(json.loads(ds.root_attrs["config"]))


def template_from_store(ds: LabelDataset, name: str, ground_z_m: float = 0.0) -> Sequence:
    """The sequence description of body-only sequence ``name`` of a store, from its ``meta``.

    The body is rebuilt exactly from the stored body parameters (rest offsets, segment masses,
    COMs and inertias, as ``segment_*`` arrays) with the default contact points (checked
    against the stored point names); the motion is the stored one. A store keeps neither the
    static scene (assumed: the ground plane at ``ground_z_m``, gravity (0, 0, −9.81)) nor
    object meshes: for a sequence with an object, or a scene mesh or voxels, build the
    template from its ``seq.npz`` (:func:`forcelabel.sequence.read_sequence`).
    """
    keys = ds.keys(name)
    if "obj_rot" in keys:
        raise DataError(
            f"{ds.path}: sequence {name!r} has an object, whose mesh the store does not keep; "
            "build the template from its seq.npz"
        )
    attrs = ds.attrs(name)
    body = attrs["meta"]["body"]
    motion = ds.read(name, ["root_pos", "root_orient", "pose_body", "names_s", "names_o"])
    arrays = {
        "fps": np.array(float(attrs["fps"])),
        "root_pos": motion["root_pos"],
        "root_orient": motion["root_orient"],
        "pose_body": motion["pose_body"],
        "rest_offsets": np.array(body["rest_offsets_m"]),
        "segment_mass": np.array(body["segment_mass_kg"]),
        "segment_com": np.array(body["segment_com_m"]),
        "segment_inertia": np.array(body["segment_inertia_kgm2"]),
        "ground_z": np.array(float(ground_z_m)),
        "seq_name": np.array(name),
    }
    seq = validate_sequence(arrays, f"{ds.path}:{name}")
    from forcelabel.body import build_body

    built = build_body(seq)
    stored = (tuple(motion["names_s"]), tuple(motion["names_o"]))
    if (tuple(built.scene_points.names), tuple(built.hand_points.names)) != stored:
        raise DataError(
            f"{ds.path}: sequence {name!r} was labelled with other contact points than the "
            "defaults; build the template from its seq.npz"
        )
    return seq
