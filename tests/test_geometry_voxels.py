"""VoxelGrid: signed distance of voxelised analytic shapes, smoothness, index convention, limits.

Shapes are voxelised by their cell centres (a cell is occupied when its centre is inside), the
way a scene grid is made, and φ is compared with the analytic SDF of the *original* shape, so the
tolerances include the voxelisation error (each face moves by up to h/2).
"""

from __future__ import annotations

import numpy as np
import pytest

from forcelabel.geometry import SurfaceQuery
from forcelabel.geometry.voxels import VoxelGrid

H = 0.02  # m, voxel edge (TRUMANS)
BAND = 0.15  # m, test points lie within ±BAND of the analytic surface
# Brief and module docstring: |φ − SDF| ≤ one voxel edge. Measured: sphere 0.50·h, unaligned box
# 0.76·h, aligned L 0.73·h (a face moves ≤ h/2 when voxelised; corners add ≤ 0.37·h, smoothing
# rounds them a little more).
VALUE_TOL = H
# Nearest point (default: up to two refinement steps on the field): measured ≤ 0.60·h off the
# analytic surface (L-prism), 0.55·h (box), 0.34·h (sphere); one step alone reaches 1.4·h for
# points on the L's medial axes, whose first projection lands off the surface.
NEAREST_TOL = H
# Sphere of radius 15 voxels: the staircase tilts the field's normal; with the default 0.5-voxel
# smoothing the measured error is p95 9.0°, p99 12.0°, max 23.6° (largest within a voxel of the
# surface; 30.6° without smoothing).
SPHERE_NORMAL_P95_DEG = 12.0
SPHERE_NORMAL_MAX_DEG = 30.0
# Flat faces away from edges: the field is exactly linear there except for the smoothing reach
# of nearby edges; measured ≤ 0.2° (box), 3.3° (L, beside its concave edge).
FACE_NORMAL_MAX_DEG = 5.0
# Offset the grids by a fraction of a voxel so that shapes are not all aligned with cells.
OFFSET = np.array([0.003, 0.007, -0.004])
ORIGIN = np.full(3, -0.5) + OFFSET  # 50³ cells: [-0.5, 0.5]³ + OFFSET


# ---- analytic shapes -------------------------------------------------------------------------
def sphere_sdf(p, radius=0.3):
    return np.linalg.norm(p, axis=-1) - radius


BOX_CENTRE = np.array([0.01, -0.02, 0.005])
BOX_HALF = np.array([0.25, 0.17, 0.21])  # faces not on cell faces


def box_sdf(p, centre=BOX_CENTRE, half=BOX_HALF):
    q = np.abs(p - centre) - half
    return np.linalg.norm(np.maximum(q, 0.0), axis=-1) + np.minimum(q.max(axis=-1), 0.0)


# L-shaped prism (non-convex), faces on cell faces: polygon in xy (counter-clockwise) + |z| ≤ HZ.
L_POLY = np.array([[-0.2, -0.2], [0.2, -0.2], [0.2, 0.0], [0.0, 0.0], [0.0, 0.2], [-0.2, 0.2]])
L_HZ = 0.14


def _polygon_sdf(q, poly):
    """Exact signed distance to a simple polygon, (..., 2) → (...), negative inside."""
    dist = np.full(q.shape[:-1], np.inf)
    inside = np.zeros(q.shape[:-1], bool)
    for a, b in zip(poly, np.roll(poly, -1, axis=0)):
        ab = b - a
        t = np.clip(((q - a) @ ab) / (ab @ ab), 0.0, 1.0)
        dist = np.minimum(dist, np.linalg.norm(q - (a + t[..., None] * ab), axis=-1))
        if a[1] != b[1]:  # even-odd rule
            crosses = (a[1] > q[..., 1]) != (b[1] > q[..., 1])
            x_cross = a[0] + (q[..., 1] - a[1]) * (b[0] - a[0]) / (b[1] - a[1])
            inside ^= crosses & (q[..., 0] < x_cross)
    return np.where(inside, -dist, dist)


def l_prism_sdf(p):
    p = p - OFFSET
    w = np.stack([_polygon_sdf(p[..., :2], L_POLY), np.abs(p[..., 2]) - L_HZ], axis=-1)
    return np.linalg.norm(np.maximum(w, 0.0), axis=-1) + np.minimum(w.max(axis=-1), 0.0)


