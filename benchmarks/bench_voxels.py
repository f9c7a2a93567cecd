"""Scene signed-distance queries: 12,000 points (300 frames × 40 points) on a TRUMANS-size grid.

Grid: 300×100×400 cells of 0.02 m (axis 1 up, as TRUMANS stores it), a one-voxel floor layer,
a wall, a bed-sized block, a sofa, and a table with a one-voxel top and one-voxel legs.

Ours: ``VoxelGrid.query`` — φ, analytic ∇φ, normal and nearest point (first-order projection plus
up to two refinement steps), i.e. two to three tricubic B-spline evaluations with gradient.
Baseline (same run, same field): the way one would get φ and ∇φ from SciPy —
``map_coordinates(order=3, prefilter=False)`` (the same B-spline) for φ plus a central difference
per axis (7 calls), then the same normal/projection arithmetic with one projection step, no
refinement. A second, cheaper reference is trilinear φ alone (``map_coordinates(order=1)``; no
gradient, not C¹). Construction time is reported on its own (EDTs + smoothing + thin features).
"""

from __future__ import annotations

import time

import numpy as np
from scipy import ndimage

from benchmarks.timing import best_time
from forcelabel.geometry.voxels import VoxelGrid

ORIGIN_M = np.array([-3.0, 0.0, -4.0])  # TRUMANS scene_grid min corner (y up)
H_M = 0.02
FD_STEP_M = 1e-4  # central-difference step of the baseline (m); ∇φ error O(step²·φ''')


def trumans_like_occupancy(shape=(300, 100, 400)) -> np.ndarray:
    """(300, 100, 400) bool: floor layer, wall, bed, sofa, table (top and legs one voxel)."""
    occ = np.zeros(shape, bool)
    occ[:, 0, :] = True  # floor layer, y-index 0
    occ[:, 1:, :3] = True  # wall along z = −4 m
    occ[20:120, 1:25, 40:140] = True  # bed, 2 × 2 × 0.5 m
    occ[180:280, 1:22, 200:245] = True  # sofa seat
    occ[180:280, 22:45, 240:245] = True  # sofa back
    occ[150:210, 37, 300:360] = True  # table top, 1 voxel
    for i, k in [(151, 301), (208, 301), (151, 358), (208, 358)]:
        occ[i, 1:37, k] = True  # table legs, 1 voxel
    return occ


def query_points(grid: VoxelGrid, frames: int = 300, points: int = 40, seed: int = 0):
    """(frames, points, 3) m: body-like points in the room, 0–1.8 m above the floor, half of
    them within 5 cm of a surface (found by rejection on the grid's own φ)."""
    rng = np.random.default_rng(seed)
    lo, hi = np.array([-2.9, 0.0, -3.9]), np.array([2.9, 1.8, 3.9])
    cand = rng.uniform(lo, hi, size=(20 * frames * points, 3))
    near = cand[np.abs(grid.signed_distance(cand)) < 0.05][: frames * points // 2]
    anywhere = cand[: frames * points - len(near)]
    p = np.concatenate([near, anywhere])
    return p[rng.permutation(len(p))].reshape(frames, points, 3)


def _baseline(field: np.ndarray, grid: VoxelGrid, p: np.ndarray):
    """φ by SciPy's B-spline, ∇φ by central differences, one projection step."""
    flat = p.reshape(-1, 3)
    offset = grid.pad_voxels - 0.5  # index of a point in the padded field

    def phi(x):
        u = ((x - grid.origin_m) / H_M + offset).T
        return ndimage.map_coordinates(field, u, order=3, prefilter=False, mode="nearest")

    value = phi(flat)
    grad = np.stack(
        [(phi(flat + e) - phi(flat - e)) / (2 * FD_STEP_M) for e in np.eye(3) * FD_STEP_M],
        axis=-1,
    )
    n = grad / np.maximum(np.linalg.norm(grad, axis=-1, keepdims=True), 1e-12)
    return flat - value[:, None] * n, n, value


def _trilinear(field, grid, p):
    u = ((p.reshape(-1, 3) - grid.origin_m) / H_M + grid.pad_voxels - 0.5).T
    return ndimage.map_coordinates(field, u, order=1, mode="nearest")


def run(quick: bool = False) -> list[dict]:
    occ = trumans_like_occupancy()
    t0 = time.perf_counter()
    grid = VoxelGrid(occ, ORIGIN_M, H_M)
    t_build = time.perf_counter() - t0
    p = query_points(grid)
    n_points = p.shape[0] * p.shape[1]
    field = grid.field_m
    repeats = 3 if quick else 10
    t_ours, q = best_time(lambda: grid.query(p), repeats)
    t_grad, _ = best_time(lambda: grid.signed_distance_and_gradient(p), repeats)
    t_base, (x_b, n_b, phi_b) = best_time(lambda: _baseline(field, grid, p), repeats)
    t_lin, _ = best_time(lambda: _trilinear(field, grid, p), repeats)
    # Same interpolant: the baseline's φ must equal ours, its FD normals agree to O(step²).
    assert np.allclose(q.signed_distance_m.reshape(-1), phi_b, atol=1e-6), "φ differs"
    assert np.allclose(q.n_W.reshape(-1, 3), n_b, atol=1e-3), "normals differ"
    return [
        {
            "name": "scene SDF query (φ, ∇φ, n, x), 300×40 pts",
            "value": n_points / t_ours,
            "unit": "points/s/core",
            "baseline": "map_coordinates(order=3) + central-diff ∇φ",
            "baseline_value": n_points / t_base,
            "ratio_vs_baseline": t_base / t_ours,
        },
        {
            "name": "scene SDF φ + analytic ∇φ only",
            "value": n_points / t_grad,
            "unit": "points/s/core",
            "baseline": "trilinear φ only (order=1, no ∇φ)",
            "baseline_value": n_points / t_lin,
            "ratio_vs_baseline": t_lin / t_grad,
        },
        {
            "name": "scene SDF construction, 300×100×400",
            "value": 1e3 * t_build,
            "unit": "ms",
        },
    ]


if __name__ == "__main__":
    for row in run():
        print(row)
