"""The contact law and its geometry in PyTorch (:mod:`forcelabel.torch_dyn`) against the
labeller's NumPy/CasADi code: the same law (one definition) to rounding, the same inputs
exactly on the ground plane and within the grid's stated error on meshes and voxel grids,
and the same forces on a labelled example."""

from __future__ import annotations

import dataclasses
from types import SimpleNamespace

import numpy as np
import pytest

torch = pytest.importorskip("torch")

from forcelabel import contact_geometry  # noqa: E402
from forcelabel.contact_law import (  # noqa: E402
    CONTACT_GROUPS,
    ContactLawConfig,
    evaluate,
    linear_form_function,
)
from forcelabel.geometry import GroundPlane, Scene, TriangleMesh, VoxelGrid  # noqa: E402
from forcelabel.geometry.moving import MovingRigidMesh  # noqa: E402
from forcelabel.torch_dyn import geometry as tg  # noqa: E402
from forcelabel.torch_dyn.contact import ContactForces, forces  # noqa: E402
from forcelabel.torch_dyn.law import contact_force, linear_form  # noqa: E402
from tests.helpers import box_mesh, yaw_rotations  # noqa: E402

COEFF = np.array([2.0e4, 300.0, 500.0, 0.6])  # κ N/m, δ N·s/m, ρ N/m, μ
H = 0.01  # m, the grids' spacing in these tests
HALF = 0.1  # m, half-size of the box (tests.helpers.box_mesh)


def _t(a, dtype=torch.float64):
    return torch.as_tensor(np.asarray(a), dtype=dtype)


def random_law_inputs(rng, shape, speed=0.1):
    """Coefficients, p̃ (within ±2 cm of the surface), unit normals, ṗ̃, s: (*shape, ·)."""
    n = rng.normal(size=(*shape, 3))
    n /= np.linalg.norm(n, axis=-1, keepdims=True)
    return (
        COEFF * rng.uniform(0.0, 2.0, (*shape, 4)),
        n * rng.uniform(-0.02, 0.02, (*shape, 1)) + rng.normal(0, 0.003, (*shape, 3)),
        n,
        rng.normal(0, speed, (*shape, 3)),
        rng.normal(0, 2.0, (*shape, 3)),
    )


# ---------------------------------------------------------------------------------------------
# the law
# ---------------------------------------------------------------------------------------------


@pytest.mark.parametrize("model", ["interphys", "physpt"])
@pytest.mark.parametrize("group", CONTACT_GROUPS)
def test_torch_law_equals_the_casadi_law(model, group):
    """Random inputs of shape (2, 3, 50), sliding and sticking speeds: force and normal
    force to 1e-12 of their scale (float64; the two only differ in summation order)."""
    cfg = ContactLawConfig(model=model)
    rng = np.random.default_rng(1)
    for speed in (0.3, 0.02):
        args = random_law_inputs(rng, (2, 3, 50), speed)
        f, f_n = evaluate(cfg, *args, group=group)
        tf, tf_n = contact_force(cfg, *map(_t, args), group=group)
        assert tf.shape == f.shape and tf_n.shape == f_n.shape and tf.dtype == torch.float64
        scale = np.abs(f).max()
        assert scale > 10.0  # N: contacts in reach
        np.testing.assert_allclose(tf.numpy(), f, rtol=0, atol=1e-12 * scale)
        np.testing.assert_allclose(tf_n.numpy(), f_n, rtol=0, atol=1e-12 * scale)
        # the linear form, against the CasADi Function built from the same definition
        flat = [a.reshape(-1, a.shape[-1]) for a in args[1:]]
        ref = linear_form_function(cfg, group).map(len(flat[0]))(*(a.T for a in flat))
        ours = linear_form(cfg, *map(_t, flat), group=group)
        basis = np.asarray(ref[0]).reshape(3, -1, 4).transpose(1, 0, 2)  # (N, 3, 4)
        np.testing.assert_allclose(ours[0].numpy(), basis, rtol=0, atol=1e-12 * scale)
        for mine, theirs in zip(ours[1:], ref[1:], strict=True):
            theirs = np.asarray(theirs).T.reshape(mine.shape)
            np.testing.assert_allclose(mine.numpy(), theirs, rtol=1e-12, atol=1e-15)


