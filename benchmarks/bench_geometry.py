"""Contact geometry of a 300-frame sequence with 40 candidate points (12,000 queries a surface).

Surfaces: a moving 10,000-face object (a bumpy torus, ``MovingRigidMesh``), a static
12,288-face scene mesh (a subdivided box, ``TriangleMesh``) and the ground plane, the latter
two as one ``Scene``. Points: per frame, 20 within ±3 cm of the object's surface (hands in
contact) and 20 at 5 cm – 1 m outside it (the rest of the body), the same points for the scene.

Ours: ``TriangleMesh(backend="fcl")`` — python-fcl's C++ BVH, one ``fcl.distance`` a point,
the face re-evaluated exactly in numpy. Baseline (the rejected backend, measured in the same
run): ``backend="numpy"`` — scipy ``cKDTree`` over face centroids with an exact certificate.
Both are exact; the run asserts they agree to 1e-9 m.
"""

from __future__ import annotations

import numpy as np
import trimesh

from benchmarks.timing import best_time
from forcelabel.geometry.ground import GroundPlane
from forcelabel.geometry.mesh import TriangleMesh
from forcelabel.geometry.moving import MovingRigidMesh
from forcelabel.geometry.scene import Scene

NUM_FRAMES = 300
NUM_POINTS = 40
FPS_HZ = 30.0
AGREEMENT_M = 1e-9


def _object_mesh() -> tuple[np.ndarray, np.ndarray]:
    """A 10,000-face closed torus with smooth bumps, object frame O, m."""
    m = trimesh.creation.torus(0.25, 0.08, major_sections=100, minor_sections=50)
    v = m.vertices
    bump = 1.0 + 0.08 * np.sin(7 * np.arctan2(v[:, 1], v[:, 0])) * np.cos(5 * v[:, 2] / 0.08)
    centre = np.c_[v[:, :2] / np.linalg.norm(v[:, :2], axis=1, keepdims=True) * 0.25, 0 * v[:, 2]]
    return centre + bump[:, None] * (v - centre), m.faces


def _scene_mesh() -> tuple[np.ndarray, np.ndarray]:
    """A 1.2 × 0.6 × 0.45 m block (a bench) subdivided to 12,288 faces, world W, m."""
    box = trimesh.creation.box(extents=(1.2, 0.6, 0.45))
    v, f = box.vertices, box.faces
    for _ in range(5):
        v, f = trimesh.remesh.subdivide(v, f)
    return v + [0.8, 0.0, 0.225], f


def _object_motion(T: int):
    """Smooth pose and analytic motion of the object frame, world W."""
    t = np.arange(T) / FPS_HZ
    yaw, dyaw, ddyaw = 0.8 * np.sin(t), 0.8 * np.cos(t), -0.8 * np.sin(t)
    c, s = np.cos(yaw), np.sin(yaw)
    rot = np.zeros((T, 3, 3))
    rot[:, 0, 0], rot[:, 0, 1], rot[:, 1, 0], rot[:, 1, 1], rot[:, 2, 2] = c, -s, s, c, 1.0
    trans = np.c_[0.3 * np.sin(0.5 * t), 0.2 * t / t[-1], 0.9 + 0.1 * np.sin(2 * t)]
    v = np.c_[0.15 * np.cos(0.5 * t), np.full(T, 0.2 / t[-1]), 0.2 * np.cos(2 * t)]
    a = np.c_[-0.075 * np.sin(0.5 * t), np.zeros(T), -0.4 * np.sin(2 * t)]
    z = np.zeros(T)
    return rot, trans, np.ones(T), v, np.c_[z, z, dyaw], a, np.c_[z, z, ddyaw]


def _points(verts_O, faces, rot, trans, rng) -> np.ndarray:
    """(T, C, 3) m, world: half near the object surface, half 5 cm – 1 m outside it."""
    T, C = rot.shape[0], NUM_POINTS
    mesh = trimesh.Trimesh(verts_O, faces, process=False)
    fi = rng.integers(0, len(faces), (T, C))
    bary = rng.dirichlet(np.ones(3), (T, C))
    x_O = np.einsum("tck,tckj->tcj", bary, verts_O[faces[fi]])
    offset = np.where(
        np.arange(C) < C // 2, rng.uniform(-0.03, 0.03, (T, C)), rng.uniform(0.05, 1.0, (T, C))
    )
    p_O = x_O + offset[..., None] * mesh.face_normals[fi]
    return np.einsum("tij,tcj->tci", rot, p_O) + trans[:, None]


def run(quick: bool = False) -> list[dict]:
    num_frames = 60 if quick else NUM_FRAMES
    repeats = 1 if quick else 3
    rng = np.random.default_rng(0)
    verts_O, faces_O = _object_mesh()
    verts_S, faces_S = _scene_mesh()
    motion = _object_motion(num_frames)
    points = _points(verts_O, faces_O, motion[0], motion[1], rng)
    n_queries = points.shape[0] * points.shape[1]

    rows = []
    answers = {}
    timings = {}
    for backend in ("fcl", "numpy"):
        obj = MovingRigidMesh(TriangleMesh(verts_O, faces_O, backend=backend), *motion)
        scene = Scene([GroundPlane(0.0), TriangleMesh(verts_S, faces_S, backend=backend)])
        obj.mesh.query(points[0])  # build the indices outside the timing (once per mesh)
        scene.query(points[0])
        t_obj, q_obj = best_time(lambda o=obj: o.query(points), repeats)
        t_scn, q_scn = best_time(lambda s=scene: s.query(points), repeats)
        timings[backend] = (t_obj, t_scn)
        answers[backend] = (q_obj, q_scn)
    for a, b in zip(answers["fcl"], answers["numpy"]):
        gap = np.abs(a.signed_distance_m - b.signed_distance_m).max()
        assert gap < AGREEMENT_M, f"backends disagree by {gap:.3g} m"

    (t_obj, t_scn), (b_obj, b_scn) = timings["fcl"], timings["numpy"]
    rows.append(
        {
            "name": "object mesh query (moving, 10k faces)",
            "value": n_queries / t_obj,
            "unit": "queries/s/core",
            "baseline": "numpy cKDTree backend",
            "baseline_value": n_queries / b_obj,
            "ratio_vs_baseline": b_obj / t_obj,
        }
    )
    rows.append(
        {
            "name": "scene query (ground + 12k-face mesh)",
            "value": n_queries / t_scn,
            "unit": "queries/s/core",
            "baseline": "numpy cKDTree backend",
            "baseline_value": n_queries / b_scn,
            "ratio_vs_baseline": b_scn / t_scn,
        }
    )
    rows.append(
        {
            "name": f"geometry of a {num_frames}-frame sequence",
            "value": num_frames / (t_obj + t_scn),
            "unit": "frames/s/core",
            "baseline": "numpy cKDTree backend",
            "baseline_value": num_frames / (b_obj + b_scn),
            "ratio_vs_baseline": (b_obj + b_scn) / (t_obj + t_scn),
        }
    )
    return rows


if __name__ == "__main__":
    for row in run():
        print(row)
