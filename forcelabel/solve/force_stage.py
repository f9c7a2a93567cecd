"""The force-first solve: per frame, one convex QP over exactly the forces the law can make.

At a frame's fixed geometry the contact law is linear (:func:`forcelabel.contact_law.
linear_form_function`): point c's force on the human is ``λ_c = B_c z_c`` with
``z_c = (κ, δ, ρ, m)``, ``m = μ ‖k‖`` (InterPhys) or ``μ`` (PhysPT), and its normal scalar is
``k_c = s_c · (κ, δ)``. So the forces the law can make with the coefficients in their bounds
form a polyhedron, and the force distribution over it is a convex QP per frame in the
variables of :class:`StageVariables` (``v = (y, ρ', m')`` per point, κ and δ merged):

    min  w_rf ‖r_root,force / W‖² + w_rt ‖r_root,torque / (W·1 m)‖²
         + w_obj ‖r_obj,force / W_obj‖² + w_obj,t ‖r_obj,torque / (W_obj·1 m)‖²
         + w_τ ‖τ_joint / (W·1 m)‖² + w_prior ‖v‖²
    s.t. 0 ≤ v ≤ upper,   k_c ≥ m_c / μ_max  (μ ≤ μ_max, hence k ≥ 0: no pull),
         Σ_{c ∈ hand} gate_c k_c ≤ max_grip_bw · W  (each hand's summed push)

with the residuals of :meth:`forcelabel.solve.problem.ProblemData.residual_maps` and the
weights of :class:`forcelabel.config.SolverConfig` (the NLP's). Minimum joint effort settles
what the root and object equations leave free (a squeeze between the hands, the split between
the feet); the prior is the law's own distance dependence (a point near the end of the gate
needs a stiffer spring for the same force, so it is loaded last). The coefficients then follow
from ``v`` exactly (``μ = m / ‖k‖``), and the law evaluated at them
(:func:`forcelabel.contact_law.evaluate`) gives back the QP's forces.

A variable whose force per unit is below :data:`ACTIVE_FORCE_N` (a point beyond the gate, a
damper with no normal speed) and the kinetic friction of a human point that does not slide
(:data:`SLIDING_STICK`) stay at 0 and leave the QP, which is padded to a fixed size so that
one built solver serves every frame. Points that make no force take the canonical
coefficients, the lower bounds.

Solver: DAQP (a dual active-set QP solver shipped with CasADi) through ``conic``, called frame
by frame through a CasADi function buffer (numpy memory passed without conversion); every
solution is checked against its KKT conditions (:func:`_kkt_holds`).
"""

from __future__ import annotations

import json
import time
from dataclasses import dataclass
from functools import lru_cache

import casadi as ca
import numpy as np

from forcelabel.config import Config
from forcelabel.contact_law import kinetic_scales_with_normal
from forcelabel.solve.problem import ProblemData
from forcelabel.solve.result import SolveResult

