"""The continuous contact force law, written once (paper §3.2).

The law's formulas are one definition (:func:`law_force`, :func:`law_linear_form`) over a
small array namespace: :class:`CasadiOps` instantiates it for the solver's CasADi
``Function``s (:func:`contact_force_function`, :func:`linear_form_function`, and
:func:`evaluate` through them), :class:`forcelabel.torch_dyn.law.TorchOps` for a batched,
differentiable PyTorch evaluation (this module never imports torch).

For a candidate point ``p`` on the body and its nearest surface point ``x`` (normal ``n``, out
of the solid), with ``p̃ = p − x``, signed distance ``d = p̃ᵀn``, ``p̃∥ = p̃ − d n`` and the
relative velocity ``ṗ̃ = ṗ − ẋ`` (``ẋ`` the surface's material-point velocity), the force **on
the body that carries p** (the human for the human–scene and hand–object points; the object for
the object–scene points, fixed on the object), world axes, N, is

    λ = h(−α (d − d0)) · h(β (d + d1)) · (f⊥ + f_s + f_k)
    f⊥  = k n,                k = −κ (d − d0) − δ ṗ̃ᵀn
    f_s = h_s · ρ · |‖p̃∥‖ − d0| · d∥,       d∥ = s∥ / ‖s∥‖
    f_k = −(1 − h_s) · μ ‖f⊥‖ · ṗ̃∥ / ‖ṗ̃∥‖,       h_s = h(−γ (‖ṗ̃‖ − v0))

with ``h`` the logistic sigmoid and ``s`` the friction-direction source: the contact point's
acceleration ``p̈`` for the static scene, ``−(a − g)`` of the object for a moving object (the
paper's two cases, formed in :mod:`forcelabel.contact_geometry`, the object's with
:func:`object_friction_source`). Every norm that divides is regularised,
``‖v‖ → sqrt(‖v‖² + ε²)``, so zero velocity, zero acceleration or a point exactly on the
surface give finite values; the friction source's ε is larger (see
:class:`ContactLawConfig`), so a direction is only taken from an acceleration above noise.

Three deliberate differences from the paper's text. First, kinetic friction acts only while the
point slides: the factor ``1 − h_s`` (the complement of the static-friction fade) is ours. The
paper applies ``f_k`` at every speed, but below ``v0`` its direction ``ṗ̃∥/‖ṗ̃∥‖`` is the
direction of the capture noise at full magnitude ``μ ‖f⊥‖``, which the solve then balances with
a squeeze between the hands. A planted foot's horizontal force and an object sliding slowly on
the floor need kinetic friction at any speed, so by default only the hand–object contacts are
gated (``kinetic_gate``; see docs/decisions.md#kinetic-friction-gate).

Second: it writes ``‖p̃‖`` in the first gate and
``‖p̃⊥‖`` in the spring. For a point outside the surface (d ≥ 0) and its exact nearest point,
``p̃ = d n``, so both equal ``d`` and nothing changes. Inside (d < 0) the unsigned forms would
close the contact at a penetration of ``d0`` and make the spring pull the point further in; the
signed ``d`` makes the normal force grow with penetration until the deep-penetration gate
``h(β (d + d1))`` shuts it, which is what the paper's prose describes.

Third: the static friction of the human–scene points takes its direction from the body's
``a_com − g`` (:func:`body_friction_source`, the force its contacts must give it per kg: the
human's counterpart of the object's ``−(a − g)``), not from the point's own acceleration,
whose tangential part at a planted foot is capture noise (``scene_friction_source``; the
paper's form is kept as ``"point_acceleration"``).

The PhysPT law (``model = "physpt"``, for the paper's ablation "Ours w PT"): a ground plane
with a fixed upward normal ``e_z`` and two independent damped springs — normal
``(−κ (z − d0) − δ ż) e_z`` and tangential ``−ρ p̃∥ − μ ṗ∥`` (anchored at the nearest plane
point, so on a plane only its damper acts) — under the same two gates, with no friction law.

Coefficients per point per frame: ``(κ, δ, ρ, μ)`` — N/m, N·s/m, N/m, and μ dimensionless
(InterPhys) or N·s/m (PhysPT). Hyper-parameters live in :class:`ContactLawConfig`, which is
written into every output; it is defined with the rest of the run configuration in
:mod:`forcelabel.config` (as are the vocabularies :data:`COEFFICIENTS`, :data:`CONTACT_GROUPS`,
...) and re-exported here, so this module imports the configuration and not the reverse.
"""