def test_torch_law_broadcasts_and_runs_in_float32():
    """One coefficient row for every point (broadcast), float32: within 1e-4 of float64."""
    cfg = ContactLawConfig()
    args = list(random_law_inputs(np.random.default_rng(2), (4, 6)))
    f64, _ = contact_force(cfg, _t(COEFF), *map(_t, args[1:]))
    f32, n32 = contact_force(
        cfg, _t(COEFF, torch.float32), *(_t(a, torch.float32) for a in args[1:])
    )
    assert f64.shape == (4, 6, 3) and f32.dtype == torch.float32 and n32.shape == (4, 6)
    scale = f64.abs().max()
    assert (f32.double() - f64).abs().max() < 1e-4 * scale


@pytest.mark.parametrize(("model", "group"), [("interphys", "scene"), ("interphys", "hand"),
                                              ("physpt", "scene")])  # fmt: skip
def test_gradcheck_of_the_law(model, group):
    """torch.autograd.gradcheck (central differences) of the force and the normal force in
    every input, coefficients in units of COEFF (so every column is of order 1)."""
    cfg = ContactLawConfig(model=model)
    rng = np.random.default_rng(3)
    args = random_law_inputs(rng, (6,), speed=0.1)
    inputs = [_t(args[0] / COEFF)] + [_t(a) for a in args[1:]]
    inputs = [a.requires_grad_() for a in inputs]
    scale = _t(COEFF)

    def law(c, p, n, v, s):
        return contact_force(cfg, c * scale, p, n, v, s, group)

    assert torch.autograd.gradcheck(law, inputs, eps=1e-7, atol=1e-4, rtol=1e-5)


def test_law_gradients_are_finite_far_away_and_at_rest():
    """2 m above the surface and at exactly zero velocity, offset and source: finite."""
    cfg = ContactLawConfig()
    p = _t([[0.1, 0.0, 2.0], [0.0, 0.0, 0.0]]).requires_grad_()
    v = torch.zeros(2, 3, dtype=torch.float64, requires_grad=True)
    s = torch.zeros(2, 3, dtype=torch.float64, requires_grad=True)
    c = _t(np.tile(COEFF, (2, 1))).requires_grad_()
    f, f_n = contact_force(cfg, c, p, _t([0, 0, 1.0]), v, s)
    (f.sum() + f_n.sum()).backward()
    for x in (f, f_n, p.grad, v.grad, s.grad, c.grad):
        assert torch.isfinite(x).all()
    assert f[0].abs().max() < 1e-300


# ---------------------------------------------------------------------------------------------
# geometry on the ground plane: exact
# ---------------------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def standing():
    from tests.test_contact_geometry import standing_on_ground

    return standing_on_ground(9)


def _point_motion(body, dyn, points):
    from forcelabel.dynamics import point_motion

    return point_motion(body, dyn, points.joint, points.offset_m)


