"""Exact nearest points, signs and normals of triangle meshes; moving meshes; scenes; ground.

References are independent of the code under test: nearest points by brute force over every
face with a different algorithm (project onto the plane, else the nearest of the three edge
segments), inside/outside by the generalized winding number (solid angles, van Oosterom &
Strackee), and material-point motion by central differences of ``s·R(t)·x_O + trans(t)``.
"""

from __future__ import annotations

import pickle

import numpy as np
import pytest
import trimesh

from forcelabel.geometry.ground import GroundPlane
from forcelabel.geometry.mesh import TriangleMesh, clear_cache
from forcelabel.geometry.moving import MovingRigidMesh
from forcelabel.geometry.scene import Scene
from forcelabel.geometry.surface import SurfaceQuery
from tests.helpers import make_sequence

# Exactness required of the nearest point: far above float64 rounding on metre-sized meshes
# (~1e-16 m), far below anything physical.
EXACT_M = 1e-9
# Unit vectors and rigid transforms: a few ulps of rounding per operation.
ROUND = 1e-12
# Central differences with step H_S of smooth trajectories whose derivatives are O(1–10):
# truncation ≈ H²/6 · |x'''| ≈ 1e-6 (velocity), ≈ H²/12 · |x''''| ≈ 1e-6 (acceleration);
# rounding in the second difference ≈ eps·|x|/H² ≈ 2e-10.
H_S = 1e-3
FD_TOL = 2e-5


# ---------------------------------------------------------------------------------------------
# meshes and independent references
# ---------------------------------------------------------------------------------------------


def unit_cube() -> trimesh.Trimesh:
    """The cube [0, 1]³."""
    return trimesh.creation.box(extents=(1.0, 1.0, 1.0)).apply_translation((0.5, 0.5, 0.5))


MESHES = {
    "unit_cube": unit_cube,
    "icosphere": lambda: trimesh.creation.icosphere(subdivisions=2, radius=0.4),
    "torus": lambda: trimesh.creation.torus(0.3, 0.1, major_sections=24, minor_sections=12),
    "annulus": lambda: trimesh.creation.annulus(r_min=0.15, r_max=0.4, height=0.2, sections=16),
    "cone": lambda: trimesh.creation.cone(radius=0.1, height=0.6, sections=12),
}


def _segment_closest(p, a, b):
    ab = b - a
    t = np.clip(np.einsum("...i,...i", p - a, ab) / np.einsum("...i,...i", ab, ab), 0.0, 1.0)
    return a + t[..., None] * ab


def brute_force_distance(P: np.ndarray, V: np.ndarray, F: np.ndarray) -> np.ndarray:
    """(N,) m, distance of each point to the nearest of all faces (projection / edge segments)."""
    P = P[:, None, :]
    a, b, c = (V[F[:, k]][None] for k in range(3))
    n = np.cross(b - a, c - a)
    n = n / np.linalg.norm(n, axis=-1, keepdims=True)
    proj = P - np.einsum("...i,...i", P - a, n)[..., None] * n
    # inside test of the projection: same orientation of the three sub-triangles
    s1 = np.einsum("...i,...i", np.cross(b - a, proj - a), n)
    s2 = np.einsum("...i,...i", np.cross(c - b, proj - b), n)
    s3 = np.einsum("...i,...i", np.cross(a - c, proj - c), n)
    inside = (s1 >= 0) & (s2 >= 0) & (s3 >= 0)
    d_edge = np.min(
        [
            np.linalg.norm(P - _segment_closest(P, u, v), axis=-1)
            for u, v in ((a, b), (b, c), (c, a))
        ],
        axis=0,
    )
    d_plane = np.linalg.norm(P - proj, axis=-1)
    return np.where(inside, np.minimum(d_plane, d_edge), d_edge).min(axis=1)