ACTIVE_FORCE_N = 1e-4
"""A coefficient whose largest force per unit (scaled) value is below this, N, makes no force
in that frame and is fixed at its lower bound."""
SLIDING_STICK = 0.5
"""Kinetic friction of a human point (scene or hand) is a variable only where the point slides:
where the law's static-friction fade ``h_s`` is at most this (its speed is at least ``v0``).
At a human point that sticks, the law's kinetic direction ``ṗ̃∥ / ‖ṗ̃∥‖`` is the direction of
capture noise, and the solve would use it: measured, a 6 kg box between flat palms labelled
with a 23× squeeze (kinetic friction in a noise direction, made large by the normal force
behind it) and a seated person with 9 % of body weight of horizontal force between the seat
and the feet (3 % in the truth). An object sliding on the floor keeps the law's kinetic
friction at any speed: a box pushed at a few cm/s needs it (box push (d): hand-force RMSE 5.6
→ 14 % of its weight without it)."""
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
def _qp_solver(num_vars: int, num_rows: int, solver: str, options_json: str) -> ca.Function:
    """A dense QP solver of ``num_vars`` variables and ``num_rows`` constraint rows."""
    return ca.conic(
        "force_stage",
        solver,
        {"h": ca.Sparsity.dense(num_vars, num_vars), "a": ca.Sparsity.dense(num_rows, num_vars)},
        {"error_on_fail": False, **json.loads(options_json)},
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
    joint_target = data.tau_id[:, :69]
    if joint_torque_reference is not None:
        joint_target = joint_target - np.asarray(joint_torque_reference, dtype=float)
    targets = [data.tau_id[:, 69:75] * w_root, joint_target * w_joint]
    if data.has_object:
        w_obj = np.sqrt(np.r_[np.full(3, s.w_object_torque), np.full(3, s.w_object)]) / Wo
        maps.append(obj * w_obj[:, None])
        targets.append(data.obj_wrench * w_obj)
    return np.concatenate(maps, axis=2), np.concatenate(targets, axis=1)


@dataclass(frozen=True)
class StageVariables:
    """The QP's variables per point, ``v = (y, ρ', m')`` above the coefficients' lower bounds.

    κ and δ both push along the normal, so they are one variable: ``y``, the normal scalar
    ``k`` above its base in units of ``e = ‖(κ_prior a⁺, δ_prior b⁺)‖`` (``k = a κ + b δ``,
    ``(a, b)`` the law's spring row), split between them in the proportion that costs the
    prior least (``κ / κ_prior : δ / δ_prior = κ_prior a⁺ : δ_prior b⁺``), so that the prior
    term is ``y²`` and no direction of the QP is left to the prior alone. ``ρ' = ρ / ρ_prior``,
    ``m' = m / scale_m`` (:func:`coefficient_scales`).

    Attributes
    ----------
    columns : (T, C, 3, 3) force on the human (world, N) per unit of ``(y, ρ', m')``.
    base_force : (T, C, 3) N, the force at the lower bounds (all variables 0).
    normal_unit : (T, C) ``e``, N of ``k`` per unit of ``y``. base_k : (T, C) N.
    split : (T, C, 2) ``(κ / κ_prior, δ / δ_prior)`` per unit of ``y``.
    upper : (T, C, 3) upper bounds of ``v``.
    """

    columns: np.ndarray
    base_force: np.ndarray
    normal_unit: np.ndarray
    base_k: np.ndarray
    split: np.ndarray
    upper: np.ndarray

    @classmethod
    def build(cls, forms, cfg: Config) -> StageVariables:
        scale = coefficient_scales(cfg)
        lower, upper = _bounds(cfg)
        base = lower * scale
        reach = np.maximum(forms.spring_row, 0.0) * scale[:2]  # (T, C, 2): κ_prior a⁺, δ_prior b⁺
        unit = np.linalg.norm(reach, axis=2)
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
            k = self.base_k + self.normal_unit * v[..., 0]
            coeff[..., 3] /= np.sqrt(k**2 + cfg.contact_law.eps**2)
        return coeff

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


class _FrameQP:
    """One built dense QP of ``width`` variables and ``num_rows`` rows, and the numpy arrays
    CasADi reads its inputs from and writes its outputs to (through a function buffer: no
    conversions). A frame's ``n`` free variables come first; the rest are padding (decoupled,
    unconstrained, at 0)."""

    def __init__(self, width: int, num_rows: int, cfg: Config):
        s = cfg.solver
        start = time.perf_counter()
        qp = _qp_solver(width, num_rows, s.qp_solver, json.dumps(s.qp_options, sort_keys=True))
        self.build_s = time.perf_counter() - start
        self.H, self.g = np.zeros((width, width)), np.zeros(width)
        self.A = np.zeros((width, num_rows))  # column-major (rows, width): CasADi's layout
        self.lba, self.uba = np.zeros(num_rows), np.zeros(num_rows)
        self.lbx, self.ubx = np.zeros(width), np.zeros(width)
        self.x, self.lam_a, self.lam_x = np.zeros(width), np.zeros(num_rows), np.zeros(width)
        # x0 and λ_x0, λ_a0 (unused by DAQP) and the cost: CasADi holds raw pointers into
        # every one of these arrays, so each must live as long as the buffer
        self._start_x, self._start_a, self._cost = np.zeros(width), np.zeros(num_rows), np.zeros(1)
        self._buffer, self._evaluate = qp.buffer()
        inputs = (self.H, self.g, self.A, self.lba, self.uba, self.lbx, self.ubx, self._start_x,
                  self._start_x, self._start_a)  # fmt: skip
        for i, array in enumerate(inputs):
            self._buffer.set_arg(i, memoryview(array))
        for i, array in enumerate((self.x, self._cost, self.lam_a, self.lam_x)):
            self._buffer.set_res(i, memoryview(array))

    def solve(self, R, target, rows, lba, uba, upper, prior: float) -> tuple[np.ndarray, bool]:
        """``min ‖R v − target‖² + prior ‖v‖², lba ≤ rows v ≤ uba, 0 ≤ v ≤ upper`` for the
        ``n`` free variables (``R`` (rows, n), ``rows`` (num_rows, n)): the solution (n,),
        clipped to its bounds, and whether it met the KKT conditions."""
        n = R.shape[1]
        free, pad = slice(0, n), slice(n, None)
        self.H[:] = 0.0
        self.H[free, free] = 2.0 * (R.T @ R)
        padding = np.ones(self.H.shape[0] - n)  # decoupled, unconstrained: stays at 0
        self.H[np.diag_indices(self.H.shape[0])] += np.r_[np.full(n, 2.0 * prior), padding]
        self.g[:] = 0.0
        self.g[free] = -2.0 * (R.T @ target)
        self.A[:] = 0.0
        self.A[free] = rows.T
        self.lba[:], self.uba[:] = lba, uba
        self.lbx[free], self.ubx[free] = 0.0, upper
        self.lbx[pad], self.ubx[pad] = -np.inf, np.inf
        self._evaluate()
        ok = _kkt_holds(self.H, self.g, self.A.T, self.lba, self.uba, self.lbx, self.ubx,
                        self.x, self.lam_a, self.lam_x)  # fmt: skip
        return np.clip(self.x[free], 0.0, upper), ok


def _law_rows(var: StageVariables, active: np.ndarray, cfg: Config):
    """Rows (T, C, 3C) and their lower bounds (T, C), one per point: ``k ≥ m / μ_max``
    (InterPhys) or ``k ≥ 0`` (PhysPT) in the variables ``v``; −inf where neither the normal
    nor the kinetic variable is free."""
    T, C = var.base_k.shape
    rows = np.zeros((T, C, C, 3))
    index = np.arange(C)
    rows[:, index, index, 0] = var.normal_unit
    if kinetic_scales_with_normal(cfg.contact_law):
        rows[:, index, index, 2] = -coefficient_scales(cfg)[3] / cfg.solver.mu_max
    has_row = active[..., (0, 2)].any(axis=2)
    return rows.reshape(T, C, 3 * C), np.where(has_row, -var.base_k, -np.inf)


def solve_forces(
    data: ProblemData, cfg: Config, joint_torque_reference: np.ndarray | None = None
) -> SolveResult:
    """Solve every frame's force QP (see the module docstring).

    ``joint_torque_reference`` (T, 69) N·m, label layout: the joint-torque term measures the
    torques' distance from it instead of their size. Given the true torques of a simulation
    (and a ``w_joint_torque`` that dominates the prior) this is the **torque oracle**: the
    closest the law's reachable forces come to the truth, whatever the criterion
    (:func:`pipelines.validate.run_case`).
    """
    start_time = time.perf_counter()
    s = cfg.solver
    T, C = data.num_frames, data.num_points
    forms = data.linear_forms(cfg.contact_law)
    var = StageVariables.build(forms, cfg)
    maps, targets = _weighted_rows(data, cfg, joint_torque_reference)
    R = np.matmul(maps, var.columns).transpose(0, 2, 1, 3).reshape(T, maps.shape[2], 3 * C)
    targets = targets - np.einsum("tcri,tci->tr", maps, var.base_force)
    active = (np.abs(var.columns).max(axis=2) > ACTIVE_FORCE_N) & (var.upper > 0)
    active[:, : data.num_human, 2] &= forms.stick[:, : data.num_human] <= SLIDING_STICK
    if s.mu_max <= 0:
        active[..., 2] = False
    law_rows, law_lower = _law_rows(var, active, cfg)
    grip_rows, grip_limit = _grip_rows(data, var, forms, s.max_grip_bw * data.weight_N)
    rows = np.concatenate([law_rows, grip_rows], axis=1)
    lower = np.concatenate([law_lower, np.full((T, 2), -np.inf)], axis=1)
    upper_rows = np.concatenate([np.full((T, C), np.inf), grip_limit], axis=1)
    active, upper = active.reshape(T, 3 * C), var.upper.reshape(T, 3 * C)
    width = PAD_TO * -(-max(1, int(active.sum(axis=1).max())) // PAD_TO)
    qp = _FrameQP(width, rows.shape[1], cfg)
    V = np.zeros((T, 3 * C))
    failed = []
    for t in range(T):
        cols = np.flatnonzero(active[t])
        V[t, cols], ok = qp.solve(
            R[t][:, cols], targets[t], rows[t][:, cols], lower[t], upper_rows[t],
            upper[t, cols], s.w_prior,
        )  # fmt: skip
        if not ok:
            failed.append(t)
    V = V.reshape(T, C, 3)
    if kinetic_scales_with_normal(cfg.contact_law) and s.mu_max > 0:  # μ ≤ μ_max exactly
        k = var.base_k + var.normal_unit * V[..., 0]
        limit = s.mu_max * np.maximum(k, 0.0) / coefficient_scales(cfg)[3]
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


def _kkt_holds(H, g, A, lba, uba, lbx, ubx, x, lam_a, lam_x) -> bool:
    """Whether ``x`` with multipliers ``lam_a``, ``lam_x`` (CasADi's signs: the Lagrangian's
    gradient is ``H x + g + Aᵀ lam_a + lam_x``) solves ``min ½xᵀHx + gᵀx, lba ≤ A x ≤ uba,
    lbx ≤ x ≤ ubx``: finite, feasible, stationary, and with multipliers of the right sign."""
    if not (np.all(np.isfinite(x)) and np.all(np.isfinite(lam_a))):
        return False
    tol = KKT_TOLERANCE * (1.0 + np.abs(g).max() + np.abs(H @ x).max())
    ax = A @ x
    feasible = (
        np.all(ax >= lba - ROW_TOLERANCE_N)
        and np.all(ax <= uba + ROW_TOLERANCE_N)
        and np.all(x >= lbx - FEASIBILITY_TOLERANCE)
        and np.all(x <= ubx + FEASIBILITY_TOLERANCE)
    )
    stationary = np.abs(H @ x + g + A.T @ lam_a + lam_x).max() <= tol
    at_lower = np.abs(ax - lba) <= np.abs(ax - uba)
    signs = np.where(at_lower, lam_a <= tol, lam_a >= -tol)  # lower rows push up: λ ≤ 0
    return bool(feasible and stationary and np.all(signs))