@pytest.mark.parametrize("source", ["required_force", "point_acceleration"])
def test_ground_plane_inputs_and_forces_equal_the_labellers(standing, source):
    """The standing body on a ground plane moved by the calibration's 7 mm: the torch inputs
    equal :func:`contact_geometry.scene_contact_inputs` bit for bit, the forces
    :meth:`ContactInputs.forces` to 1e-12 of their scale, for either scene surface given
    (NumPy scene already shifted, or the offset as a constant)."""
    from forcelabel.dynamics import ROOT_FORCE

    seq, body, dyn = standing
    dz = 0.007
    ref = contact_geometry.scene_contact_inputs(
        body, dyn, Scene([GroundPlane(0.0)]).shifted(dz), source
    )
    p, p_dot, p_ddot = map(_t, _point_motion(body, dyn, body.scene_points))
    body_source = _t(dyn.tau_id[:, ROOT_FORCE]) / body.total_mass_kg
    for scene in (
        tg.StaticScene.from_scene(Scene([GroundPlane(0.0)]), ground_offset_m=dz),
        tg.StaticScene.from_scene(Scene([GroundPlane(0.0)]).shifted(dz)),
    ):
        ours = tg.scene_contact_inputs(scene, p, p_dot, p_ddot, body_source, source)
        for name in ("nearest_W", "p_rel_m", "normal", "signed_distance_m", "v_rel_mps",
                     "friction_source"):  # fmt: skip
            np.testing.assert_array_equal(getattr(ours, name).numpy(), getattr(ref, name))
    coeff = COEFF * np.random.default_rng(4).uniform(0, 2, (seq.num_frames, len(ref.names), 4))
    f, f_n = ref.forces(ContactLawConfig(), coeff)
    tf, tf_n = ours.forces(ContactLawConfig(), _t(coeff))
    assert np.abs(f).max() > 50.0  # N: the soles are in contact
    np.testing.assert_allclose(tf.numpy(), f, rtol=0, atol=1e-12 * np.abs(f).max())
    np.testing.assert_allclose(tf_n.numpy(), f_n, rtol=0, atol=1e-12 * np.abs(f).max())


# ---------------------------------------------------------------------------------------------
# meshes and voxel grids: the grid's error
# ---------------------------------------------------------------------------------------------


def _edge_distance(p_O, half=HALF):
    """Distance (m) of points (N, 3) to the 12 edges of the cube [−half, half]³."""
    best = np.full(len(p_O), np.inf)
    for axis in range(3):
        o = [i for i in range(3) if i != axis]
        for s1 in (-half, half):
            for s2 in (-half, half):
                q = p_O.copy()
                q[:, o[0]], q[:, o[1]] = s1, s2
                q[:, axis] = np.clip(p_O[:, axis], -half, half)
                best = np.minimum(best, np.linalg.norm(p_O - q, axis=1))
    return best


def _linear_region(p_O, origin=-HALF - 0.05, h=H, half=HALF):
    """Points (N, 3) in the cube's frame whose grid cell (nodes ``origin + h·(i, j, k)``, the
    cube's grid) has its 8 nodes in one face's piece of the cube's SDF, where the SDF is the
    linear ``σ q_a − half`` (outside: over the face; inside: nearer that face than any
    other) and the trilinear interpolant exact."""
    i0 = np.floor((p_O - origin) / h)
    corners = np.array([[a, b, c] for a in (0, 1) for b in (0, 1) for c in (0, 1)])
    q = origin + h * (i0[:, None, :] + corners)  # (N, 8, 3)
    tol = 1e-12
    found = np.zeros(len(p_O), bool)
    for axis in range(3):
        o = [i for i in range(3) if i != axis]
        for sign in (-1.0, 1.0):
            normal = sign * q[..., axis]  # coordinate along the face's outward normal
            over = (np.abs(q[..., o]) <= half + tol).all(-1) & (normal >= half - tol)
            depth = half - np.abs(q)
            inner = (depth >= -tol).all(-1) & (half - normal <= depth[..., o].min(-1) + tol)
            found |= (over | inner).all(-1)
    return found


def _near_cube_points(rng, n, reach=0.03, half=HALF):
    """Points within ``reach`` of the cube's surface (rejection sampling), cube frame."""
    p = rng.uniform(-half - reach, half + reach, (4 * n, 3))
    depth = half - np.abs(p)
    inside = (depth > 0).all(1)
    d = np.where(inside, -depth.min(1), np.linalg.norm(np.maximum(-depth, 0), axis=1))
    return p[np.abs(d) < reach][:n]


def _angle_deg(a, b):
    return np.degrees(np.arccos(np.clip(np.einsum("...i,...i->...", a, b), -1.0, 1.0)))