from __future__ import annotations

from functools import lru_cache

import casadi as ca
import numpy as np

from forcelabel.config import (  # noqa: F401 (re-exported: the law's vocabulary and config)
    COEFFICIENTS,
    CONTACT_GROUPS,
    CONTACT_MODELS,
    KINETIC_GATES,
    SCENE_FRICTION_SOURCES,
    ContactLawConfig,
)

INPUT_NAMES = ("coeff", "p_rel_m", "normal", "v_rel_mps", "friction_source")
"""Inputs of the law, one column per point: (4,), (3,), (3,), (3,), (3,)."""
OUTPUT_NAMES = ("force_N", "normal_force_N")
"""Outputs: the force on the body that carries the point (the human; the object for
object–scene points) (3,) world N, and its signed normal component (1,) N."""


class CasadiOps:
    """The array namespace of the law's one definition, instantiated for CasADi: one point,
    vectors are (3, 1) ``SX`` columns, scalars (1, 1) ``SX``.

    The law (:func:`law_force`, :func:`law_linear_form`) uses only these operations and
    ordinary arithmetic (``+ − ×``, scalar × vector, scalar / scalar, vector / scalar), so any
    namespace with the same methods evaluates the same formulas: this one builds the
    ``ca.Function``s below, :class:`forcelabel.torch_dyn.law.TorchOps` evaluates it
    batched and differentiably in PyTorch (without this module importing torch).

    Methods: ``tanh``, ``sqrt``, ``fabs`` (element-wise); ``dot(a, b)`` (scalar ``aᵀb`` of
    two vectors of equal length); ``item(v, i)`` (the scalar ``v_i``); ``vector(*scalars)``
    (a column of scalars); ``columns(*vectors)`` (a matrix, one column per vector);
    ``matvec(matrix, vector)`` (the product); ``zero(like)`` (the scalar 0, shaped like the
    scalar ``like``).
    """

    tanh = staticmethod(ca.tanh)
    sqrt = staticmethod(ca.sqrt)
    fabs = staticmethod(ca.fabs)
    dot = staticmethod(ca.dot)

    @staticmethod
    def item(v, i: int):
        return v[i]

    @staticmethod
    def vector(*scalars):
        return ca.vertcat(*scalars)

    @staticmethod
    def columns(*vectors):
        return ca.horzcat(*vectors)

    @staticmethod
    def matvec(matrix, vector):
        return ca.mtimes(matrix, vector)

    @staticmethod
    def zero(like):
        del like
        return ca.SX(0.0)


CASADI = CasadiOps()


def _sigmoid(ops, x):
    """The logistic ``1 / (1 + e^{−x})``, written with ``tanh`` so that neither it nor its
    derivative overflows far from the surface (``e^{−x}`` is inf past x ≈ −709: a point 1.4 m
    away at α = 500/m, and inf/inf in the derivative is NaN)."""
    return 0.5 * (1.0 + ops.tanh(0.5 * x))


def _norm(ops, v, eps: float):
    """The regularised norm ``sqrt(‖v‖² + ε²)`` (units of ``v``)."""
    return ops.sqrt(ops.dot(v, v) + eps**2)


def _gate_distance(ops, cfg: ContactLawConfig, p_rel, n):
    """The distance the law's gates see, m: ``d = p̃ᵀn`` (InterPhys), the height ``p̃_z`` above
    the ground plane (PhysPT, whose normal is ``e_z``)."""
    return ops.item(p_rel, 2) if cfg.model == "physpt" else ops.dot(p_rel, n)


def _gates(ops, cfg: ContactLawConfig, d):
    """``(gate, distance_gate)`` at gate distance ``d`` m: the distance gate
    ``h(−α (d − d0))`` (0 far above the surface), and the law's gate, that times the
    deep-penetration gate ``h(β (d + d1))``."""
    distance_gate = _sigmoid(ops, -cfg.alpha_per_m * (d - cfg.d0_m))
    return distance_gate * _sigmoid(ops, cfg.beta_per_m * (d + cfg.d1_m)), distance_gate