def fd_normal(sdf, p, eps=1e-6):
    g = np.stack([(sdf(p + e) - sdf(p - e)) / (2 * eps) for e in np.eye(3) * eps], axis=-1)
    return g / np.linalg.norm(g, axis=-1, keepdims=True)


def cell_centres(origin, shape, h):
    axes = [origin[k] + h * (np.arange(shape[k]) + 0.5) for k in range(3)]
    return np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1)


def voxelise(sdf, origin=ORIGIN, shape=(50, 50, 50), h=H):
    return sdf(cell_centres(origin, shape, h)) < 0.0


def band_points(sdf, n, seed):
    rng = np.random.default_rng(seed)
    p = rng.uniform(-0.49, 0.49, size=(20 * n, 3))
    return p[np.abs(sdf(p)) <= BAND][:n]


def angle_deg(a, b):
    return np.degrees(np.arccos(np.clip(np.sum(a * b, axis=-1), -1.0, 1.0)))


SHAPES = {"sphere": sphere_sdf, "box": box_sdf, "l_prism": l_prism_sdf}


@pytest.fixture(scope="module", params=list(SHAPES))
def shape(request):
    sdf = SHAPES[request.param]
    grid = VoxelGrid(voxelise(sdf), ORIGIN, H, outside="free")
    p = band_points(sdf, 20_000, seed=1)
    return request.param, sdf, grid, p, grid.query(p)


# ---- accuracy --------------------------------------------------------------------------------
def test_value_and_sign_match_the_analytic_sdf(shape):
    name, sdf, grid, p, q = shape
    s = sdf(p)
    assert len(p) == 20_000
    assert np.max(np.abs(q.signed_distance_m - s)) <= VALUE_TOL, name
    far = np.abs(s) > H
    assert np.all(np.sign(q.signed_distance_m[far]) == np.sign(s[far])), name
    # Every cell centre's φ has the occupancy's sign (thin-feature rule, margin 0.1·h).
    centres = cell_centres(ORIGIN, grid.shape, H)
    phi_c = grid.signed_distance(centres)
    assert np.array_equal(phi_c < 0.0, grid.occupancy)
    assert np.min(np.abs(phi_c)) >= 0.1 * H * (1 - 1e-4)
    assert grid.sign_violations == 0


def test_normals_match_the_analytic_normal(shape):
    name, sdf, grid, p, q = shape
    n_ref = fd_normal(sdf, p)
    err = angle_deg(q.n_W, n_ref)
    assert np.allclose(np.linalg.norm(q.n_W, axis=-1), 1.0)
    if name == "sphere":
        assert np.percentile(err, 95) <= SPHERE_NORMAL_P95_DEG
        assert np.max(err) <= SPHERE_NORMAL_MAX_DEG
    else:
        # Away from edges and medial axes: the analytic normal is the same (within 1°) at
        # p ± 3h along every axis.
        flat = np.ones(len(p), bool)
        for e in np.eye(3) * 3 * H:
            for sign in (-1.0, 1.0):
                flat &= angle_deg(fd_normal(sdf, p + sign * e), n_ref) < 1.0
        assert flat.sum() > 2_000, name
        assert np.max(err[flat]) <= FACE_NORMAL_MAX_DEG, name


def test_nearest_point_is_on_the_surface(shape):
    name, sdf, grid, p, q = shape
    assert np.max(np.abs(sdf(q.x_W))) <= NEAREST_TOL, name
    # x is (nearly) on the field's own zero set; the largest residuals are points on medial
    # axes (measured p99 ≤ 0.014·h, max 0.29·h).
    phi_x = np.abs(grid.signed_distance(q.x_W))
    assert np.percentile(phi_x, 99) <= 0.1 * H
    assert np.max(phi_x) <= 0.6 * H
    assert np.all(q.v_W == 0.0) and np.all(q.a_W == 0.0)


def test_refinement_moves_the_nearest_point_onto_the_zero_set():
    grid0 = VoxelGrid(voxelise(box_sdf), ORIGIN, H, outside="free", refine_steps=0)
    grid2 = VoxelGrid(voxelise(box_sdf), ORIGIN, H, outside="free", refine_steps=2)
    p = band_points(box_sdf, 5_000, seed=2)
    q0, q2 = grid0.query(p), grid2.query(p)
    np.testing.assert_allclose(q0.x_W, p - q0.signed_distance_m[:, None] * q0.n_W)
    assert np.max(np.abs(grid2.signed_distance(q2.x_W))) < np.max(
        np.abs(grid0.signed_distance(q0.x_W))
    )
    assert np.max(np.abs(box_sdf(q2.x_W))) <= 0.7 * H  # measured 0.62·h