@pytest.fixture(scope="module")
def cube_grid():
    return tg.MovingSurface.from_mesh(box_mesh(HALF), spacing_m=H)


def test_moving_box_matches_the_moving_mesh_within_the_grid_error(cube_grid):
    """A cube (20 cm, scaled 1.3) yawing, tilting and drifting over 4 frames; 3,000 points per
    frame within 3 cm (object units) of its surface. Against
    :meth:`MovingRigidMesh.query` (exact): where the SDF is linear over the point's cell (83 %
    of the points), d, n, x, the material velocity and acceleration to rounding; elsewhere,
    outside the solid, |d − d*| ≤ 0.27 h·s (the trilinear interpolant of the distance to a
    convex vertex is off by up to 0.259 h, in the cell with the vertex at a node; to an
    edge 0.146 h)
    and |x − x*| ≤ 0.65 h·s, the normal within 20° at ≥ 2 h from an edge (nearer, the
    interpolant's gradient turns early); inside, where the SDF has a medial kink,
    |d − d*| ≤ 0.4 h·s (measured 0.23 h, 0.61 h, 14°, 0.25 h)."""
    rng = np.random.default_rng(5)
    T, scale = 4, 1.3
    tilt = np.array([[1, 0, 0], [0, np.cos(0.4), -np.sin(0.4)], [0, np.sin(0.4), np.cos(0.4)]])
    rot = yaw_rotations(np.linspace(0.2, 0.5, T)) @ tilt
    trans = np.c_[np.linspace(0, 0.05, T), np.full(T, 0.3), np.full(T, 0.8)]
    const = lambda v: np.tile(v, (T, 1))  # noqa: E731
    mesh = TriangleMesh.cached(*box_mesh(HALF))
    moving = MovingRigidMesh(mesh, rot, trans, np.full(T, scale), const([0.2, -0.1, 0.3]),
                             const([0.5, 1.0, -0.7]), const([1.0, 0.0, -2.0]),
                             const([3.0, -1.0, 0.5]))  # fmt: skip
    p_O = np.stack([_near_cube_points(rng, 3000) for _ in range(T)])  # (T, N, 3)
    p_W = scale * np.einsum("tij,tnj->tni", rot, p_O) + trans[:, None]
    ref = moving.query(p_W)
    hit = cube_grid(_t(p_W), tg.RigidMotion.from_moving_mesh(moving))
    d, n, x = (a.numpy() for a in (hit.signed_distance_m, hit.n_W, hit.x_W))
    v, a = hit.v_W.numpy(), hit.a_W.numpy()
    flat = lambda y: y.reshape(-1, *y.shape[2:])  # noqa: E731
    p_O, d, n, x, v, a = map(flat, (p_O, d, n, x, v, a))
    rd, rn, rx, rv, ra = (flat(getattr(ref, k)) for k in ("signed_distance_m", "n_W", "x_W",
                                                          "v_W", "a_W"))  # fmt: skip
    exact = _linear_region(p_O)
    assert exact.mean() > 0.7
    for mine, theirs in ((d, rd), (x, rx), (v, rv), (a, ra)):
        np.testing.assert_allclose(mine[exact], theirs[exact], rtol=0, atol=1e-12)
    # the mesh's normal (p − x)/|p − x| keeps ~1e-16/|d| of relative precision as |d| → 0
    np.testing.assert_allclose(n[exact], rn[exact], rtol=0, atol=1e-10)
    out = rd > 0
    hs = H * scale
    assert np.abs(d - rd)[out].max() <= 0.27 * hs
    assert np.linalg.norm(x - rx, axis=1)[out].max() <= 0.65 * hs
    assert _angle_deg(n, rn)[out & (_edge_distance(p_O) >= 2 * H)].max() <= 20.0
    assert np.abs(d - rd)[~out].max() <= 0.4 * hs