def distance_gate(cfg: ContactLawConfig, d_m) -> np.ndarray:
    """The law's distance gate ``h(−α (d − d0))`` (dimensionless) at gate distances ``d_m``
    (m, NumPy)."""
    return _gates(np, cfg, np.asarray(d_m, dtype=np.float64))[1]


def _interphys(ops, cfg: ContactLawConfig, gated: bool, p_rel, n, v_rel, s):
    """The InterPhys law's linear form at fixed geometry (see :func:`law_linear_form`)."""
    d = _gate_distance(ops, cfg, p_rel, n)
    p_par = p_rel - d * n
    v_n = ops.dot(v_rel, n)
    v_par = v_rel - v_n * n
    s_par = s - ops.dot(s, n) * n
    gate, distance_gate = _gates(ops, cfg, d)
    stick = _sigmoid(ops, -cfg.gamma_s_per_m * (_norm(ops, v_rel, cfg.eps) - cfg.v0_mps))
    direction = s_par / _norm(ops, s_par, cfg.eps_source)
    slide = (1.0 - stick) if gated else 1.0
    basis = ops.columns(
        (cfg.d0_m - d) * n,  # κ: the spring, f⊥ = k n with k = −κ (d − d0) − δ ṗ̃ᵀn
        -v_n * n,  # δ: the damper
        stick * ops.fabs(_norm(ops, p_par, cfg.eps) - cfg.d0_m) * direction,  # ρ: static
        -slide * v_par / _norm(ops, v_par, cfg.eps),  # μ ‖k‖: kinetic, −μ ‖f⊥‖ ṗ̃∥/‖ṗ̃∥‖
    )
    return gate, basis, ops.vector(cfg.d0_m - d, -v_n), stick, distance_gate


def _physpt(ops, cfg: ContactLawConfig, gated: bool, p_rel, n, v_rel, s):
    """The PhysPT law's linear form at fixed geometry (see :func:`law_linear_form`)."""
    z = _gate_distance(ops, cfg, p_rel, n)
    del n, s, gated  # fixed upward normal; no friction law
    zero = ops.zero(z)
    e_z = ops.vector(zero, zero, zero + 1.0)
    gate, distance_gate = _gates(ops, cfg, z)
    p_par = ops.vector(ops.item(p_rel, 0), ops.item(p_rel, 1), zero)
    v_par = ops.vector(ops.item(v_rel, 0), ops.item(v_rel, 1), zero)
    v_z = ops.item(v_rel, 2)
    basis = ops.columns((cfg.d0_m - z) * e_z, -v_z * e_z, -p_par, -v_par)
    return gate, basis, ops.vector(cfg.d0_m - z, -v_z), zero, distance_gate


def law_linear_form(ops, cfg: ContactLawConfig, group: str, p_rel, n, v_rel, s):
    """The law at fixed geometry, where it is linear: ``(gate, basis, spring_row, stick,
    distance_gate)``, written once over the array namespace ``ops`` (:class:`CasadiOps`, or
    :class:`forcelabel.torch_dyn.law.TorchOps`).

    The inputs are one point's (or, for a batched namespace, a batch of points') ``p̃ = p − x``
    m, outward normal ``n``, ``ṗ̃ = ṗ − ẋ`` m/s and friction source ``s`` (see the module
    docstring), world axes. The force on the point's body (the human; the object for
    object–scene points) is ``λ = gate · basis · (κ, δ, ρ, m)`` N
    with ``m = μ ‖k‖`` for InterPhys (kinetic friction grows with the normal force,
    :func:`kinetic_scales_with_normal`) or ``m = μ`` (PhysPT), and the normal scalar is
    ``k = spring_row · (κ, δ)`` N; ``basis`` is (3, 4): N per unit of ``(κ, δ, ρ, m)``;
    ``spring_row`` (2,): m and m/s; ``gate`` is dimensionless in (0, 1); ``stick`` is the
    static-friction fade ``h_s`` (1 at rest, 0 sliding; 0 for PhysPT, whose tangential
    damper acts at any speed); ``distance_gate`` is the gate's distance factor
    ``h(−α (d − d0))``: below 1e-6 for a point beyond the law's reach (about 3.3 cm above the
    surface at the defaults), which makes no force whatever its coefficients. The law itself
    (:func:`law_force`, :func:`contact_force_function`) and its reachable set
    (:func:`linear_form_function`, the convex force stage of :mod:`forcelabel.solve`) are both
    this one definition.
    """
    law = _interphys if cfg.model == "interphys" else _physpt
    return law(ops, cfg, cfg.gates_kinetic(group), p_rel, n, v_rel, s)


