"""The contact force law: each physical property a test, plus CasADi-level checks."""

from __future__ import annotations

import dataclasses

import casadi as ca
import numpy as np
import pytest

from forcelabel.contact_law import (
    ContactLawConfig,
    contact_force_function,
    evaluate,
    object_friction_source,
)

CFG = ContactLawConfig()
UP = np.array([0.0, 0.0, 1.0])
COEFF = np.array([2.0e4, 300.0, 500.0, 0.6])  # κ N/m, δ N·s/m, ρ N/m, μ


def force(
    d=0.0, v=(0.0, 0.0, 0.0), s=(0.0, 0.0, 0.0), coeff=COEFF, n=UP, tangential=(0.0, 0.0), cfg=CFG
):
    n = np.asarray(n, float) / np.linalg.norm(n)
    t1 = np.cross(n, [1.0, 0.0, 0.0] if abs(n[0]) < 0.9 else [0.0, 1.0, 0.0])
    t1 /= np.linalg.norm(t1)
    t2 = np.cross(n, t1)
    p_rel = d * n + tangential[0] * t1 + tangential[1] * t2
    return evaluate(
        cfg, np.asarray(coeff, float), p_rel, n, np.asarray(v, float), np.asarray(s, float)
    )


def reference_interphys(cfg, coeff, p_rel, n, v_rel, s, gated=False):
    """An independent numpy transcription of the module docstring's equations (one point)."""
    h = lambda x: 1.0 / (1.0 + np.exp(-x))  # noqa: E731
    nrm = lambda x: np.sqrt(np.dot(x, x) + cfg.eps**2)  # noqa: E731
    kappa, delta, rho, mu = coeff
    d = p_rel @ n
    k = -kappa * (d - cfg.d0_m) - delta * (v_rel @ n)
    v_par = v_rel - (v_rel @ n) * n
    s_par = s - (s @ n) * n
    p_par = p_rel - d * n
    gate = h(-cfg.alpha_per_m * (d - cfg.d0_m)) * h(cfg.beta_per_m * (d + cfg.d1_m))
    stick = h(-cfg.gamma_s_per_m * (nrm(v_rel) - cfg.v0_mps))
    f_s = (
        stick
        * rho
        * abs(nrm(p_par) - cfg.d0_m)
        * s_par
        / np.sqrt(s_par @ s_par + cfg.eps_source**2)
    )
    slide = 1.0 - stick if gated else 1.0
    f_k = -slide * mu * nrm(np.array([k])) * v_par / nrm(v_par)
    return gate * (k * n + f_s + f_k)


@pytest.mark.parametrize("group", ["scene", "hand", "object_scene"])  # default: hand gated
@pytest.mark.parametrize("speed", [0.3, 0.02])  # sliding, and sticking (static friction on)
def test_matches_an_independent_transcription(speed, group):
    rng = np.random.default_rng(0)
    for _ in range(50):
        n = rng.normal(size=3)
        n /= np.linalg.norm(n)
        args = (
            COEFF * rng.uniform(0.5, 2, 4),
            n * rng.uniform(-0.01, 0.012) + rng.normal(0, 0.002, 3),
            n,
            rng.normal(0, speed, 3),
            rng.normal(0, 0.1, 3),
        )
        ours, _ = evaluate(CFG, *args, group=group)
        expected = reference_interphys(CFG, *args, gated=group == "hand")
        np.testing.assert_allclose(ours, expected, rtol=1e-12, atol=1e-9)


def test_zero_far_away_and_under_deep_penetration():
    """10 cm away or 10 cm deep, the gates leave < 1e-6 of the contact-scale force κ d0."""
    scale = COEFF[0] * CFG.d0_m
    for d in (0.1, -0.1, 1.0):
        f, _ = force(d, v=(0.3, 0.0, -0.2), s=(1.0, 2.0, 0.0))
        assert np.linalg.norm(f) < 1e-6 * scale


def test_normal_force_grows_with_penetration():
    depths = np.linspace(CFG.d0_m, -CFG.d1_m / 2, 40)  # from the buffer edge to half the gate
    normal = np.array([force(d)[1] for d in depths])
    assert np.all(np.diff(normal) > 0)
    assert normal[-1] > 0.5 * COEFF[0] * (CFG.d0_m + CFG.d1_m / 2)


def test_damping_opposes_approach():
    rest = force(0.0)[1]
    approaching = force(0.0, v=(0.0, 0.0, -0.1))[1]
    separating = force(0.0, v=(0.0, 0.0, 0.1))[1]
    assert approaching - rest == pytest.approx(rest - separating, rel=1e-9)
    assert approaching - rest == pytest.approx(
        COEFF[1] * 0.1 * force(0.0)[1] / (COEFF[0] * CFG.d0_m), rel=1e-9
    )