def test_grid_is_differentiable_and_follows_dtype_and_device(cube_grid):
    """autograd's ∂d/∂p is the analytic gradient; gradcheck of d and x in the points and the
    pose (inside cells: away from cell faces, where the interpolant's gradient jumps); the
    module's buffers follow .to(float32)."""
    rng = np.random.default_rng(6)
    p = _t(rng.uniform(-0.12, 0.12, (20, 3))).requires_grad_()
    grid = cube_grid.grid
    d, g = grid.distance_and_gradient(p)
    (auto,) = torch.autograd.grad(d.sum(), p)
    np.testing.assert_allclose(auto.numpy(), g.detach().numpy(), atol=1e-12)
    u = (p.detach() - grid.origin_m) / grid.spacing_m
    inner = ((u - u.floor() - 0.5).abs() < 0.45).all(-1)  # a finite-difference step stays in
    q = p.detach()[inner][:6].clone().requires_grad_()
    assert torch.autograd.gradcheck(lambda q: grid(q).x_W, (q,), eps=1e-7, atol=1e-6)
    motion = tg.RigidMotion.from_moving_mesh(
        SimpleNamespace(rot=yaw_rotations(np.array([0.3])), trans_m=[[0.1, 0, 0]],
                        scale=[1.2], v_W=[[0.1, 0, 0]], w_W=[[0, 0, 1.0]], a_W=[[0, 0, 0.0]],
                        dw_W=[[0, 0.5, 0]]))  # fmt: skip
    trans = motion.trans_m.clone().requires_grad_()
    qW = (motion.rot[0] @ (1.2 * q.detach()).T).T + motion.trans_m  # the same cells in W

    def pose(t):
        hit = cube_grid(qW[None], dataclasses.replace(motion, trans_m=t))
        return hit.x_W, hit.signed_distance_m, hit.v_W

    assert torch.autograd.gradcheck(pose, (trans,), eps=1e-7, atol=1e-6)
    small = tg.MovingSurface.from_mesh(box_mesh(HALF), spacing_m=0.04).to(torch.float32)
    assert small.grid.values_m.dtype == torch.float32 and small.grid.sizes.dtype == torch.int64
    d32, _ = small.grid.distance_and_gradient(p.detach().float())
    d64, _ = small.grid.double().distance_and_gradient(p.detach())
    assert (d32.double() - d64).abs().max() < 1e-6


def test_batched_object_frames_equal_one_by_one(cube_grid):
    """Points (B, T, C, 3) under motions (B, T, ·): each batch element's answer and the
    object–scene points' motion equal the unbatched (T, C) evaluation (to 1e-14: the same
    arithmetic, up to the kernels' summation order)."""
    rng = np.random.default_rng(9)
    T, C = 3, 50
    motions = []
    for _ in range(2):
        motions.append(
            tg.RigidMotion(
                _t(yaw_rotations(rng.uniform(0, 3, T))),
                _t(rng.normal(0, 0.1, (T, 3))),
                _t(rng.uniform(0.8, 1.2, T)),
                *(_t(rng.normal(0, 1, (T, 3))) for _ in range(4)),
            )
        )
    batched = tg.RigidMotion(
        *(
            torch.stack([getattr(m, f.name) for m in motions])
            for f in dataclasses.fields(tg.RigidMotion)
        )  # fmt: skip
    )
    p = _t(rng.normal(0, 0.15, (2, T, C, 3)))
    points_O = _t(rng.uniform(-HALF, HALF, (8, 3)))
    hit = cube_grid(p, batched)
    moved = tg.material_point_motion(batched, points_O)
    for b, m in enumerate(motions):
        one = cube_grid(p[b], m)
        for k in ("x_W", "n_W", "signed_distance_m", "v_W", "a_W"):
            torch.testing.assert_close(getattr(hit, k)[b], getattr(one, k), rtol=0, atol=1e-14)
        for mine, theirs in zip(moved, tg.material_point_motion(m, points_O), strict=True):
            torch.testing.assert_close(mine[b], theirs, rtol=0, atol=1e-14)