def law_force(ops, cfg: ContactLawConfig, group: str, coeff, p_rel, n, v_rel, s):
    """The law's force, written once over the array namespace ``ops``: ``(force, normal)``.

    ``coeff`` holds ``(κ, δ, ρ, μ)`` (:data:`COEFFICIENTS`; N/m, N·s/m, N/m, 1 or N·s/m), the
    geometry is as for :func:`law_linear_form`. ``force`` is the force on the point's body
    (the human; the object for object–scene points), world axes, N; ``normal`` its signed
    normal component ``gate · k``, N.
    """
    gate, basis, spring_row, _, _ = law_linear_form(ops, cfg, group, p_rel, n, v_rel, s)
    kappa, delta, rho, mu = (ops.item(coeff, i) for i in range(4))
    k = ops.dot(spring_row, ops.vector(kappa, delta))
    kinetic = mu * _norm(ops, k, cfg.eps) if kinetic_scales_with_normal(cfg) else mu
    return gate * ops.matvec(basis, ops.vector(kappa, delta, rho, kinetic)), gate * k


def _linear_form(cfg: ContactLawConfig, group: str, p_rel, n, v_rel, s):
    """:func:`law_linear_form` in CasADi (one point, ``SX``)."""
    return law_linear_form(CASADI, cfg, group, p_rel, n, v_rel, s)


def _symbols():
    return (
        ca.SX.sym("p_rel_m", 3),
        ca.SX.sym("normal", 3),
        ca.SX.sym("v_rel_mps", 3),
        ca.SX.sym("friction_source", 3),
    )


@lru_cache(maxsize=16)
def contact_force_function(
    cfg: ContactLawConfig = ContactLawConfig(), group: str = "scene"
) -> ca.Function:
    """The law (:func:`law_force`) as a named CasADi ``Function`` of one point (see
    :data:`INPUT_NAMES`) of contact ``group`` (:data:`CONTACT_GROUPS`).

    Use it symbolically inside a solver, or numerically with ``.map(N)`` on arrays with one
    point per column (:func:`evaluate` does that).
    """
    coeff = ca.SX.sym("coeff", 4)
    geometry = _symbols()
    force, normal_force = law_force(CASADI, cfg, group, coeff, *geometry)
    return ca.Function(
        "contact_force",
        [coeff, *geometry],
        [force, normal_force],
        list(INPUT_NAMES),
        list(OUTPUT_NAMES),
    )


@lru_cache(maxsize=16)
def linear_form_function(
    cfg: ContactLawConfig = ContactLawConfig(), group: str = "scene"
) -> ca.Function:
    """The law's linear form at fixed geometry (:func:`law_linear_form`) as a CasADi
    ``Function`` of one point's geometry (:data:`INPUT_NAMES` without ``coeff``) →
    ``gated_basis`` (3, 4): the force on the point's body per unit of ``(κ, δ, ρ, m)``, N per (N/m,
    N·s/m, N/m, N or 1), and ``spring_row`` (2,): the normal scalar ``k`` per unit of
    ``(κ, δ)``, m and m/s, ``gate`` (1,), ``stick`` (1,) and ``distance_gate`` (1,) (see
    :func:`law_linear_form`). ``m`` is ``μ ‖k‖`` for InterPhys
    (:func:`kinetic_scales_with_normal`), μ for PhysPT. Exact: ``contact_force_function`` is
    ``gated_basis · (κ, δ, ρ, m)``.
    """
    geometry = _symbols()
    gate, basis, spring_row, stick, distance_gate = _linear_form(cfg, group, *geometry)
    return ca.Function(
        "contact_linear_form",
        list(geometry),
        [gate * basis, spring_row, gate, stick, distance_gate],
        list(INPUT_NAMES[1:]),
        ["gated_basis", "spring_row", "gate", "stick", "distance_gate"],
    )