def winding_number(P: np.ndarray, V: np.ndarray, F: np.ndarray) -> np.ndarray:
    """(N,) generalized winding number: 1 inside a closed outward mesh, 0 outside."""
    a, b, c = (V[F[:, k]][None] - P[:, None] for k in range(3))
    la, lb, lc = (np.linalg.norm(x, axis=-1) for x in (a, b, c))
    det = np.einsum("...i,...i", a, np.cross(b, c))
    dot = lambda u, v: np.einsum("...i,...i", u, v)  # noqa: E731
    den = la * lb * lc + lc * dot(a, b) + la * dot(b, c) + lb * dot(a, c)
    return np.arctan2(det, den).sum(axis=1) / (2.0 * np.pi)


def sample_points(m: trimesh.Trimesh, seed: int) -> np.ndarray:
    """Points near faces, edges and vertices (±1 mm .. ±3 cm) and far (out to 3× the size)."""
    rng = np.random.default_rng(seed)
    V = m.vertices
    size = np.ptp(V, axis=0).max()
    lo, hi = V.min(axis=0) - size, V.max(axis=0) + size
    edges = V[m.edges_unique]
    near_edges = edges[:, 0] + rng.uniform(0, 1, (len(edges), 1)) * (edges[:, 1] - edges[:, 0])
    near_faces = trimesh.sample.sample_surface(m, 300, seed=seed)[0]
    parts = [
        rng.uniform(lo, hi, (300, 3)),
        near_faces + rng.normal(0, 0.01, near_faces.shape),
        near_edges + rng.normal(0, 1e-3, near_edges.shape),
        V + rng.normal(0, 1e-3, V.shape),
        V + rng.normal(0, 0.03, V.shape),
    ]
    return np.concatenate(parts)


# ---------------------------------------------------------------------------------------------
# sign convention pin
# ---------------------------------------------------------------------------------------------


@pytest.mark.parametrize("backend", ["fcl", "numpy"])
def test_unit_cube_sign_convention(backend):
    m = unit_cube()
    mesh = TriangleMesh(m.vertices, m.faces, backend=backend)
    q = mesh.query(np.array([[0.5, 0.5, 0.5], [2.0, 0.5, 0.5]]))
    # centre: inside, 0.5 from every face (negative = penetrating)
    assert q.signed_distance_m[0] == pytest.approx(-0.5, abs=ROUND)
    # (2, .5, .5): outside, 1 m beyond the face x = 1, nearest point on it, normal +x
    assert q.signed_distance_m[1] == pytest.approx(1.0, abs=ROUND)
    np.testing.assert_allclose(q.x_W[1], [1.0, 0.5, 0.5], atol=ROUND)
    np.testing.assert_allclose(q.n_W[1], [1.0, 0.0, 0.0], atol=ROUND)
    np.testing.assert_array_equal(q.v_W, 0.0)
    np.testing.assert_array_equal(q.a_W, 0.0)


def test_inside_point_normal_points_out():
    m = unit_cube()
    q = TriangleMesh(m.vertices, m.faces).query(np.array([0.9, 0.5, 0.45]))
    assert q.signed_distance_m == pytest.approx(-0.1, abs=ROUND)
    np.testing.assert_allclose(q.n_W, [1.0, 0.0, 0.0], atol=ROUND)


# ---------------------------------------------------------------------------------------------
# exact nearest points and signs
# ---------------------------------------------------------------------------------------------


@pytest.mark.parametrize("backend", ["fcl", "numpy"])
@pytest.mark.parametrize("name", sorted(MESHES))
def test_nearest_point_matches_brute_force(name, backend):
    m = MESHES[name]()
    P = sample_points(m, seed=1)
    mesh = TriangleMesh(m.vertices, m.faces, backend=backend)
    hit = mesh.nearest(P)
    d_ref = brute_force_distance(P, m.vertices, m.faces)
    assert np.abs(hit.distance_m - d_ref).max() < EXACT_M
    # x is the nearest point at that distance, and lies on the face reported
    np.testing.assert_allclose(np.linalg.norm(P - hit.x, axis=1), hit.distance_m, atol=ROUND)
    for i in range(50):
        d_face = brute_force_distance(hit.x[i : i + 1], m.vertices, m.faces[hit.face[i]][None])
        assert d_face[0] < EXACT_M