def _step_scene():
    """Ground plane z = 0 and a 40 × 40 × 20 cm step (a box mesh) on it."""
    lo, hi = np.array([-0.2, -0.2, 0.0]), np.array([0.2, 0.2, 0.2])
    verts = np.array([[x, y, z] for x in (lo[0], hi[0]) for y in (lo[1], hi[1])
                      for z in (lo[2], hi[2])])  # fmt: skip
    quads = [(0, 1, 3, 2), (4, 6, 7, 5), (0, 4, 5, 1), (2, 3, 7, 6), (0, 2, 6, 4), (1, 5, 7, 3)]
    faces = np.array([f for a, b, c, d in quads for f in ((a, b, c), (a, c, d))])
    return Scene([GroundPlane(0.0), TriangleMesh.cached(verts, faces)])


def test_scene_mesh_and_ground_shift_match_the_scene():
    """Ground + step moved up by the calibration's −6 mm: on the step's top (≥ 6 cm from its
    edges) and on the floor (≥ 8 cm from the step) the torch scene equals
    :meth:`Scene.shifted`'s answer to rounding, at any point within 3 cm of the surface:
    |d − d*| ≤ 0.27 h outside the solids (see the moving box; inside the step, which stands
    on the floor, the floor and the step's bottom face tie, and either answer is right)."""
    rng = np.random.default_rng(7)
    dz = -0.006
    scene = _step_scene()
    ref_scene = scene.shifted(dz)
    ours = tg.StaticScene.from_scene(scene, ground_offset_m=dz, spacing_m=H)
    again = tg.StaticScene.from_scene(ref_scene, spacing_m=H)
    top = np.c_[rng.uniform(-0.14, 0.14, (500, 2)), rng.uniform(0.17, 0.23, 500) + dz]
    floor = np.c_[rng.uniform(0.28, 0.5, (500, 2)) * rng.choice([-1, 1], (500, 2)),
                  rng.uniform(0.0, 0.03, 500) + dz]  # fmt: skip
    p = np.concatenate([top, floor])
    ref = ref_scene.query(p)
    for scene_t in (ours, again):
        hit = scene_t(_t(p))
        for k in ("x_W", "n_W", "signed_distance_m"):
            np.testing.assert_allclose(getattr(hit, k).numpy(), getattr(ref, k), atol=1e-12)
        assert torch.all(hit.v_W == 0) and torch.all(hit.a_W == 0)
    near = rng.uniform([-0.25, -0.25, dz], [0.25, 0.25, 0.25 + dz], (6000, 3))
    ref = ref_scene.query(near)
    in_step = (np.abs(near[:, :2]) < 0.2).all(1) & (near[:, 2] < 0.2 + dz)  # ties: step/floor
    keep = (np.abs(ref.signed_distance_m) < 0.03) & (ref.signed_distance_m > 0) & ~in_step
    d = ours(_t(near[keep])).signed_distance_m.numpy()
    assert keep.sum() > 1000
    assert np.abs(d - ref.signed_distance_m[keep]).max() <= 0.27 * H