@pytest.mark.parametrize("normal", [UP, (0.3, -0.5, 0.8), (1.0, 0.0, 0.0)])
def test_kinetic_friction_opposes_sliding_with_mu_times_normal_force(normal):
    """Sliding at 1 m/s ≫ v0: static friction is gone (factor e^-95); kinetic friction is
    −μ |f⊥| along the sliding direction, up to the ε regularisation (1e-4 relative)."""
    n = np.asarray(normal) / np.linalg.norm(normal)
    slide = np.cross(n, [0.0, 0.0, 1.0] if abs(n[2]) < 0.9 else [1.0, 0.0, 0.0])
    slide /= np.linalg.norm(slide)
    f, f_n = force(0.0, v=slide * 1.0, s=slide * 5.0, n=n)
    tangential = f - (f @ n) * n
    assert np.linalg.norm(tangential) == pytest.approx(COEFF[3] * abs(f_n), rel=1e-4)
    assert tangential @ slide / np.linalg.norm(tangential) == pytest.approx(-1.0, abs=1e-9)


def test_kinetic_friction_is_off_while_the_point_sticks():
    """Creeping at 1 mm/s (capture noise, ≪ v0): the kinetic term is gated by 1 − h_s
    (at 1 mm/s, 1 − h_s = 1 − h(100 · 0.049) = 7.4e-3), so μ adds < 1 % of μ |f⊥|, while
    the paper's ungated form gives the full μ |f⊥| along the noise direction."""
    creep = np.array([1e-3, 0.0, 0.0])
    no_static = np.array([COEFF[0], COEFF[1], 0.0, 1.0])
    args = (no_static, np.zeros(3), UP, creep, np.zeros(3))
    f, f_n = evaluate(CFG, *args, group="hand")
    assert np.linalg.norm(f[:2]) < 0.01 * abs(f_n)
    g, g_n = evaluate(CFG, *args, group="object_scene")  # the paper's form (kinetic_gate="hand")
    assert np.linalg.norm(g[:2]) == pytest.approx(abs(g_n), rel=1e-2)
    h, _ = evaluate(dataclasses.replace(CFG, kinetic_gate="all"), *args, group="scene")
    np.testing.assert_allclose(h, f, rtol=1e-12)


def test_static_friction_follows_tangential_source_and_fades_above_sliding_speed():
    s = np.array([3.0, -4.0, 7.0])  # its normal part (7) must be dropped
    gate = force(0.0)[1] / (COEFF[0] * CFG.d0_m)
    f_still, _ = force(0.0, s=s, coeff=[COEFF[0], COEFF[1], COEFF[2], 0.0])
    tangential = f_still[:2]
    stick = 1.0 / (1.0 + np.exp(-CFG.gamma_s_per_m * (CFG.v0_mps - CFG.eps)))  # ‖0‖_ε = ε
    expected = gate * stick * COEFF[2] * abs(CFG.eps - CFG.d0_m)  # ‖p̃∥‖_ε = ε on the normal
    assert np.linalg.norm(tangential) == pytest.approx(expected, rel=1e-3)
    np.testing.assert_allclose(tangential / np.linalg.norm(tangential), [0.6, -0.8], atol=1e-6)
    f_slide, _ = force(0.0, v=(0.0, 0.0, 0.2), s=s, coeff=[COEFF[0], COEFF[1], COEFF[2], 0.0])
    assert np.linalg.norm(f_slide[:2]) < 0.01 * np.linalg.norm(tangential)


def test_object_friction_source_is_minus_acceleration_without_gravity():
    g = np.array([0.0, 0.0, -9.81])
    np.testing.assert_allclose(
        object_friction_source(np.array([1.0, 0.0, -9.81]), g), [-1.0, 0.0, 0.0]
    )


@pytest.mark.parametrize("coeff", [COEFF, np.zeros(4)])
def test_no_nan_or_inf_at_singular_inputs(coeff):
    zeros = np.zeros(3)
    for d in (0.0, CFG.d0_m):
        f, f_n = evaluate(CFG, coeff, d * UP, UP, zeros, zeros)
        assert np.all(np.isfinite(f)) and np.isfinite(f_n)
    jac = _jacobian_function()
    assert np.all(np.isfinite(np.asarray(jac(np.concatenate([coeff, zeros, UP, zeros, zeros])))))


SIZES = np.cumsum([0, 4, 3, 3, 3, 3])


def _split(x):
    return [x[SIZES[k] : SIZES[k + 1]] for k in range(5)]