@pytest.mark.parametrize("name", sorted(MESHES))
def test_sign_matches_winding_number(name):
    m = MESHES[name]()
    assert m.is_watertight and m.is_winding_consistent and m.volume > 0
    P = sample_points(m, seed=2)
    q = TriangleMesh(m.vertices, m.faces).query(P)
    inside = winding_number(P, m.vertices, m.faces) > 0.5
    assert (q.signed_distance_m < 0).sum() > 20  # both sides exercised
    np.testing.assert_array_equal(q.signed_distance_m < 0, inside)


def feature_points(m: trimesh.Trimesh, seed: int, num_dirs: int = 6) -> np.ndarray:
    """Points 1e-4 m and 1e-2 m from every vertex and edge midpoint in random directions, and
    1e-3 m from every vertex along random positive (and negative) combinations of its incident
    face normals — inside its normal cone, where the vertex itself is the nearest feature."""
    rng = np.random.default_rng(seed)
    feats = np.concatenate([m.vertices, m.vertices[m.edges_unique].mean(axis=1)])
    dirs = rng.normal(size=(num_dirs, *feats.shape))
    dirs /= np.linalg.norm(dirs, axis=-1, keepdims=True)
    radius = np.where(np.arange(num_dirs) % 2 == 0, 1e-4, 1e-2)[:, None, None]
    cone = []
    for v, faces in enumerate(m.vertex_faces):
        normals = m.face_normals[faces[faces >= 0]]
        w = rng.dirichlet(np.ones(len(normals)), size=num_dirs)
        d = w @ normals
        d /= np.linalg.norm(d, axis=1, keepdims=True)
        cone.append(m.vertices[v] + 1e-3 * np.concatenate([d, -d]))
    return np.concatenate([(feats[None] + radius * dirs).reshape(-1, 3), *cone])


@pytest.mark.parametrize("name", ["torus", "annulus", "cone"])
def test_sign_at_edges_and_vertices(name):
    """Around every vertex and edge of meshes with saddle vertices, concave edges and a sharp
    apex (where a single incident face normal gives the wrong side), the sign agrees with the
    winding number."""
    m = MESHES[name]()
    P = feature_points(m, seed=3, num_dirs=4)
    hit = TriangleMesh(m.vertices, m.faces).nearest(P)
    assert (hit.feature == 2).sum() >= 30 and (hit.feature == 1).sum() >= 30
    inside = winding_number(P, m.vertices, m.faces) > 0.5
    np.testing.assert_array_equal(hit.signed_distance_m < 0, inside)


def test_pseudo_normals_are_angle_weighted():
    """Vertex features use trimesh's angle-weighted vertex normal (Thürrner & Wüthrich), edges
    the normalised sum of their two face normals, faces the face normal."""
    m = MESHES["torus"]()
    hit = TriangleMesh(m.vertices, m.faces).nearest(feature_points(m, seed=9))
    F = m.faces[hit.face]
    vert = hit.feature == 2
    v_id = F[vert, np.argmax(hit.bary[vert], axis=1)]
    np.testing.assert_allclose(hit.pseudo_normal[vert], m.vertex_normals[v_id], atol=ROUND)
    edge_normal = {}
    for (f0, f1), e in zip(m.face_adjacency, m.face_adjacency_edges):
        s = m.face_normals[f0] + m.face_normals[f1]
        edge_normal[tuple(sorted(e))] = s / np.linalg.norm(s)
    edge = np.flatnonzero(hit.feature == 1)
    for i in edge:
        e = tuple(sorted(m.faces[hit.face[i]][hit.bary[i] > 0.5e-10]))
        np.testing.assert_allclose(hit.pseudo_normal[i], edge_normal[e], atol=ROUND)
    face = hit.feature == 0
    np.testing.assert_allclose(hit.pseudo_normal[face], m.face_normals[hit.face[face]], atol=ROUND)


def test_fcl_answers_that_are_unusable_fall_back_to_the_exact_search(monkeypatch):
    import fcl

    m = MESHES["icosphere"]()
    P = sample_points(m, seed=10)
    good = TriangleMesh(m.vertices, m.faces, backend="numpy").nearest(P)
    real = fcl.distance

    def broken(o1, o2, request, result):
        d = real(o1, o2, request, result)
        result.b1 = -1 if d < 0.05 else 0  # no face, or a wrong face
        return d

    monkeypatch.setattr(fcl, "distance", broken)
    hit = TriangleMesh(m.vertices, m.faces, backend="fcl").nearest(P)
    np.testing.assert_allclose(hit.distance_m, good.distance_m, atol=EXACT_M)