def test_half_space_field_is_exact():
    """Layers z-index < 7 occupied: φ = z − z_face exactly, the surface half-way between the
    last occupied and the first free centre, i.e. on the cell face z = origin_z + 7h."""
    origin = np.array([0.1, -0.2, 0.3])
    occ = np.zeros((12, 10, 16), bool)
    occ[:, :, :7] = True
    grid = VoxelGrid(occ, origin, H)  # "nearest": the half-space extends sideways
    z_face = origin[2] + 7 * H
    rng = np.random.default_rng(3)
    p = np.column_stack(
        [
            rng.uniform(-1.0, 1.0, 500),  # also beyond the grid sideways
            rng.uniform(-1.0, 1.0, 500),
            z_face + rng.uniform(-1.0, 1.0, 500),  # and above/below it (extrapolated)
        ]
    )
    q = grid.query(p)
    np.testing.assert_allclose(q.signed_distance_m, p[:, 2] - z_face, atol=1e-6)
    np.testing.assert_allclose(q.n_W, np.tile([0.0, 0.0, 1.0], (500, 1)), atol=1e-6)
    np.testing.assert_allclose(q.x_W, np.column_stack([p[:, :2], np.full(500, z_face)]), atol=1e-6)


def test_tight_block_grid_of_a_sequence_is_a_solid_block():
    """A seat written as a grid with every cell occupied (``pipelines/simulate.py`` scenario
    j): extruded (``"nearest"``) it filled the whole world, so the seat had no surface and the
    feet's ground plane took its load; :meth:`Scene.from_sequence` reads such a grid as a
    solid block with free space around it. Its top face is exact: φ = z − top, the normal +z,
    the nearest point on the top, the box's own SDF beside it; the calibration offset moves
    it."""
    from forcelabel.geometry import Scene
    from tests.helpers import make_sequence

    occ = np.ones((25, 25, 20), bool)
    origin = np.array([-0.25, -0.317, 0.0008])
    top = origin[2] + 20 * H
    keys = dict(scene_occupancy=occ, scene_origin=origin, scene_voxel_size=np.array(H))
    seq = make_sequence(10, **keys)
    extruded = VoxelGrid(occ, origin, H)
    assert np.all(extruded.signed_distance(np.array([[0.0, 0.0, 1.0], [5.0, 5.0, 5.0]])) < 0)
    centre = origin + 0.5 * H * np.array(occ.shape)
    lo, hi = origin, origin + H * np.array(occ.shape)

    def block_sdf(p):
        q = np.abs(p - centre) - 0.5 * (hi - lo)
        return np.linalg.norm(np.maximum(q, 0.0), axis=-1) + np.minimum(q.max(axis=-1), 0.0)

    rng = np.random.default_rng(5)
    above = np.column_stack(  # over the top, ≥ 5 voxels from its edges, 2 cm in, 10 cm out
        [
            rng.uniform(lo[0] + 5 * H, hi[0] - 5 * H, 400),
            rng.uniform(lo[1] + 5 * H, hi[1] - 5 * H, 400),
            top + rng.uniform(-0.02, 0.10, 400),
        ]
    )
    beside = np.column_stack(  # in front of the front face (−y), at mid height
        [rng.uniform(-0.15, 0.15, 100), lo[1] - rng.uniform(0.0, 0.1, 100), np.full(100, 0.2)]
    )
    for dz in (0.0, 0.008):
        scene = Scene.from_sequence(seq, dz)
        grid = scene.surfaces[-1]
        up = np.array([0.0, 0.0, dz])
        q = grid.query(above + up)
        np.testing.assert_allclose(q.signed_distance_m, above[:, 2] - top, atol=1e-6)
        np.testing.assert_allclose(q.n_W, np.tile([0.0, 0.0, 1.0], (400, 1)), atol=1e-4)
        np.testing.assert_allclose(q.x_W[:, 2], top + dz, atol=1e-6)
        np.testing.assert_allclose(q.x_W[:, :2], above[:, :2], atol=1e-6)
        np.testing.assert_allclose(
            grid.query(beside + up).signed_distance_m, block_sdf(beside), atol=1e-6
        )
        # the scene answers with the seat over it, with the (moved) floor beside it
        hit = scene.query(np.array([[0.0, -0.1, top + 0.004], [0.0, -0.5, 0.003]]) + up)
        np.testing.assert_allclose(hit.signed_distance_m, [0.004, 0.003], atol=1e-6)


