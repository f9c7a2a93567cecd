"""The straightforward formulation, kept as a reference: slow, simple, and ours to compare with.

One NLP over a few frames, written as the equations read: all 75 Euler–Lagrange rows as
residuals, all of ``τ`` as variables, the contact law substituted per point, constants
embedded, IPOPT. It has no windows, no lifted residuals and no derivative structure, so it
does not scale (about 1 frame/s); ``make bench`` measures against it, and the tests use it as
an oracle on a few frames. Weights, priors and bounds are the configuration's
(:class:`forcelabel.config.SolverConfig`); the joint rows get ``w_joint_torque``, and the
prior on κ and δ of a point closer to the surface than the touch tolerance the force stage's
weight (:func:`forcelabel.solve.force_stage.touch_prior_weight`).
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import casadi as ca
import numpy as np

from forcelabel.config import Config
from forcelabel.contact_law import contact_force_function, linear_form_function
from forcelabel.layout import (
    TAU_JOINTS,
    TAU_ROOT,
    TAU_ROOT_FORCE,
    TAU_ROOT_TORQUE,
    TAU_WIDTH,
    WRENCH_FORCE,
    WRENCH_TORQUE,
)
from forcelabel.solve.force_stage import touch_prior_weight


@dataclass
class ReferenceSolution:
    """Forces of the first frames: ``forces`` per contact group, (n, C_g, 3) N world (on the
    human, on the object for object–scene points); ``tau`` (n, 75); ``wall_s`` the build and
    solve time, s; ``status`` IPOPT's."""

    forces: dict
    tau: np.ndarray
    wall_s: float
    status: str


def straightforward_solve(
    stages, cfg: Config, num_frames: int, max_iter: int = 500
) -> ReferenceSolution:
    """Solve the first ``num_frames`` frames of ``stages`` (:func:`forcelabel.labeling.
    prepare_stages`) with the straightforward NLP (see the module docstring); a solve that
    stops at ``max_iter`` is returned with IPOPT's status, not raised."""
    start = time.perf_counter()
    s = cfg.solver
    st = stages
    groups = [st.scene_in] + ([st.hand_in, st.obj_scene_in] if st.hand_in is not None else [])
    prior = np.array([s.kappa_prior, s.delta_prior, s.rho_prior, s.mu_prior])
    lower = np.asarray(s.coefficient_min)
    upper = np.array([*s.coefficient_max, s.mu_max / s.mu_prior])
    row_weight = np.zeros(TAU_WIDTH)
    row_weight[TAU_JOINTS] = s.w_joint_torque
    row_weight[TAU_ROOT_TORQUE] = s.w_root_torque
    row_weight[TAU_ROOT_FORCE] = s.w_root_force
    opti = ca.Opti()
    cost = 0
    forces = {g.group: [] for g in groups}
    taus = []
    for t in range(num_frames):
        tau = opti.variable(TAU_WIDTH)
        taus.append(tau)
        residual = st.dyn.tau_id[t] - tau
        obj_force, obj_torque = 0, 0
        for inputs in groups:
            law = contact_force_function(cfg.contact_law, inputs.group)
            coeff = opti.variable(4, len(inputs.names))
            opti.subject_to(opti.bounded(np.tile(lower[:, None], len(inputs.names)), coeff,
                                         np.tile(upper[:, None], len(inputs.names))))  # fmt: skip
            opti.set_initial(coeff, np.tile(np.maximum(lower, 1e-3)[:, None], len(inputs.names)))
            frame = []
            for c in range(len(inputs.names)):
                geometry = (inputs.p_rel_m[t, c], inputs.normal[t, c], inputs.v_rel_mps[t, c],
                            inputs.friction_source[t, c])  # fmt: skip
                form = linear_form_function(cfg.contact_law, inputs.group)(*geometry)
                touch = touch_prior_weight(np.asarray(form[1]).ravel(), float(form[4]), cfg)
                cost = cost + s.w_prior * (
                    touch * ca.sumsqr(coeff[:2, c]) + ca.sumsqr(coeff[2:, c])
                )
                f, _ = law(coeff[:, c] * prior, *geometry)
                frame.append(f)
                if inputs.jacobian is not None:  # on the human
                    residual = residual - ca.mtimes(inputs.jacobian[t, c].T, f)
                if inputs.group != "scene":  # on the object: −f from a hand, f from the scene
                    on_obj = -f if inputs.group == "hand" else f
                    at = inputs.nearest_W if inputs.group == "hand" else inputs.points_W
                    lever = at[t, c] - st.obj_dyn.origin_W[t]
                    obj_force = obj_force + on_obj
                    obj_torque = obj_torque + ca.cross(ca.DM(lever), on_obj)
            forces[inputs.group].append(ca.horzcat(*frame))
        # the joint rows are τ itself; the root rows are what no contact explains
        joint = ca.vertcat(tau[TAU_JOINTS], residual[TAU_ROOT] + tau[TAU_ROOT])
        cost = cost + ca.sumsqr(np.sqrt(row_weight) * joint / st.weight_N)
        opti.subject_to(residual[TAU_JOINTS] == 0)
        opti.subject_to(tau[TAU_ROOT] == 0)  # the root is unactuated: its rows go to the residual
        if st.obj_dyn is not None:
            wrench = st.obj_dyn.wrench_W[t]
            cost = cost + s.w_object_torque * ca.sumsqr(
                (wrench[WRENCH_TORQUE] - obj_torque) / st.obj_weight_N
            )
            cost = cost + s.w_object * ca.sumsqr(
                (wrench[WRENCH_FORCE] - obj_force) / st.obj_weight_N
            )
    opti.minimize(cost)
    opti.solver(
        "ipopt", {"print_time": False}, {"print_level": 0, "sb": "yes", "max_iter": max_iter}
    )
    try:
        solved = opti.solve()
    except RuntimeError:  # not converged: Opti raises, its debug view has the last iterate
        solved = opti.debug
    status = solved.stats()["return_status"]
    out = {
        g: np.stack([np.asarray(solved.value(f)).reshape(3, -1).T for f in frames])
        for g, frames in forces.items()
    }
    tau = np.stack([np.asarray(solved.value(x)).ravel() for x in taus])
    return ReferenceSolution(out, tau, time.perf_counter() - start, status)