def test_backends_agree_on_larger_mesh():
    m = trimesh.creation.torus(0.3, 0.1, major_sections=60, minor_sections=30)
    P = sample_points(m, seed=4)
    a = TriangleMesh(m.vertices, m.faces, backend="fcl").query(P)
    b = TriangleMesh(m.vertices, m.faces, backend="numpy").query(P)
    assert np.abs(a.signed_distance_m - b.signed_distance_m).max() < EXACT_M
    np.testing.assert_allclose(a.x_W, b.x_W, atol=1e-6)  # distance ties may pick other faces


def test_points_on_the_surface():
    """Vertices, edge midpoints and face centres themselves (fcl reports a collision there)."""
    m = MESHES["icosphere"]()
    P = np.concatenate([m.vertices, m.vertices[m.edges_unique].mean(1), m.triangles_center])
    for backend in ("fcl", "numpy"):
        q = TriangleMesh(m.vertices, m.faces, backend=backend).query(P)
        assert np.abs(q.signed_distance_m).max() < EXACT_M
        np.testing.assert_allclose(q.x_W, P, atol=EXACT_M)
        np.testing.assert_allclose(np.linalg.norm(q.n_W, axis=1), 1.0, atol=ROUND)
        assert (np.einsum("ij,ij->i", q.n_W, P) > 0).all()  # outward on a sphere


def test_unwelded_mesh_gets_the_same_signs():
    """Per-face vertices (no shared indices): pseudo-normals still see the adjacency."""
    m = MESHES["cone"]()
    V = m.vertices[m.faces].reshape(-1, 3)
    F = np.arange(len(V)).reshape(-1, 3)
    P = feature_points(m, seed=5)
    a = TriangleMesh(m.vertices, m.faces).query(P)
    b = TriangleMesh(V, F).query(P)
    np.testing.assert_allclose(b.signed_distance_m, a.signed_distance_m, atol=EXACT_M)


# ---------------------------------------------------------------------------------------------
# normals
# ---------------------------------------------------------------------------------------------


@pytest.mark.parametrize("name", sorted(MESHES))
def test_normals_unit_and_outward(name):
    m = MESHES[name]()
    mesh = TriangleMesh(m.vertices, m.faces)
    P = sample_points(m, seed=6)
    q = mesh.query(P)
    np.testing.assert_allclose(np.linalg.norm(q.n_W, axis=1), 1.0, atol=ROUND)
    # beyond the blend shell the normal is the unit vector from the surface, flipped inside
    far = np.abs(q.signed_distance_m) > mesh.normal_blend_m
    u = (P - q.x_W) / q.signed_distance_m[:, None]
    np.testing.assert_allclose(q.n_W[far], u[far], atol=1e-9)
    # outward: from x, a step along n towards an outside point stays outside; a step against n
    # towards an inside point stays inside
    step = 1e-5 * np.sign(q.signed_distance_m[far])[:, None]
    w = winding_number(q.x_W[far] + step * q.n_W[far], m.vertices, m.faces)
    np.testing.assert_array_equal(w > 0.5, q.signed_distance_m[far] < 0)


def test_normal_equals_face_normal_in_face_regions():
    m = unit_cube()
    mesh = TriangleMesh(m.vertices, m.faces)
    pts = np.array([[0.3, 0.6, 1.0 + d] for d in (0.2, 1e-3, 1e-5, 0.0, -1e-5, -1e-3, -0.2)])
    q = mesh.query(pts)
    np.testing.assert_allclose(q.n_W, np.tile([0.0, 0.0, 1.0], (len(pts), 1)), atol=ROUND)


