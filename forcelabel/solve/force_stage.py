"""The force-first solve: per frame, one convex QP over exactly the forces the law can make.

At a frame's fixed geometry the contact law is linear (:func:`forcelabel.contact_law.
linear_form_function`): point c's force (on the human; on the object for an object–scene
point) is ``λ_c = B_c z_c`` with
``z_c = (κ, δ, ρ, m)``, ``m = μ ‖k‖`` (InterPhys) or ``μ`` (PhysPT), and its normal scalar is
``k_c = s_c · (κ, δ)``. So the forces the law can make with the coefficients in their bounds
form a polyhedron, and the force distribution over it is a convex QP per frame in the
variables of :class:`StageVariables` (``v = (y, ρ', m')`` per point, κ and δ merged):

    min  w_rf ‖r_root,force / W‖² + w_rt ‖r_root,torque / (W·1 m)‖²
         + w_obj ‖r_obj,force / W_obj‖² + w_obj,t ‖r_obj,torque / (W_obj·1 m)‖²
         + w_τ ‖τ_joint / (W·1 m)‖² + w_hand Σ_hand ‖λ_c / W‖² + w_prior ‖v‖²
    s.t. 0 ≤ v ≤ upper,   k_c ≥ m_c / μ_max  (μ ≤ μ_max, hence k ≥ 0: no pull),
         Σ_{c ∈ hand} gate_c k_c ≤ max_grip_bw · W  (each hand's summed push)

with the residuals of :meth:`forcelabel.solve.problem.ProblemData.residual_maps` and the
weights of :class:`forcelabel.config.SolverConfig` (the NLP's). Minimum joint effort settles
what the root and object equations leave free (a squeeze between the hands, the split between
the feet); the prior is the law's own distance dependence (a point near the end of the gate
needs a stiffer spring for the same force, so it is loaded last), down to the touch tolerance:
points closer to the surface than it cost alike (:attr:`StageVariables.prior_weight`, the
weights of ``‖v‖²``). The coefficients then follow
from ``v`` exactly (``μ = m / ‖k‖``), and the law evaluated at them
(:func:`forcelabel.contact_law.evaluate`) gives back the QP's forces.

A variable whose force per unit is below :data:`ACTIVE_FORCE_N` (a point beyond the gate, a
damper with no normal speed) and the kinetic friction of a human point that does not slide
(:data:`SLIDING_STICK`) stay at 0 and leave the QP, which is padded to a fixed size so that
one built solver serves every frame. Points that make no force take the canonical
coefficients, the lower bounds.

Solver: DAQP (a dual active-set QP solver shipped with CasADi) through ``conic``, mapped over
:data:`FRAMES_PER_CALL` frames and called through a CasADi function buffer (numpy memory passed
without conversion: a ``DM`` conversion cost more than the solve); the matrices of a call are
built at once, and every solution is checked against its KKT conditions (:func:`_kkt_holds`).
The solver and the batching were measured: docs/decisions.md#qp-solver.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from functools import lru_cache

import casadi as ca
import numpy as np

from forcelabel.config import Config, Options
from forcelabel.contact_geometry import slide_ramp, slide_velocity, tangential
from forcelabel.contact_law import distance_gate, kinetic_scales_with_normal
from forcelabel.layout import GEO_NORMAL, GEO_V_REL, TAU_JOINTS, TAU_ROOT
from forcelabel.solve.problem import ProblemData
from forcelabel.solve.result import SolveResult

ACTIVE_FORCE_N = 1e-4
"""A coefficient whose largest force per unit (scaled) value is below this, N, makes no force
in that frame and is fixed at its lower bound."""
SLIDING_STICK = 0.5
"""Kinetic friction of a human point (scene or hand) is a variable only where the point slides:
where the law's static-friction fade ``h_s`` is at most this (its speed is at least ``v0``).
At a human point that sticks, the law's kinetic direction ``ṗ̃∥ / ‖ṗ̃∥‖`` is the direction of
capture noise, and the solve would use it (a squeeze between palms, a seat-to-feet shear). An
object sliding on the floor keeps the law's kinetic friction at any speed: a box pushed at a few
cm/s needs it (see docs/decisions.md#kinetic-friction-gate)."""
RETRY_PRIOR_FACTOR = 100.0
"""A frame whose QP fails its KKT check is solved once more with ``w_prior`` × this: DAQP
failed on 1 of 181 frames of the simulated push (d) with 1.5 mm / 0.004 rad jitter and a
known floor friction (the last frame, where the filter's edge makes the box slide), and
solved it with the stronger prior."""
PAD_TO = 8
"""The QP's variable count is rounded up to a multiple of this (fewer solver builds)."""


def coefficient_scales(cfg: Config) -> np.ndarray:
    """(4,) the unit of each QP variable ``x``: ``z = scale · x`` for ``(κ, δ, ρ, m)``: the
    priors, and for ``m = μ ‖k‖`` (N) ``μ_prior · κ_prior · d0``."""
    s = cfg.solver
    m = s.mu_prior * (
        s.kappa_prior * cfg.contact_law.d0_m if kinetic_scales_with_normal(cfg.contact_law) else 1.0
    )
    return np.array([s.kappa_prior, s.delta_prior, s.rho_prior, m])


def _bounds(cfg: Config) -> tuple[np.ndarray, np.ndarray]:
    """(4,) lower and upper bounds of ``x`` (``m``'s upper bound is the constraint row, or μ's
    bound for PhysPT)."""
    s = cfg.solver
    lower = np.asarray(s.coefficient_min, dtype=float)
    upper = np.array([*s.coefficient_max, np.inf])
    if not kinetic_scales_with_normal(cfg.contact_law):
        upper[3] = s.mu_max / s.mu_prior
    return lower, upper


@lru_cache(maxsize=16)
def _qp_solver(num_vars: int, num_rows: int, solver: str, options: Options) -> ca.Function:
    """A dense QP solver of ``num_vars`` variables and ``num_rows`` constraint rows (cached on
    the configuration's solver name and options themselves)."""
    return ca.conic(
        "force_stage",
        solver,
        {"h": ca.Sparsity.dense(num_vars, num_vars), "a": ca.Sparsity.dense(num_rows, num_vars)},
        {"error_on_fail": False, **options.to_dict()},
    )


def _weighted_rows(data: ProblemData, cfg: Config, joint_torque_reference=None):
    """Per frame, the residual rows as ``(maps (T, C, R, 3), targets (T, R))`` already
    weighted: ``√w · (target − Σ_c maps[c] λ_c)`` are the weighted residuals. The joint rows
    measure ``τ_joint − joint_torque_reference`` ((T, 69) N·m, label layout; 0: the torques'
    size)."""
    s = cfg.solver
    W, Wo = data.weight_N, data.obj_weight_N
    root, obj, joints = data.residual_maps()
    w_root = np.sqrt(np.r_[np.full(3, s.w_root_torque), np.full(3, s.w_root_force)]) / W
    w_joint = np.sqrt(s.w_joint_torque) / W
    maps = [root * w_root[:, None], joints * w_joint]
    joint_target = data.tau_id[:, TAU_JOINTS]
    if joint_torque_reference is not None:
        joint_target = joint_target - np.asarray(joint_torque_reference, dtype=float)
    targets = [data.tau_id[:, TAU_ROOT] * w_root, joint_target * w_joint]
    if data.has_object:
        w_obj = np.sqrt(np.r_[np.full(3, s.w_object_torque), np.full(3, s.w_object)]) / Wo
        maps.append(obj * w_obj[:, None])
        targets.append(data.obj_wrench * w_obj)
    if data.num_hand and s.w_hand_force > 0:  # each hand force's own size
        T, Co = data.num_frames, data.num_hand
        own = np.zeros((T, data.num_points, Co, 3, 3))
        own[:, data.num_scene + np.arange(Co), np.arange(Co)] = np.eye(3) * np.sqrt(
            s.w_hand_force
        ) / W
        maps.append(own.reshape(T, data.num_points, 3 * Co, 3))
        targets.append(np.zeros((T, 3 * Co)))
    return np.concatenate(maps, axis=2), np.concatenate(targets, axis=1)


def normal_reach(spring_row: np.ndarray, cfg: Config) -> np.ndarray:
    """(..., 2) ``(κ_prior a⁺, δ_prior b⁺)``: the normal scalar ``k`` (N) at the priors of the
    law's spring row ``(a, b)`` (..., 2; m, m/s), the damper only where the spring is
    compressed (``a > 0``; docs/decisions.md#damper-reach). Its norm is the unit ``e`` of
    :class:`StageVariables`."""
    reach = np.maximum(spring_row, 0.0) * coefficient_scales(cfg)[:2]
    reach[..., 1] *= spring_row[..., 0] > 0.0
    return reach


def touch_prior_weight(
    spring_row: np.ndarray, distance_gates: np.ndarray, cfg: Config
) -> np.ndarray:
    """(...) the prior's weight on a point's normal variable ``y``, from its spring row
    (..., 2) and distance gate (...; the law's ``h(−α (d − d0))``): 1, or at a point closer to
    the surface than ``[solver] touch_tolerance_m`` ``(g e / (ḡ ē))²``, ``ḡ``, ``ē`` its
    gate and unit had it been that close (:attr:`StageVariables.prior_weight`)."""
    law, tolerance = cfg.contact_law, cfg.solver.touch_tolerance_m
    reach = normal_reach(spring_row, cfg)
    capped = reach.copy()
    capped[..., 0] = np.minimum(reach[..., 0], (law.d0_m - tolerance) * coefficient_scales(cfg)[0])
    close = law.d0_m - spring_row[..., 0] < tolerance  # the gate distance d = d0 − a
    gate_ratio = np.where(
        close, distance_gate(law, tolerance) / np.maximum(distance_gates, 1e-300), 1.0
    )
    unit, unit_capped = np.linalg.norm(reach, axis=-1), np.linalg.norm(capped, axis=-1) * gate_ratio
    return np.divide(unit, unit_capped, out=np.ones_like(unit), where=unit_capped > 0) ** 2


@dataclass(frozen=True)
class StageVariables:
    """The QP's variables per point, ``v = (y, ρ', m')`` above the coefficients' lower bounds.

    κ and δ both push along the normal, so they are one variable: ``y``, the normal scalar
    ``k`` above its base in units of ``e = ‖(κ_prior a⁺, δ_prior b⁺)‖`` (``k = a κ + b δ``,
    ``(a, b)`` the law's spring row), split between them in the proportion that costs the
    prior least (``κ / κ_prior : δ / δ_prior = κ_prior a⁺ : δ_prior b⁺``), so that the prior
    term is ``y²`` and no direction of the QP is left to the prior alone. The damper counts
    only where the spring is compressed (``a > 0``, within ``d0``): beyond the buffer the
    law would let a point that approaches fast push through its damper alone, and a foot
    in the air the frame before it lands carried load (docs/decisions.md#damper-reach).
    ``ρ' = ρ / ρ_prior``, ``m' = m / scale_m`` (:func:`coefficient_scales`).

    Attributes
    ----------
    columns : (T, C, 3, 3) force on the human (world, N) per unit of ``(y, ρ', m')``.
    base_force : (T, C, 3) N, the force at the lower bounds (all variables 0).
    normal_unit : (T, C) ``e``, N of ``k`` per unit of ``y``. base_k : (T, C) N.
    split : (T, C, 2) ``(κ / κ_prior, δ / δ_prior)`` per unit of ``y``.
    upper : (T, C, 3) upper bounds of ``v``.
    prior_weight : (T, C, 3) the prior term's weight on each variable (× ``w_prior``): 1,
        except ``y`` at a point closer to the surface than ``[solver] touch_tolerance_m``
        (or in it): ``(g e / (ḡ ē))²``, ``g`` its distance gate, and ``ḡ``, ``ē`` the gate
        and unit it would have at that distance (the spring's compression capped at ``d0 −
        touch_tolerance_m``). Every point that close costs the same per N² of normal force,
        so the prior spreads their load evenly instead of by how far each is in: below a
        capture's accuracy that depth is noise (docs/decisions.md#touch-tolerance).
    """

    columns: np.ndarray
    base_force: np.ndarray
    normal_unit: np.ndarray
    base_k: np.ndarray
    split: np.ndarray
    upper: np.ndarray
    prior_weight: np.ndarray

    @classmethod
    def build(cls, forms, cfg: Config) -> StageVariables:
        scale = coefficient_scales(cfg)
        lower, upper = _bounds(cfg)
        base = lower * scale
        reach = normal_reach(forms.spring_row, cfg)
        unit = np.linalg.norm(reach, axis=2)
        weight = np.ones(unit.shape + (3,))
        weight[..., 0] = touch_prior_weight(forms.spring_row, forms.distance_gate, cfg)
        split = np.divide(
            reach, unit[..., None], out=np.zeros_like(reach), where=unit[..., None] > 0
        )
        basis = forms.gated_basis
        normal = np.einsum("tcij,tcj->tci", basis[..., :2] * scale[:2], split)
        columns = np.stack([normal, basis[..., 2] * scale[2], basis[..., 3] * scale[3]], axis=3)
        room = np.where(split > 0, (upper[:2] - lower[:2]) / np.maximum(split, 1e-300), np.inf)
        y_max = np.where(np.isfinite(room.min(axis=2)), room.min(axis=2), 0.0)
        bounds = np.stack(
            [y_max, np.broadcast_to(upper[2] - lower[2], y_max.shape),
             np.broadcast_to(upper[3] - lower[3], y_max.shape)], axis=2
        )  # fmt: skip
        return cls(
            columns,
            np.einsum("tcij,j->tci", basis, base),
            unit,
            np.einsum("tci,i->tc", forms.spring_row, base[:2]),
            split,
            bounds,
            weight,
        )

    def coefficients(self, v: np.ndarray, cfg: Config) -> np.ndarray:
        """``(κ, δ, ρ, μ)`` (T, C, 4) at ``v`` (T, C, 3): ``μ = m / ‖k‖`` (the law's
        regularised norm) for InterPhys, ``μ = m`` for PhysPT."""
        scale = coefficient_scales(cfg)
        lower, _ = _bounds(cfg)
        coeff = np.zeros(v.shape[:2] + (4,))
        coeff[..., :2] = (lower[:2] + v[..., :1] * self.split) * scale[:2]
        coeff[..., 2:] = (lower[2:] + v[..., 1:]) * scale[2:]
        if kinetic_scales_with_normal(cfg.contact_law):
            coeff[..., 3] /= np.sqrt(self.normal_scalar(v) ** 2 + cfg.contact_law.eps**2)
        return coeff

    def normal_scalar(self, v: np.ndarray) -> np.ndarray:
        """(T, C) N, the law's normal scalar ``k`` at ``v`` (T, C, 3)."""
        return self.base_k + self.normal_unit * v[..., 0]

    @property
    def pushing_base_k(self) -> np.ndarray:
        """(T, C) N, ``k`` at the lower bounds with a pull counted as 0: just beyond ``d0``
        κ, δ > 0 make ~1e-4 N of pull, which no row may ask another variable to cover."""
        return np.maximum(self.base_k, 0.0)

    def forces(self, v: np.ndarray) -> np.ndarray:
        """(T, C, 3) N, the forces at ``v`` (T, C, 3)."""
        return self.base_force + np.einsum("tcij,tcj->tci", self.columns, v)


def _grip_rows(data: ProblemData, var: StageVariables, forms, limit_N: float):
    """Rows (T, 2, 3C) and limits (T, 2): each hand's summed normal force ≤ ``limit_N``
    (the normal force of point c is ``gate · k``)."""
    T, C = data.num_frames, data.num_points
    rows = np.zeros((T, 2, C, 3))
    limit = np.full((T, 2), float(limit_N))
    if data.hand_side is not None:
        for side in (0, 1):
            points = data.num_scene + np.flatnonzero(np.asarray(data.hand_side) == side)
            rows[:, side, points, 0] = forms.gate[:, points] * var.normal_unit[:, points]
            limit[:, side] -= (forms.gate[:, points] * var.base_k[:, points]).sum(axis=1)
    return rows.reshape(T, 2, 3 * C), limit


FRAMES_PER_CALL = 32
"""Frames solved per call of the mapped QP solver (the last call's unused slots are padded)."""


@lru_cache(maxsize=16)
def _mapped_qp_solver(num_vars: int, num_rows: int, solver: str, options: Options):
    """:func:`_qp_solver` mapped over :data:`FRAMES_PER_CALL` frames (one C++ loop)."""
    return _qp_solver(num_vars, num_rows, solver, options).map(FRAMES_PER_CALL)


class _BatchQP:
    """The mapped dense QP (``width`` variables, ``num_rows`` rows, :data:`FRAMES_PER_CALL`
    frames a call), and the numpy arrays CasADi reads its inputs from and writes its outputs
    to through a function buffer (no conversions; every array lives as long as the buffer,
    which holds raw pointers into them). Frame-major: frame k's matrices are CasADi's
    column-major blocks, ``H_k`` (symmetric) as is, ``A_k`` stored as its transpose."""

    def __init__(self, width: int, num_rows: int, cfg: Config):
        s = cfg.solver
        start = time.perf_counter()
        qp = _mapped_qp_solver(width, num_rows, s.qp_solver, s.qp_options)
        self.build_s = time.perf_counter() - start
        K = FRAMES_PER_CALL
        self.H, self.g = np.zeros((K, width, width)), np.zeros((K, width))
        self.A = np.zeros((K, width, num_rows))
        self.lba, self.uba = np.zeros((K, num_rows)), np.zeros((K, num_rows))
        self.lbx, self.ubx = np.zeros((K, width)), np.zeros((K, width))
        self.x, self.lam_x = np.zeros((K, width)), np.zeros((K, width))
        self.lam_a, self.cost = np.zeros((K, num_rows)), np.zeros(K)
        self._start_x, self._start_a = np.zeros((K, width)), np.zeros((K, num_rows))
        self._buffer, self._evaluate = qp.buffer()
        inputs = (self.H, self.g, self.A, self.lba, self.uba, self.lbx, self.ubx, self._start_x,
                  self._start_x, self._start_a)  # fmt: skip
        for i, array in enumerate(inputs):
            self._buffer.set_arg(i, memoryview(array))
        for i, array in enumerate((self.x, self.cost, self.lam_a, self.lam_x)):
            self._buffer.set_res(i, memoryview(array))

    def solve(self, R, target, rows, lba, uba, lbx, ubx, prior) -> tuple[np.ndarray, np.ndarray]:
        """``min ‖R v − target‖² + Σ p v², lba ≤ rows v ≤ uba, lbx ≤ v ≤ ubx`` for k ≤
        :data:`FRAMES_PER_CALL` frames (``R`` (k, R, width), ``rows`` (k, rows, width),
        ``prior`` (k, width) the weights ``p``): the solutions (k, width), clipped to their
        bounds, and whether each met the KKT conditions (k,)."""
        k = R.shape[0]
        Rt = R.transpose(0, 2, 1)
        self.H[:k] = 2.0 * (Rt @ R)
        diagonal = np.arange(self.H.shape[1])
        self.H[:k, diagonal, diagonal] += 2.0 * prior
        self.g[:k] = -2.0 * np.einsum("kwr,kr->kw", Rt, target)
        self.A[:k] = rows.transpose(0, 2, 1)
        self.lba[:k], self.uba[:k], self.lbx[:k], self.ubx[:k] = lba, uba, lbx, ubx
        # unused slots: a trivial problem (H = I, no constraints)
        self.H[k:], self.g[k:], self.A[k:] = np.eye(self.H.shape[1]), 0.0, 0.0
        self.lba[k:], self.uba[k:], self.lbx[k:], self.ubx[k:] = -np.inf, np.inf, -np.inf, np.inf
        self._evaluate()
        ok = _kkt_holds(
            self.H[:k], self.g[:k], rows, lba, uba, lbx, ubx, self.x[:k], self.lam_a[:k],
            self.lam_x[:k],
        )  # fmt: skip
        return np.clip(self.x[:k], lbx, ubx), ok


def _mu_limits(data: ProblemData, cfg: Config) -> np.ndarray:
    """(C,) the largest μ of each point: ``mu_max``, or for the object–scene points a known
    friction (:attr:`ProblemData.object_scene_mu`, held by :func:`_coulomb_rows`)."""
    limit = np.full(data.num_points, float(cfg.solver.mu_max))
    if data.object_scene_mu is not None:
        limit[data.num_human :] = data.object_scene_mu
    return limit


def _law_rows(var: StageVariables, active: np.ndarray, cfg: Config, mu_limit: np.ndarray):
    """Rows (T, C, 3C) and their lower bounds (T, C), one per point: ``k ≥ m / μ_limit``
    (InterPhys) or ``k ≥ 0`` (PhysPT) in the variables ``v``; −inf where neither the normal
    nor the kinetic variable is free. ``k`` at the lower bounds counts as ≥ 0
    (:attr:`StageVariables.pushing_base_k`): otherwise a point just beyond ``d0`` whose
    normal variable is not free could not meet its row (DAQP, qpOASES and OSQP all failed on
    such a frame of the box lift with 1.5 mm jitter, simulator seed 2)."""
    T, C = var.base_k.shape
    rows = np.zeros((T, C, C, 3))
    index = np.arange(C)
    rows[:, index, index, 0] = var.normal_unit
    if kinetic_scales_with_normal(cfg.contact_law):
        with np.errstate(divide="ignore"):
            inverse = np.where(mu_limit > 0, 1.0 / mu_limit, 0.0)
        rows[:, index, index, 2] = -coefficient_scales(cfg)[3] * inverse
    has_row = active[..., (0, 2)].any(axis=2)
    return rows.reshape(T, C, 3 * C), np.where(has_row, -var.pushing_base_k, -np.inf)


def _cone_rows(var: StageVariables, forms, points: np.ndarray, mu, cfg: Config, active):
    """Friction-cone rows of ``points`` in the gated forces, (T, P, 3C) with lower bounds
    (T, P): ``‖f_static‖ + ‖f_kinetic‖ ≤ μ N`` (``N = gate · k`` the normal force; the sum
    bounds the tangential force's size); −inf where the point has no free friction. The
    normal force at the lower bounds counts as ≥ 0 (κ, δ > 0 make ~1e-4 N of pull above d0;
    a row that asked the friction to cover it could not be met)."""
    T, C = var.base_k.shape
    gate = forms.gate[:, points]
    rows = np.zeros((T, len(points), C, 3))
    index = np.arange(len(points))
    rows[:, index, points, 0] = mu * gate * var.normal_unit[:, points]
    rows[:, index, points, 1] = -np.linalg.norm(var.columns[:, points][..., 1], axis=2)
    rows[:, index, points, 2] = -gate * coefficient_scales(cfg)[3]
    lower = -mu * gate * var.pushing_base_k[:, points]
    has_friction = active[:, points, 1:].any(axis=2)
    return rows.reshape(T, len(points), 3 * C), np.where(has_friction, lower, -np.inf)


def _coulomb_rows(data: ProblemData, var: StageVariables, forms, active: np.ndarray, cfg):
    """With a known object–scene friction ``μ`` (:attr:`ProblemData.object_scene_mu`), the
    Coulomb rows ``(rows (T, R, 3C), lower (T, R))``, ``active`` (T, C, 3) updated and the
    (T, C) mask of the points that slide; ``(None, active, None)`` when μ is unknown.

    - Object–scene points that slide (faster than ``object_scene_slide_mps``, within
      ``d0`` of the scene or not, in frames where the object slides as a whole:
      :func:`forcelabel.contact_geometry.slide_velocity` of its touching points above the
      threshold): no static friction, and kinetic friction along the law's direction,
      against the sliding velocity: exactly μ N where the object slides at twice the
      threshold or more (:func:`solve_forces` ties their kinetic variable to the normal one,
      ``m = μ k``, so they need no row), between ``r μ N`` and μ N below that (``r`` the
      :func:`forcelabel.contact_geometry.slide_ramp`: capture noise alone moves a box at
      rest that fast at a sequence's ends). The others: ``‖f_static‖ + ‖f_kinetic‖ ≤ μ N``.
    - Hand points, in the frames where the object rests on the scene (one of its points
      within ``d0``): the same cone with ``hand_object_mu``
      (:class:`forcelabel.config.SolverConfig`). The law's static friction does not scale
      with the normal force, so without it the palms on the back of a pushed box carried its
      weight by friction alone and spared the floor's μ N.
    """
    mu = data.object_scene_mu
    T, C = data.num_frames, data.num_points
    points = np.arange(data.num_human, C)
    if mu is None or not len(points):
        return None, active, None
    if not kinetic_scales_with_normal(cfg.contact_law):
        raise ValueError(
            "a known object-scene friction needs the InterPhys law (contact_law.model = "
            "\"interphys\"); the PhysPT law has no friction coefficient"
        )
    geo = data.geometry[:, points]
    normal, v = geo[..., GEO_NORMAL], geo[..., GEO_V_REL]
    v_tangent = tangential(v, normal)
    touching = forms.distance_gate[:, points] >= 0.5  # within d0 of the scene
    threshold = cfg.contact_law.object_scene_slide_mps
    speed = np.linalg.norm(slide_velocity(v, normal, touching), axis=1)
    ramp = slide_ramp(speed, threshold)[:, None]
    slides = (np.linalg.norm(v_tangent, axis=2) > threshold) & (speed > threshold)[:, None]
    slides &= active[:, points, 0] & active[:, points, 2] & (mu > 0)
    tied = slides & (ramp >= 1.0)  # sliding fast: m = μ k (solve_forces)
    active = active.copy()
    active[:, points, 1] &= ~slides
    active[:, points, 2] &= ~tied
    if mu == 0:  # frictionless: no tangential force at all
        active[:, points, 1:] = False
    rows, lower = _cone_rows(var, forms, points, mu, cfg, active)
    lower = np.where(slides, -np.inf, lower)
    # sliding slowly: the kinetic friction between ramp · μ N and μ N (the law's own row)
    slow = slides & ~tied
    slow_rows = np.zeros((T, len(points), C, 3))
    index = np.arange(len(points))
    slow_rows[:, index, points, 0] = -ramp * mu * var.normal_unit[:, points]
    slow_rows[:, index, points, 2] = coefficient_scales(cfg)[3]
    slow_lower = np.where(slow, ramp * mu * var.base_k[:, points], -np.inf)
    hands = np.arange(data.num_scene, data.num_human)
    rests = touching.any(1)
    hand_rows, hand_lower = _cone_rows(var, forms, hands, cfg.solver.hand_object_mu, cfg, active)
    hand_lower = np.where(rests[:, None], hand_lower, -np.inf)
    sliding = np.zeros((T, C), dtype=bool)
    sliding[:, points] = tied
    rows = np.concatenate([rows, slow_rows.reshape(T, len(points), 3 * C), hand_rows], axis=1)
    return (rows, np.concatenate([lower, slow_lower, hand_lower], axis=1)), active, sliding


def solve_forces(
    data: ProblemData,
    cfg: Config,
    joint_torque_reference: np.ndarray | None = None,
    extra_rows: tuple[np.ndarray, np.ndarray] | None = None,
) -> SolveResult:
    """Solve every frame's force QP (see the module docstring).

    ``joint_torque_reference`` (T, 69) N·m, label layout: the joint-torque term measures the
    torques' distance from it instead of their size. Given the true torques of a simulation
    (and a ``w_joint_torque`` that dominates the prior) this is the **torque oracle**: the
    closest the law's reachable forces come to the truth, whatever the criterion
    (:func:`pipelines.validate.run_case`).

    ``extra_rows`` ``(maps (T, C, R, 3), targets (T, R))``: more weighted residual rows,
    ``targets − Σ_c maps[c] λ_c`` (λ_c the force on the human, N; weights already applied),
    added to the cost: e.g. a simulation's true seat force (the seat oracle of
    :func:`pipelines.validate.seat_oracle`).
    """
    if data.num_frames > FRAMES_PER_BLOCK:
        return _solve_in_blocks(data, cfg, joint_torque_reference, extra_rows)
    start_time = time.perf_counter()
    s = cfg.solver
    T, C = data.num_frames, data.num_points
    forms = data.linear_forms(cfg.contact_law)
    var = StageVariables.build(forms, cfg)
    maps, targets = _weighted_rows(data, cfg, joint_torque_reference)
    if extra_rows is not None:
        maps = np.concatenate([maps, extra_rows[0]], axis=2)
        targets = np.concatenate([targets, extra_rows[1]], axis=1)
    active = (np.abs(var.columns).max(axis=2) > ACTIVE_FORCE_N) & (var.upper > 0)
    active[:, : data.num_human, 2] &= forms.stick[:, : data.num_human] <= SLIDING_STICK
    mu_limit = _mu_limits(data, cfg)
    active[..., 2] &= mu_limit > 0
    coulomb, active, sliding = _coulomb_rows(data, var, forms, active, cfg)
    columns, base_force = var.columns, var.base_force
    if sliding is not None:  # kinetic friction tied to the normal force: m = μ k
        kinetic_per_k = np.where(sliding, mu_limit / coefficient_scales(cfg)[3], 0.0)
        columns = columns.copy()
        columns[..., 0] += (kinetic_per_k * var.normal_unit)[..., None] * var.columns[..., 2]
        base_force = base_force + (kinetic_per_k * var.base_k)[..., None] * var.columns[..., 2]
    R = np.matmul(maps, columns).transpose(0, 2, 1, 3).reshape(T, maps.shape[2], 3 * C)
    targets = targets - np.einsum("tcri,tci->tr", maps, base_force, optimize=True)
    law_rows, law_lower = _law_rows(var, active, cfg, mu_limit)
    grip_rows, grip_limit = _grip_rows(data, var, forms, s.max_grip_bw * data.weight_N)
    rows = [law_rows, grip_rows]
    lower = [law_lower, np.full((T, 2), -np.inf)]
    upper_rows = [np.full((T, C), np.inf), grip_limit]
    if coulomb is not None:
        rows.append(coulomb[0]), lower.append(coulomb[1])
        upper_rows.append(np.full(coulomb[1].shape, np.inf))
    rows = np.concatenate(rows, axis=1)
    lower, upper_rows = np.concatenate(lower, axis=1), np.concatenate(upper_rows, axis=1)
    active, upper = active.reshape(T, 3 * C), var.upper.reshape(T, 3 * C)
    # each frame's free variables first, then padding: index 3C, a zero column, unbounded and
    # decoupled (it stays at 0)
    width = PAD_TO * -(-max(1, int(active.sum(axis=1).max())) // PAD_TO)
    order = np.argsort(~active, axis=1, kind="stable")[:, :width]
    is_pad = ~np.take_along_axis(active, order, axis=1)
    cols = np.where(is_pad, 3 * C, order)
    if cols.shape[1] < width:  # fewer variables than the padded width
        extra = width - cols.shape[1]
        cols = np.concatenate([cols, np.full((T, extra), 3 * C)], axis=1)
        is_pad = np.concatenate([is_pad, np.ones((T, extra), dtype=bool)], axis=1)
    R_free = np.take_along_axis(
        np.concatenate([R, np.zeros(R.shape[:2] + (1,))], 2), cols[:, None], 2
    )
    rows_free = np.take_along_axis(
        np.concatenate([rows, np.zeros(rows.shape[:2] + (1,))], 2), cols[:, None], 2
    )
    lbx = np.where(is_pad, -np.inf, 0.0)
    ubx = np.where(is_pad, np.inf, np.take_along_axis(np.c_[upper, np.zeros(T)], cols, 1))
    weight = np.take_along_axis(np.c_[var.prior_weight.reshape(T, 3 * C), np.ones(T)], cols, 1)
    prior = np.where(is_pad, 0.5, s.w_prior * weight)  # the padding's H = 1
    qp = _BatchQP(width, rows.shape[1], cfg)
    V_free, ok = np.zeros((T, width)), np.zeros(T, dtype=bool)
    for start in range(0, T, FRAMES_PER_CALL):
        f = slice(start, min(start + FRAMES_PER_CALL, T))
        V_free[f], ok[f] = qp.solve(
            R_free[f], targets[f], rows_free[f], lower[f], upper_rows[f], lbx[f], ubx[f],
            prior[f],
        )  # fmt: skip
    retry = np.flatnonzero(~ok)  # once, with a stronger prior (a better-conditioned QP)
    for start in range(0, len(retry), FRAMES_PER_CALL):
        f = retry[start : start + FRAMES_PER_CALL]
        V_free[f], ok[f] = qp.solve(
            R_free[f], targets[f], rows_free[f], lower[f], upper_rows[f], lbx[f], ubx[f],
            np.where(is_pad[f], 0.5, RETRY_PRIOR_FACTOR * prior[f]),
        )  # fmt: skip
    V = np.zeros((T, 3 * C + 1))
    np.put_along_axis(V, cols, np.where(is_pad, 0.0, V_free), axis=1)
    V = V[:, : 3 * C]
    failed = np.flatnonzero(~ok).tolist()
    V = V.reshape(T, C, 3)
    k_push = np.maximum(var.normal_scalar(V), 0.0)  # N, the solved normal scalars
    if sliding is not None:
        V[..., 2] = np.where(sliding, kinetic_per_k * k_push, V[..., 2])
    if kinetic_scales_with_normal(cfg.contact_law):  # μ ≤ its limit exactly
        limit = mu_limit * k_push / coefficient_scales(cfg)[3]
        V[..., 2] = np.clip(V[..., 2], 0.0, limit)
    # a point that makes (next to) no force takes the canonical coefficients: the lower bounds
    V[np.linalg.norm(var.forces(V), axis=2) < ACTIVE_FORCE_N] = 0.0
    return SolveResult(
        var.coefficients(V, cfg),
        status=["Solve_Succeeded" if not failed else f"QP_Failed in {len(failed)} frame(s)"],
        converged=not failed,
        wall_s=time.perf_counter() - start_time,
        build_s=qp.build_s,
        method="force_first",
        forces_N=var.forces(V),
        failed_frames=failed,
    )


FRAMES_PER_BLOCK = 512
"""Frames whose QPs are set up at once (about 0.6 MB a frame with a box lift's 38 points):
a long capture is solved in blocks of this many frames, its memory bounded; the frames' QPs
are independent, so the blocks give the same forces (docs/decisions.md#frame-blocks)."""


def _solve_in_blocks(
    data: ProblemData, cfg: Config, joint_torque_reference, extra_rows
) -> SolveResult:
    """:func:`solve_forces` block by block (:data:`FRAMES_PER_BLOCK`), joined into one
    result (a status per block)."""
    start_time = time.perf_counter()
    parts, failed = [], []
    for start in range(0, data.num_frames, FRAMES_PER_BLOCK):
        f = slice(start, start + FRAMES_PER_BLOCK)
        part = solve_forces(
            data.frames(f), cfg,
            None if joint_torque_reference is None else joint_torque_reference[f],
            None if extra_rows is None else (extra_rows[0][f], extra_rows[1][f]),
        )  # fmt: skip
        parts.append(part)
        failed += [start + frame for frame in part.failed_frames]
    return SolveResult(
        np.concatenate([part.coeff for part in parts]),
        status=[status for part in parts for status in part.status],
        converged=all(part.converged for part in parts),
        wall_s=time.perf_counter() - start_time,
        build_s=sum(part.build_s for part in parts),
        method="force_first",
        forces_N=np.concatenate([part.forces_N for part in parts]),
        failed_frames=failed,
    )


KKT_TOLERANCE = 1e-6
"""Relative tolerance of the stationarity in :func:`_kkt_holds` (of the gradient's scale)."""
FEASIBILITY_TOLERANCE = 1e-3
"""How far a QP solution may break a bound, in units of the scaled coefficients (1e-3 × a
prior: at most about 0.1 N of force; the solution is then clipped to its bounds), or a row,
in N of the normal scalar ``k`` (:data:`ROW_TOLERANCE_N`). DAQP's default tolerances leave up
to 2e-4 and 0.03 N on the simulations; tightening them (``primal_tol`` 1e-9, ``zero_tol``
1e-14) made it fail on the box lift."""
ROW_TOLERANCE_N = 0.1
"""How far a QP solution may break a row ``k − m / μ_max ≥ 0``, N."""


def _kkt_holds(H, g, A, lba, uba, lbx, ubx, x, lam_a, lam_x) -> np.ndarray:
    """(k,) whether each ``x`` (k, n) with multipliers ``lam_a``, ``lam_x`` (CasADi's signs:
    the Lagrangian's gradient is ``H x + g + Aᵀ lam_a + lam_x``) solves ``min ½xᵀHx + gᵀx,
    lba ≤ A x ≤ uba, lbx ≤ x ≤ ubx`` (``H`` (k, n, n), ``A`` (k, rows, n)): finite, feasible,
    stationary, and with multipliers of the right sign."""
    Hx = np.einsum("kij,kj->ki", H, x)
    ax = np.einsum("krn,kn->kr", A, x)
    tol = KKT_TOLERANCE * (1.0 + np.abs(g).max(axis=1) + np.abs(Hx).max(axis=1))
    finite = np.isfinite(x).all(axis=1) & np.isfinite(lam_a).all(axis=1)
    feasible = (
        (ax >= lba - ROW_TOLERANCE_N).all(axis=1)
        & (ax <= uba + ROW_TOLERANCE_N).all(axis=1)
        & (x >= lbx - FEASIBILITY_TOLERANCE).all(axis=1)
        & (x <= ubx + FEASIBILITY_TOLERANCE).all(axis=1)
    )
    gradient = Hx + g + np.einsum("krn,kr->kn", A, lam_a) + lam_x
    stationary = np.abs(gradient).max(axis=1) <= tol
    at_lower = np.abs(ax - lba) <= np.abs(ax - uba)
    signs = np.where(at_lower, lam_a <= tol[:, None], lam_a >= -tol[:, None]).all(axis=1)
    return finite & feasible & stationary & signs