def _jacobian_function():
    """d force / d (all 16 inputs stacked), from CasADi's own differentiation."""
    x = ca.SX.sym("x", int(SIZES[-1]))
    f = contact_force_function(CFG)(*_split(x))[0]
    return ca.Function("dforce", [x], [ca.jacobian(f, x)])


def test_casadi_gradient_matches_finite_differences():
    """Central differences with step 1e-7 (relative): error ~1e-7, asserted at 1e-5."""
    fn = contact_force_function(CFG)
    jac_fn = _jacobian_function()
    rng = np.random.default_rng(3)
    for _ in range(10):
        n = rng.normal(size=3)
        n /= np.linalg.norm(n)
        args = [
            COEFF * rng.uniform(0.5, 2, 4),
            n * rng.uniform(-0.01, 0.015) + rng.normal(0, 0.003, 3),
            n,
            rng.normal(0, 0.1, 3),
            rng.normal(0, 2, 3),
        ]
        flat = np.concatenate(args)
        analytic = np.asarray(jac_fn(flat))
        numeric = np.zeros_like(analytic)
        for i in range(flat.size):
            step = 1e-7 * max(1.0, abs(flat[i]))
            up, down = flat.copy(), flat.copy()
            up[i] += step
            down[i] -= step
            diff = np.asarray(fn(*_split(up))[0]) - np.asarray(fn(*_split(down))[0])
            numeric[:, i] = diff.ravel() / (2 * step)
        scale = np.abs(analytic).max()
        np.testing.assert_allclose(analytic, numeric, atol=1e-5 * scale)


def test_serialisation_round_trip_is_exact():
    fn = contact_force_function(CFG)
    again = ca.Function.deserialize(fn.serialize())
    args = [
        COEFF,
        np.array([0.001, 0.002, 0.004]),
        UP,
        np.array([0.1, -0.2, 0.05]),
        np.array([1.0, 2.0, 3.0]),
    ]
    for a, b in zip(fn(*args), again(*args)):
        np.testing.assert_array_equal(np.asarray(a), np.asarray(b))


def test_batched_evaluation_keeps_leading_shape():
    rng = np.random.default_rng(5)
    S = (7, 4)
    n = rng.normal(size=(*S, 3))
    n /= np.linalg.norm(n, axis=-1, keepdims=True)
    args = (
        np.broadcast_to(COEFF, (*S, 4)),
        rng.normal(0, 0.01, (*S, 3)),
        n,
        rng.normal(0, 0.1, (*S, 3)),
        rng.normal(0, 1, (*S, 3)),
    )
    f, f_n = evaluate(CFG, *args)
    assert f.shape == (*S, 3) and f_n.shape == S
    f_one, _ = evaluate(CFG, *(a[2, 3] for a in args))
    np.testing.assert_allclose(f[2, 3], f_one, rtol=1e-14)


def test_physpt_law_uses_a_fixed_upward_normal_and_independent_springs():
    cfg = ContactLawConfig(model="physpt")
    tilted = np.array([0.6, 0.0, 0.8])
    f_tilted, _ = force(0.0, n=tilted, cfg=cfg)
    f_up, f_n = force(0.0, cfg=cfg)
    np.testing.assert_allclose(f_tilted, f_up, atol=1e-12)  # the surface normal is ignored
    np.testing.assert_allclose(f_up[:2], 0.0, atol=1e-12)
    f_slide, _ = force(0.0, v=(0.5, 0.0, 0.0), cfg=cfg)
    gate = f_n / (COEFF[0] * CFG.d0_m)
    assert f_slide[0] == pytest.approx(-COEFF[3] * 0.5 * gate, rel=1e-12)  # damper, not μ|f⊥|
    assert f_slide[2] == pytest.approx(f_up[2], rel=1e-12)  # no coupling to the normal force


def test_config_round_trip_and_unknown_keys():
    cfg = ContactLawConfig(d0_m=0.02)
    assert ContactLawConfig.from_dict(cfg.to_dict()) == cfg
    with pytest.raises(ValueError, match="unknown"):
        ContactLawConfig.from_dict({"d0": 0.01})
    with pytest.raises(ValueError):
        ContactLawConfig(alpha_per_m=-1.0)
    with pytest.raises(ValueError):
        ContactLawConfig(model="brubaker")


def test_far_from_the_surface_the_law_and_its_derivatives_are_finite_zeros():
    """2 m above the ground (α (d − d0) ≈ 1000: e^{1000} overflows): no force, and every
    derivative is 0, not NaN (the solver's gradients and sensitivities see them)."""
    law = contact_force_function(ContactLawConfig(), "scene")
    args = [ca.DM([2e4, 2e2, 1e3, 0.5]), ca.DM([0.1, 0.0, 2.0]), ca.DM([0, 0, 1.0]),
            ca.DM([0.1, 0.0, -0.2]), ca.DM([0.5, 0.0, 9.8])]  # fmt: skip
    force = np.asarray(law(*args)[0])
    assert np.all(np.isfinite(force)) and np.abs(force).max() < 1e-300
    jac = law.jacobian()
    for block in jac(*args, *law(*args)):
        assert np.all(np.isfinite(np.asarray(block)))