def test_normal_is_continuous_around_a_convex_edge():
    """Sweep around the cube edge x = y = 1 at radius 1 cm: the normal turns smoothly from +x to
    +y (max step between neighbours ≈ the sweep step), not in one jump."""
    m = unit_cube()
    mesh = TriangleMesh(m.vertices, m.faces)
    ang = np.linspace(-0.3, np.pi / 2 + 0.3, 400)
    pts = np.stack([1 + 0.01 * np.cos(ang), 1 + 0.01 * np.sin(ang), np.full_like(ang, 0.4)], 1)
    n = mesh.query(pts).n_W
    np.testing.assert_allclose(n[0], [1, 0, 0], atol=ROUND)
    np.testing.assert_allclose(n[-1], [0, 1, 0], atol=ROUND)
    step = np.linalg.norm(np.diff(n, axis=0), axis=1)
    assert step.max() < 2.0 * (ang[1] - ang[0])
    # on the edge itself: the edge pseudo-normal
    q = mesh.query(np.array([1.0, 1.0, 0.4]))
    np.testing.assert_allclose(q.n_W, [2**-0.5, 2**-0.5, 0.0], atol=ROUND)


# ---------------------------------------------------------------------------------------------
# degenerate faces, validation, cache, pickling
# ---------------------------------------------------------------------------------------------


def test_degenerate_faces_are_masked_not_zero():
    m = unit_cube()
    V = np.concatenate([m.vertices, [[0.2, 0.2, 0.2], [0.4, 0.4, 0.4], [0.6, 0.6, 0.6]]])
    n0 = len(m.vertices)
    F = np.concatenate([m.faces, [[n0, n0 + 1, n0 + 2], [0, 0, 1]]])  # collinear, repeated
    mesh = TriangleMesh(V, F)
    expected = np.r_[np.ones(len(m.faces), bool), False, False]
    np.testing.assert_array_equal(mesh.valid_faces, expected)
    assert np.isnan(mesh.face_normals[~expected]).all()
    assert np.isnan(mesh.face_areas_m2[~expected]).all()
    np.testing.assert_allclose(mesh.face_areas_m2[expected].sum(), 6.0, atol=ROUND)
    # the degenerate segment inside the cube is not a surface: the query ignores it
    P = np.array([[0.4, 0.4, 0.4], [0.5, 0.5, 0.5], [2.0, 0.5, 0.5]])
    hit = mesh.nearest(P)
    assert mesh.valid_faces[hit.face].all()
    np.testing.assert_allclose(hit.signed_distance_m, [-0.4, -0.5, 1.0], atol=ROUND)


def test_all_degenerate_and_bad_inputs_raise():
    with pytest.raises(ValueError, match="degenerate"):
        TriangleMesh(np.array([[0, 0, 0], [1, 0, 0], [2, 0, 0.0]]), np.array([[0, 1, 2]]))
    with pytest.raises(ValueError, match="index"):
        TriangleMesh(np.eye(3), np.array([[0, 1, 3]]))
    with pytest.raises(ValueError, match="non-finite"):
        TriangleMesh(np.array([[0, 0, 0], [1, 0, 0], [0, np.nan, 0]]), np.array([[0, 1, 2]]))
    mesh = TriangleMesh(np.eye(3), np.array([[0, 1, 2]]))
    with pytest.raises(ValueError, match="non-finite"):
        mesh.query(np.array([np.inf, 0, 0]))


def test_query_shapes():
    m = unit_cube()
    mesh = TriangleMesh(m.vertices, m.faces)
    q = mesh.query(np.random.default_rng(0).uniform(-1, 2, (5, 4, 3)))
    assert q.shape == (5, 4)
    assert q.x_W.shape == q.n_W.shape == q.v_W.shape == q.a_W.shape == (5, 4, 3)
    assert mesh.query(np.zeros((0, 3))).shape == (0,)
    assert mesh.query(np.array([2.0, 0.5, 0.5])).shape == ()


def test_cache_returns_the_same_bvh():
    clear_cache()
    m = MESHES["icosphere"]()
    a = TriangleMesh.cached(m.vertices, m.faces)
    b = TriangleMesh.cached(m.vertices.copy(), np.array(m.faces, dtype=np.int32))
    assert a is b and a.bvh is b.bvh
    moved = m.vertices + 1e-9
    c = TriangleMesh.cached(moved, m.faces)
    assert c is not a and c.bvh is not a.bvh