def test_voxel_scene_matches_the_voxel_field():
    """A floor slab and a block as a 2 cm occupancy grid, sampled at h = 1 cm: within 3 cm of
    the surface the trilinear interpolant of the grid's C² field is within 0.1 voxel of
    ``VoxelGrid.signed_distance`` (measured 0.073), its normal within 10° at the 99th
    percentile (measured 8.8°: the field's curvature at the block's rounded edges); on the
    floor ≥ 6 cm from the block within 0.01 voxel and 3° (measured 0.004, 1.5°)."""
    occ = np.zeros((20, 20, 10), bool)
    occ[:, :, :3] = True
    occ[5:12, 6:14, 3:7] = True
    h_v = 0.02
    voxels = VoxelGrid(occ, np.array([-0.2, -0.2, -0.06]), h_v)
    scene = tg.StaticScene.from_scene(Scene([voxels]), spacing_m=h_v / 2)
    rng = np.random.default_rng(1)
    p = rng.uniform([-0.2, -0.2, -0.02], [0.2, 0.2, 0.16], (20000, 3))
    phi, grad = voxels.signed_distance_and_gradient(p)
    keep = np.abs(phi) < 0.03
    p, phi, n_ref = p[keep], phi[keep], grad[keep] / np.linalg.norm(grad[keep], axis=1)[:, None]
    hit = scene(_t(p))
    err = np.abs(hit.signed_distance_m.numpy() - phi)
    angle = _angle_deg(hit.n_W.numpy(), n_ref)
    assert err.max() <= 0.1 * h_v and np.percentile(angle, 99) <= 10.0
    lo, hi = np.array([-0.1, -0.08, 0.0]), np.array([0.04, 0.08, 0.08])  # the block
    far = (np.linalg.norm(p - np.clip(p, lo, hi), axis=1) > 0.06) & (np.abs(p[:, :2]) < 0.15).all(1)
    assert far.sum() > 300
    assert err[far].max() <= 0.01 * h_v and angle[far].max() <= 3.0
    np.testing.assert_allclose(  # x = p − d n: p̃ is d along n
        (hit.x_W.numpy() - p + hit.signed_distance_m.numpy()[:, None] * hit.n_W.numpy()),
        0,
        atol=1e-15,
    )


# ---------------------------------------------------------------------------------------------
# a labelled example with a moving object
# ---------------------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def box_under_palm(standing):
    """The standing body with a 20 cm box drifting (2 cm/s) and turning (0.2 rad/s) under its
    right palm, its top face 3 mm below the palm: the labeller's stages."""
    from forcelabel.config import Config
    from forcelabel.dynamics import point_positions
    from forcelabel.labeling import prepare_stages
    from forcelabel.sequence import validate_sequence
    from pipelines.synthetic import standing_motion

    seq, body, dyn = standing
    T = seq.num_frames
    palm = body.hand_points.names.index("right_palm")
    p = point_positions(dyn, body.hand_points.joint[[palm]], body.hand_points.offset_m[[palm]])
    t = np.arange(T) / seq.fps_hz
    verts, faces = box_mesh(HALF)
    arrays = standing_motion(T) | dict(
        obj_verts=verts,
        obj_faces=faces,
        obj_rot=yaw_rotations(0.2 * t),
        obj_trans=p[:, 0] - np.array([0.0, 0.0, HALF + 0.003]) + np.outer(t, [0.02, 0.0, 0.0]),
        obj_scale=np.ones(T),
        obj_mass=np.array(2.0),
    )
    cfg = Config()
    box_seq = validate_sequence(arrays, "box_under_palm")
    return prepare_stages(box_seq, cfg, None), box_seq, cfg, palm