# ---- smoothness ------------------------------------------------------------------------------
@pytest.mark.parametrize("name", ["sphere", "l_prism"])
def test_value_and_gradient_are_continuous_across_voxel_faces(name):
    sdf = SHAPES[name]
    grid = VoxelGrid(voxelise(sdf), ORIGIN, H, outside="free")
    direction = np.array([0.83, 0.42, 0.37])
    direction /= np.linalg.norm(direction)
    ds = 1e-4  # m, 200 samples per voxel
    s = np.arange(0.0, 0.3, ds)
    line = np.array([-0.25, -0.21, -0.13]) + s[:, None] * direction  # crosses 24 cell faces
    cells = np.floor((line - ORIGIN) / H)
    assert np.count_nonzero(np.any(np.diff(cells, axis=0) != 0, axis=1)) >= 20
    phi, grad = grid.signed_distance_and_gradient(line)
    # C⁰: steps no larger than the Lipschitz bound (‖∇φ‖ ≤ 2, thin-feature rule) allows.
    assert np.max(np.abs(np.diff(phi))) <= 2.0 * ds
    # The gradient is the analytic derivative: central differences agree to O(ε²).
    eps = 1e-6
    fd = np.stack(
        [
            (grid.signed_distance(line + e) - grid.signed_distance(line - e)) / (2 * eps)
            for e in np.eye(3) * eps
        ],
        axis=-1,
    )
    np.testing.assert_allclose(grad, fd, atol=1e-7)
    # C¹: the gradient changes by at most ‖∇²φ‖·ds; the B-spline's second derivative is bounded
    # by the samples' second differences (≤ ~4/h for a distance field), so ≤ 4·ds/h = 0.02 —
    # a jump at a voxel face (as with trilinear interpolation) would be O(0.1–1).
    dgrad = np.linalg.norm(np.diff(grad, axis=0), axis=-1)
    assert np.max(dgrad) <= 4.0 * ds / H


def test_extension_beyond_the_padding_is_continuous():
    occ = voxelise(sphere_sdf)
    hi = VoxelGrid(occ, ORIGIN, H).smooth_bounds_m[1, 0]
    xs = hi + np.linspace(-0.01, 0.01, 2001)
    ds = xs[1] - xs[0]
    pts = np.column_stack([xs, np.full_like(xs, 0.05), np.full_like(xs, -0.02)])
    beyond = xs > hi
    for outside in ("free", "nearest"):
        phi, grad = VoxelGrid(occ, ORIGIN, H, outside=outside).signed_distance_and_gradient(pts)
        assert np.max(np.abs(np.diff(phi))) <= 2.0 * ds, outside
        if outside == "free":  # φ grows at unit rate beyond the box (C⁰ there)
            np.testing.assert_allclose(np.diff(phi[beyond]), np.diff(xs[beyond]), rtol=1e-9)
        else:  # first-order extrapolation: C¹ across the box, gradient constant beyond it
            assert np.max(np.linalg.norm(np.diff(grad, axis=0), axis=-1)) <= 4.0 * ds / H
            np.testing.assert_allclose(np.diff(phi[beyond]), grad[beyond, 0][1:] * ds, rtol=1e-6)