def test_pickle_round_trip_rebuilds_the_bvh():
    m = MESHES["torus"]()
    mesh = TriangleMesh(m.vertices, m.faces)
    P = sample_points(m, seed=7)
    q0 = mesh.query(P)
    clone = pickle.loads(pickle.dumps(mesh))
    q1 = clone.query(P)
    np.testing.assert_array_equal(q1.signed_distance_m, q0.signed_distance_m)


# ---------------------------------------------------------------------------------------------
# moving mesh
# ---------------------------------------------------------------------------------------------


def _rodrigues(k, theta):
    K = np.array([[0, -k[2], k[1]], [k[2], 0, -k[0]], [-k[1], k[0], 0]])
    return np.eye(3) + np.sin(theta) * K + (1 - np.cos(theta)) * K @ K


KA = np.array([0.0, 0.0, 1.0])
KB = np.array([1.0, 2.0, 2.0]) / 3.0
SCALE = 1.3


def _pose(t):
    """R = Exp(θa k_a) Exp(θb k_b) and trans, analytic ω, ω̇, v, a (world)."""
    ta, dta, ddta = 0.7 * np.sin(2 * t), 1.4 * np.cos(2 * t), -2.8 * np.sin(2 * t)
    tb, dtb, ddtb = 0.5 * t**2, 1.0 * t, 1.0
    Ra, Rb = _rodrigues(KA, ta), _rodrigues(KB, tb)
    kb_W = Ra @ KB
    w = dta * KA + dtb * kb_W
    dw = ddta * KA + ddtb * kb_W + dtb * dta * np.cross(KA, kb_W)
    trans = np.array([np.sin(t), 0.3 * t**2, 0.2 * np.cos(3 * t)])
    v = np.array([np.cos(t), 0.6 * t, -0.6 * np.sin(3 * t)])
    a = np.array([-np.sin(t), 0.6, -1.8 * np.cos(3 * t)])
    return Ra @ Rb, trans, w, dw, v, a


def _moving(times):
    m = unit_cube()
    poses = [_pose(t) for t in times]
    R, tr, w, dw, v, a = (np.array([p[i] for p in poses]) for i in range(6))
    mesh = TriangleMesh(m.vertices, m.faces)
    return MovingRigidMesh(mesh, R, tr, np.full(len(times), SCALE), v, w, a, dw)


def test_moving_material_point_velocity_and_acceleration_match_finite_differences():
    times = np.array([0.1, 0.8, 1.7])
    obj = _moving(times)
    # material points in O on three faces of the cube, queried from 1 cm outside
    x_O = np.array([[0.3, 0.6, 1.0], [0.0, 0.2, 0.7], [0.45, 1.0, 0.15]])
    n_O = np.array([[0, 0, 1.0], [-1.0, 0, 0], [0, 1.0, 0]])

    def world(t):
        R, tr = _pose(t)[:2]
        return SCALE * x_O @ R.T + tr

    pts = np.array([world(t) + 0.01 * n_O @ _pose(t)[0].T for t in times])  # (T, C, 3)
    q = obj.query(pts)
    for i, t in enumerate(times):
        np.testing.assert_allclose(q.x_W[i], world(t), atol=ROUND)
        np.testing.assert_allclose(q.n_W[i], n_O @ _pose(t)[0].T, atol=ROUND)
        np.testing.assert_allclose(q.signed_distance_m[i], 0.01, atol=ROUND)
        v_fd = (world(t + H_S) - world(t - H_S)) / (2 * H_S)
        a_fd = (world(t + H_S) - 2 * world(t) + world(t - H_S)) / H_S**2
        np.testing.assert_allclose(q.v_W[i], v_fd, atol=FD_TOL)
        np.testing.assert_allclose(q.a_W[i], a_fd, atol=FD_TOL)