def test_forces_equal_the_labellers_on_a_box_under_the_palm(box_under_palm):
    """From the labeller's stages (body points' motion, object motion, scene with its
    calibration offset), the torch inputs and forces of every group: the scene's and the
    object–scene points' (ground plane) and the hand points over the box's top face (the
    palm and its sides: a linear region of the grid) equal the labeller's to rounding; of
    the other hand points only the fingertips are near the box, beside its edge, where both
    forces are < 0.5 % of the largest and agree to 0.2 % of it (the grid's error of d)."""
    from forcelabel.contact_geometry import point_gaps_m, surface_moved_out
    from forcelabel.dynamics import ROOT_FORCE
    from forcelabel.object_model import object_candidate_points

    st, seq, cfg, palm = box_under_palm
    assert st.hand_offset_m["right"] == pytest.approx(0.003, abs=5e-4)
    law = cfg.contact_law
    body, dyn, obj_dyn = st.body, st.dyn, st.obj_dyn
    scene = tg.StaticScene.from_sequence(seq, ground_offset_m=st.ground_offset_m)
    m = obj_dyn.motion
    np.testing.assert_array_equal(m["p_W"], obj_dyn.origin_W)
    scale = np.full(len(m["p_W"]), st.obj_body.scale)
    pose = (m["R_WO"], m["p_W"], scale, m["v_W"], m["w_W"], m["a_W"], m["dw_W"])
    motion = tg.RigidMotion(*map(_t, pose))
    cube = tg.MovingSurface.from_mesh(box_mesh(HALF), spacing_m=H)
    p, p_dot, p_ddot = map(_t, _point_motion(body, dyn, body.scene_points))
    body_source = _t(dyn.tau_id[:, ROOT_FORCE]) / body.total_mass_kg
    ph, ph_dot, _ = map(_t, _point_motion(body, dyn, body.hand_points))
    verts, faces = box_mesh(HALF)
    candidates = _t(object_candidate_points(st.obj_body, verts, faces))
    ours = {
        "scene": surface_moved_out(  # the labeller's rest calibration (the soles pitched)
            tg.scene_contact_inputs(scene, p, p_dot, p_ddot, body_source), _t(st.scene_offset_m)
        ),
        "hand": surface_moved_out(  # the labeller's hand calibration (the palm 3 mm off)
            tg.hand_contact_inputs(
                cube, motion, ph, ph_dot, _t(obj_dyn.acom_W), _t(seq.gravity_mps2)
            ),
            _t(point_gaps_m(st.hand_offset_m, body.hand_points.side)),
        ),  # fmt: skip
        "object_scene": tg.object_scene_inputs(motion, candidates, scene),
    }
    theirs = {"scene": st.scene_in, "hand": st.hand_in, "object_scene": st.obj_scene_in}
    # hand points over the box's faces (a linear region of its grid: exact), per frame
    R, t = m["R_WO"], m["p_W"]
    p_O = np.einsum("tji,tcj->tci", R, ph.numpy() - t[:, None]) / st.obj_body.scale
    linear = _linear_region(p_O.reshape(-1, 3)).reshape(p_O.shape[:2])
    assert linear[:, palm].all()
    rng = np.random.default_rng(8)
    for group, ref in theirs.items():
        mine = ours[group]
        assert mine.group == ref.group == group
        exact = linear if group == "hand" else np.ones(ref.signed_distance_m.shape, bool)
        for k in ("p_rel_m", "normal", "signed_distance_m", "v_rel_mps", "friction_source"):
            np.testing.assert_allclose(getattr(mine, k).numpy()[exact], getattr(ref, k)[exact],
                                       rtol=0, atol=1e-12)  # fmt: skip
        coeff = COEFF * rng.uniform(0.0, 2.0, (*ref.signed_distance_m.shape, 4))
        f, f_n = ref.forces(law, coeff)
        tf, tf_n = (a.numpy() for a in forces(law, mine, _t(coeff)))
        scale = max(np.abs(f).max(), 1.0)
        np.testing.assert_allclose(tf[exact], f[exact], rtol=0, atol=1e-12 * scale)
        np.testing.assert_allclose(tf_n[exact], f_n[exact], rtol=0, atol=1e-12 * scale)
        if group == "hand":
            assert np.abs(f[:, palm, 2]).max() > 10.0  # N: the palm is in contact
            # the rest: the fingertips 2.2-2.6 cm beside the box's top edge (the edge region,
            # where the grid's d is within 0.27 h): both forces tiny, and close
            assert np.abs(f[~exact]).max() < 0.005 * scale
            np.testing.assert_allclose(tf[~exact], f[~exact], rtol=0, atol=0.002 * scale)
    # the module: λ_s(A), λ_o(B) for one coefficient row broadcast to every point and frame
    lam_s, lam_o = ContactForces(law)(ours["scene"], _t(COEFF), ours["hand"], _t(COEFF))
    assert lam_s.shape == ours["scene"].p_rel_m.shape and lam_o.shape == ph.shape