# ---- index convention, outside rules, limits --------------------------------------------------
def test_trumans_index_convention_single_voxel():
    origin = np.array([-3.0, 0.0, -4.0])  # the TRUMANS scene-grid origin
    h = 0.05
    occ = np.zeros((9, 10, 11), bool)
    ijk = (3, 5, 4)
    occ[ijk] = True
    grid = VoxelGrid(occ, origin, h, outside="free")
    centre = origin + h * (np.array(ijk) + 0.5)
    np.testing.assert_allclose(grid.voxel_centres_m(ijk), centre)
    # The cell spans [origin + h·i, origin + h·(i+1)) (floor, as TRUMANS' truncation inside
    # the grid): just inside both corners is in, just outside either is out.
    tiny = 1e-9
    corners = origin + h * np.array([np.array(ijk) + tiny, np.array(ijk) + 1 - tiny])
    np.testing.assert_array_equal(grid.occupied_at(corners), [True, True])
    corners_out = origin + h * np.array([np.array(ijk) - tiny, np.array(ijk) + 1 + tiny])
    np.testing.assert_array_equal(grid.occupied_at(corners_out), [False, False])
    np.testing.assert_array_equal(
        grid.voxel_index(corners_out), [np.array(ijk) - 1, np.array(ijk) + 1]
    )
    np.testing.assert_array_equal(grid.voxel_index(centre), ijk)
    # φ is symmetric about the centre: minimum there, zero gradient, solid (≤ −0.1·h).
    phi_c, grad_c = grid.signed_distance_and_gradient(centre)
    assert phi_c <= -0.1 * h * (1 - 1e-4)
    assert np.linalg.norm(grad_c) < 1e-9
    offsets = np.stack(np.meshgrid(*[np.linspace(-h, h, 11)] * 3, indexing="ij"), -1)
    phi = grid.signed_distance(centre + offsets.reshape(-1, 3))
    np.testing.assert_allclose(offsets.reshape(-1, 3)[np.argmin(phi)], 0.0, atol=1e-12)
    assert np.all(grid.signed_distance(centre + h * np.eye(3)) > 0.0)  # neighbours are free
    q = grid.query(centre)  # degenerate gradient → fallback normal, finite nearest point
    np.testing.assert_allclose(q.n_W, [0.0, 0.0, 1.0])
    assert np.all(np.isfinite(q.x_W))


@pytest.mark.parametrize("feature", ["sheet", "rod", "voxel"])
def test_one_voxel_features_stay_solid(feature):
    occ = np.zeros((16, 16, 16), bool)
    occ[{"sheet": np.s_[:, :, 8], "rod": np.s_[:, 8, 8], "voxel": np.s_[8, 8, 8]}[feature]] = True
    for smoothing in (0.0, 0.5, 1.0):
        grid = VoxelGrid(occ, np.zeros(3), H, smoothing_voxels=smoothing)
        phi = grid.signed_distance(cell_centres(np.zeros(3), occ.shape, H))
        assert np.array_equal(phi < 0.0, occ), (feature, smoothing)
        assert grid.sign_violations == 0


def test_random_occupancy_signs_at_centres():
    occ = np.random.default_rng(4).random((14, 12, 10)) < 0.3
    grid = VoxelGrid(occ.astype(np.uint8), np.zeros(3), H)  # integer input: non-zero = occupied
    assert grid.occupancy.dtype == bool and np.array_equal(grid.occupancy, occ)
    phi = grid.signed_distance(cell_centres(np.zeros(3), occ.shape, H))
    assert np.array_equal(phi < 0.0, occ)


def test_outside_rules():
    """A floor layer at the bottom of a TRUMANS-like grid (axis 1 up, y-index 0 occupied)."""
    origin = np.array([-0.2, 0.0, -0.2])
    occ = np.zeros((20, 12, 20), bool)
    occ[:, 0, :] = True
    below = np.array([0.0, -0.3, 0.0])  # 30 cm under the grid
    above = np.array([0.0, 0.5, 0.0])  # 26 cm above the grid top (0.24 m)
    side = np.array([1.0, 0.1, 0.0])  # beside the grid, 8 cm above the floor
    pts = np.stack([below, above, side])
    phi = {
        m: VoxelGrid(occ, origin, H, outside=m).signed_distance(pts)
        for m in ("nearest", "free", "occupied")
    }
    # nearest: extruded floor, solid below, free above; beside the grid the floor continues.
    assert phi["nearest"][0] < -0.2 and phi["nearest"][1] > 0.2
    np.testing.assert_allclose(phi["nearest"][2], 0.1 - H, atol=1e-6)
    assert phi["free"][0] > 0.2 and phi["free"][1] > 0.2
    assert phi["occupied"][0] < 0.0 and phi["occupied"][1] < 0.0
    grid = VoxelGrid(occ, origin, H, outside="nearest")
    np.testing.assert_array_equal(grid.occupied_at(pts), [True, False, False])
    assert list(VoxelGrid(occ, origin, H, outside="occupied").occupied_at(pts)) == [True] * 3
    assert not VoxelGrid(occ, origin, H, outside="free").occupied_at(pts).any()