def kinetic_scales_with_normal(cfg: ContactLawConfig) -> bool:
    """Whether the law's kinetic friction is ``μ ‖k‖`` (InterPhys) rather than ``μ`` (PhysPT)."""
    return cfg.model == "interphys"


MAP_COLUMNS = 1024
"""Points per call of a law ``Function`` mapped over points (:func:`map_points`): one map of
this width is built once per process and reused for any number of points (the last call
padded), where a map of each sequence's own width cost 5 ms to build, per group and call."""


@lru_cache(maxsize=32)
def _mapped(function: ca.Function, width: int) -> ca.Function:
    return function.map(width)


def map_points(function: ca.Function, *columns: np.ndarray) -> list[np.ndarray]:
    """``function`` of one point (column-vector inputs) evaluated on each of the N columns of
    ``columns`` (each (rows, N)), through :data:`MAP_COLUMNS`-wide maps: its outputs as a
    map gives them, (rows, N × the output's columns per point), in the points' order."""
    count = columns[0].shape[1]
    width = min(MAP_COLUMNS, max(count, 1))
    mapped, pieces = _mapped(function, width), []
    for start in range(0, count, width):
        chunk = [c[:, start : start + width] for c in columns]
        short = width - chunk[0].shape[1]
        if short:  # pad with copies of the last point (their results dropped)
            chunk = [np.concatenate([c, np.repeat(c[:, -1:], short, 1)], 1) for c in chunk]
        outputs = mapped(*chunk)
        pieces.append([
            np.asarray(o)[:, : (width - short) * function.size2_out(i)]
            for i, o in enumerate(outputs)
        ])  # fmt: skip
    if not pieces:
        return [np.zeros((function.size1_out(i), 0)) for i in range(function.n_out())]
    return [np.concatenate(parts, axis=1) for parts in zip(*pieces)]


def evaluate(
    cfg: ContactLawConfig,
    coeff: np.ndarray,
    p_rel_m: np.ndarray,
    normal: np.ndarray,
    v_rel_mps: np.ndarray,
    friction_source: np.ndarray,
    group: str = "scene",
) -> tuple[np.ndarray, np.ndarray]:
    """Numeric forces for points of any leading shape ``S`` (e.g. (T, C)) of one contact
    ``group`` (:data:`CONTACT_GROUPS`).

    Parameters
    ----------
    coeff : (*S, 4) ``(κ, δ, ρ, μ)``.
    p_rel_m : (*S, 3) m, ``p − x``, world.
    normal : (*S, 3) outward unit normal at ``x``, world.
    v_rel_mps : (*S, 3) m/s, ``ṗ − ẋ``, world.
    friction_source : (*S, 3) the static-friction direction source ``s`` (see module doc).

    Returns
    -------
    force_N : (*S, 3) N, force on the point's body (the human; the object for object–scene
        points), world.
    normal_force_N : (*S,) N, its signed normal component (gate · k).
    """
    shape = np.shape(coeff)[:-1]
    count = int(np.prod(shape)) if shape else 1
    columns = [
        np.asarray(a, dtype=float).reshape(count, -1).T
        for a in (coeff, p_rel_m, normal, v_rel_mps, friction_source)
    ]
    force, normal_force = map_points(contact_force_function(cfg, group), *columns)
    return force.T.reshape(*shape, 3), normal_force.reshape(shape)


def body_friction_source(root_force_N: np.ndarray, body_mass_kg: float) -> np.ndarray:
    """Static-friction source of the human–scene points under ``scene_friction_source =
    "required_force"``: ``a_com − g`` of the body (W, m/s²), the acceleration its contacts
    must give it.

    ``root_force_N`` (..., 3) is the root-force row of ``M q̈ + C + G`` (``m (a_com − g)``,
    world, N), ``body_mass_kg`` the body's mass.
    """
    return np.asarray(root_force_N, dtype=float) / float(body_mass_kg)


def object_friction_source(object_acc_W: np.ndarray, gravity_W: np.ndarray) -> np.ndarray:
    """Static-friction source for a moving object: ``−(a − g)`` of the object (W, m/s²).

    ``object_acc_W`` (..., 3) is the object's COM acceleration, ``gravity_W`` (3,).
    """
    return -(np.asarray(object_acc_W, dtype=float) - np.asarray(gravity_W, dtype=float))