def test_moving_query_is_the_static_query_transformed():
    times = np.linspace(0.0, 2.0, 7)
    obj = _moving(times)
    rng = np.random.default_rng(8)
    p_O = rng.uniform(-0.5, 1.5, (len(times), 20, 3))
    pts = SCALE * np.einsum("tij,tcj->tci", obj.rot, p_O) + obj.trans_m[:, None]
    q = obj.query(pts)
    ref = obj.mesh.query(p_O)
    assert q.shape == (len(times), 20)
    np.testing.assert_allclose(q.signed_distance_m, SCALE * ref.signed_distance_m, atol=ROUND)
    np.testing.assert_allclose(
        q.x_W,
        SCALE * np.einsum("tij,tcj->tci", obj.rot, ref.x_W) + obj.trans_m[:, None],
        atol=ROUND,
    )
    np.testing.assert_allclose(q.n_W, np.einsum("tij,tcj->tci", obj.rot, ref.n_W), atol=ROUND)


def test_moving_mesh_rejects_bad_shapes():
    obj = _moving(np.array([0.0, 1.0]))
    with pytest.raises(ValueError, match="points_W"):
        obj.query(np.zeros((3, 4, 3)))
    with pytest.raises(ValueError, match="scale"):
        MovingRigidMesh(obj.mesh, obj.rot, obj.trans_m, np.zeros(2), *[obj.v_W] * 4)


# ---------------------------------------------------------------------------------------------
# ground and scene
# ---------------------------------------------------------------------------------------------


def test_ground_plane():
    g = GroundPlane(0.25)
    p = np.array([[[1.0, -2.0, 0.75], [0.5, 0.5, 0.0]]])
    q = g.query(p)
    assert q.shape == (1, 2)
    np.testing.assert_allclose(q.signed_distance_m, [[0.5, -0.25]])
    np.testing.assert_allclose(q.x_W, [[[1.0, -2.0, 0.25], [0.5, 0.5, 0.25]]])
    np.testing.assert_array_equal(q.n_W, np.broadcast_to([0.0, 0.0, 1.0], (1, 2, 3)))
    np.testing.assert_array_equal(q.v_W, 0.0)
    np.testing.assert_array_equal(q.a_W, 0.0)


def _table():
    """A 1 m cube standing on blocks: occupies [2, 3] × [0, 1] × [0.5, 1.5]."""
    m = unit_cube()
    return TriangleMesh(m.vertices + [2.0, 0.0, 0.5], m.faces)


def test_scene_picks_the_nearest_surface():
    ground, table = GroundPlane(0.0), _table()
    scene = Scene([ground, table])
    P = np.array(
        [
            [0.0, 0.0, 0.1],  # far from the table: ground
            [2.5, 0.5, 1.6],  # above the table top: table
            [2.5, 0.5, 0.2],  # between ground (0.2) and table bottom (0.3): ground
            [2.5, 0.5, 0.25],  # 0.25 from the bottom and from the ground: tie → first (ground)
            [2.5, 0.5, 0.6],  # inside the table, 0.1 under its bottom: table
        ]
    )
    q = scene.query(P)
    qg, qt = ground.query(P), table.query(P)
    pick = np.array([0, 1, 0, 0, 1])
    for name in ("x_W", "n_W", "signed_distance_m", "v_W", "a_W"):
        want = np.where(
            (pick == 0).reshape(-1, *[1] * (getattr(qg, name).ndim - 1)),
            getattr(qg, name),
            getattr(qt, name),
        )
        np.testing.assert_array_equal(getattr(q, name), want)
    np.testing.assert_allclose(q.signed_distance_m, [0.1, 0.1, 0.2, 0.25, -0.1], atol=ROUND)


def test_scene_from_sequence():
    m = unit_cube()
    seq = make_sequence(30, scene_verts=m.vertices + [2.0, 0.0, 0.5], scene_faces=m.faces)
    scene = Scene.from_sequence(seq)
    assert len(scene) == 2 and isinstance(scene.surfaces[0], GroundPlane)
    assert isinstance(scene.surfaces[1], TriangleMesh)
    assert isinstance(scene.query(np.zeros((2, 3))), SurfaceQuery)
    no_ground = Scene.from_sequence(make_sequence(30, ground_z=np.nan))
    assert len(no_ground) == 0
    with pytest.raises(ValueError, match="no surface"):
        no_ground.query(np.zeros(3))