@pytest.mark.parametrize("outside", ["nearest", "free", "occupied"])
def test_far_and_deep_points_are_finite(outside):
    grid = VoxelGrid(voxelise(box_sdf), ORIGIN, H, outside=outside)
    far = np.array([[1e6, 0, 0], [-1e6, 3e5, 2e5], [1e6, 1e6, -1e6], [0, 0, 1e3], [0.7, 0.7, 0.7]])
    deep = np.array([BOX_CENTRE, BOX_CENTRE + [0.1, 0.0, 0.0], [0.0, 0.0, 0.0]])
    q = grid.query(np.concatenate([far, deep]))
    for arr in (q.x_W, q.n_W, q.signed_distance_m):
        assert np.all(np.isfinite(arr))
    np.testing.assert_allclose(np.linalg.norm(q.n_W, axis=-1), 1.0)
    assert np.all(q.signed_distance_m[len(far) :] < -0.1)  # deep inside the box
    if outside == "free":
        np.testing.assert_allclose(q.signed_distance_m[0], 1e6, rtol=1e-5)
    if outside == "occupied":
        assert q.signed_distance_m[0] < -0.9e6


@pytest.mark.parametrize("fill", [False, True])
def test_grid_without_surface_is_finite(fill):
    grid = VoxelGrid(np.full((4, 5, 6), fill), np.zeros(3), H)
    q = grid.query(np.array([[0.05, 0.05, 0.05], [10.0, -3.0, 2.0]]))
    assert np.all(np.isfinite(q.signed_distance_m)) and np.all(np.isfinite(q.x_W))
    assert np.all((q.signed_distance_m < 0) == fill)


def test_shapes_of_a_query():
    grid = VoxelGrid(voxelise(sphere_sdf), ORIGIN, H)
    p = band_points(sphere_sdf, 300 * 4, seed=5).reshape(300, 4, 3)
    q = grid.query(p)
    assert isinstance(q, SurfaceQuery)
    assert q.x_W.shape == q.n_W.shape == q.v_W.shape == q.a_W.shape == (300, 4, 3)
    assert q.signed_distance_m.shape == q.shape == (300, 4)
    np.testing.assert_allclose(q.signed_distance_m[7, 2], grid.signed_distance(p[7, 2]))
    assert grid.query(p[0, 0]).signed_distance_m.shape == ()
    assert grid.query(np.zeros((0, 3))).x_W.shape == (0, 3)
    assert grid.signed_distance_and_gradient(p)[1].shape == (300, 4, 3)


# ---- bad inputs --------------------------------------------------------------------------------
GOOD = dict(occupancy=np.zeros((4, 4, 4), bool), origin_m=np.zeros(3), voxel_size_m=0.02)


@pytest.mark.parametrize(
    "override, match",
    [
        ({"occupancy": np.zeros((4, 4), bool)}, "3-D"),
        ({"occupancy": np.zeros((4, 4, 4, 1), bool)}, "3-D"),
        ({"occupancy": np.zeros((4, 0, 4), bool)}, "at least one cell"),
        ({"occupancy": np.zeros((4, 4, 4))}, "bool or integer"),
        ({"origin_m": np.zeros(2)}, "origin_m"),
        ({"origin_m": np.zeros((1, 3))}, "origin_m"),
        ({"origin_m": np.array([0.0, np.nan, 0.0])}, "origin_m"),
        ({"voxel_size_m": 0.0}, "voxel_size_m"),
        ({"voxel_size_m": -0.02}, "voxel_size_m"),
        ({"voxel_size_m": np.nan}, "voxel_size_m"),
        ({"voxel_size_m": np.array([0.02, 0.02])}, "voxel_size_m"),
        ({"voxel_size_m": "0.02"}, "voxel_size_m"),
        ({"outside": "wall"}, "outside"),
        ({"pad_voxels": 1}, "pad_voxels"),
        ({"smoothing_voxels": -1.0}, "smoothing_voxels"),
        ({"refine_steps": -1}, "refine_steps"),
    ],
)
def test_bad_construction_raises(override, match):
    with pytest.raises(ValueError, match=match):
        VoxelGrid(**{**GOOD, **override})


@pytest.mark.parametrize(
    "points, match",
    [
        (np.zeros((5, 2)), r"\(\.\.\., 3\)"),
        (np.array([0.0, np.inf, 0.0]), "finite"),
        (np.array([[np.nan, 0.0, 0.0]]), "finite"),
    ],
)
def test_bad_points_raise(points, match):
    grid = VoxelGrid(**GOOD)
    with pytest.raises(ValueError, match=match):
        grid.query(points)