@pytest.mark.parametrize("model", ["interphys", "physpt"])
def test_distance_gate_is_an_output_of_the_law_and_sets_its_reach(model):
    """The law's Function gives its distance gate ``h(−α (d − d0))`` (d = p̃ᵀn, or the height
    for PhysPT), a factor of the whole gate; a solve's points where it stays below 1e-6 (d
    beyond d0 + ln(1e6 − 1)/α ≈ 3.26 cm) are out of reach."""
    from scipy.special import expit

    from forcelabel.contact_law import linear_form_function
    from forcelabel.layout import GEO_P_REL, JOINT_DOFS, TAU_WIDTH
    from forcelabel.solve.problem import OUT_OF_REACH_GATE, ProblemData

    cfg = ContactLawConfig(model=model)
    tilted = np.array([0.0, 0.6, 0.8])
    normal = UP if model == "physpt" else tilted
    heights = np.array([-0.1, -0.01, 0.0, cfg.d0_m, 0.02, 0.0326, 0.0327, 0.05, 2.0])
    along = np.array([0.01, 0.016, -0.012]) * (model == "interphys")  # ⟂ the tilted normal
    p_rel = heights[:, None] * normal + along
    n = len(heights)
    rows = [p_rel.T, np.tile(normal[:, None], n), np.tile([[0.1], [0.0], [-0.2]], n),
            np.tile([[0.5], [0.0], [9.8]], n)]  # fmt: skip
    outputs = linear_form_function(cfg, "scene").map(n)(*rows)
    distance_gate = np.asarray(outputs[4]).ravel()
    d = p_rel @ normal if model == "interphys" else p_rel[:, 2]
    expected = expit(-cfg.alpha_per_m * (d - cfg.d0_m))
    np.testing.assert_allclose(distance_gate, expected, rtol=1e-12, atol=1e-16)
    gate = np.asarray(outputs[2]).ravel()
    assert np.all(gate <= distance_gate)
    reach = cfg.d0_m + np.log((1 - OUT_OF_REACH_GATE) / OUT_OF_REACH_GATE) / cfg.alpha_per_m
    assert np.array_equal(distance_gate < OUT_OF_REACH_GATE, heights > reach)
    far = heights > reach
    # a solve's points: every frame beyond reach, or not
    T = 3
    geometry = np.repeat(np.concatenate([r.T for r in rows], axis=1)[None], T, axis=0)
    geometry[1, 0, GEO_P_REL] = 0.5 * normal  # point 0 (10 cm deep) rises out of reach in frame 1
    geometry[1, -1, GEO_P_REL] = 0.0  # the last point (2 m up) touches down in frame 1
    data = ProblemData(
        geometry, np.zeros((T, n, 3)), np.zeros((T, n, 3, JOINT_DOFS)),
        np.zeros((T, TAU_WIDTH)), np.zeros((T, 6)), np.zeros((T, 0, 3)), 700.0, 1.0,
        num_scene=n, num_hand=0, has_object=False,
    )  # fmt: skip
    assert np.array_equal(data.out_of_reach(0, T, cfg), far & (np.arange(n) != n - 1))
    assert np.array_equal(data.out_of_reach(2, T, cfg), far)


@pytest.mark.parametrize("count", [1, 7, 16])
def test_mapping_over_points_in_fixed_chunks_gives_a_map_s_outputs(monkeypatch, count):
    """``map_points`` (chunks of ``MAP_COLUMNS`` points, the last padded) returns exactly what
    one map over all points does, matrix outputs (the (3, 4) gated basis per point) included;
    here with chunks of 7: one short chunk, one full, and two full plus a padded one."""
    import forcelabel.contact_law as law_module

    monkeypatch.setattr(law_module, "MAP_COLUMNS", 7)
    law = ContactLawConfig()
    rng = np.random.default_rng(count)
    geometry = [rng.normal(size=(3, count)) for _ in range(4)]
    coeff = np.abs(rng.normal(size=(4, count)))
    for function, columns in (
        (law_module.linear_form_function(law, "hand"), geometry),
        (law_module.contact_force_function(law, "scene"), [coeff, *geometry]),
    ):
        expected = [np.asarray(out) for out in function.map(count)(*columns)]
        got = law_module.map_points(function, *columns)
        for e, g in zip(expected, got, strict=True):
            assert e.shape == g.shape
            np.testing.assert_array_equal(g, e)
