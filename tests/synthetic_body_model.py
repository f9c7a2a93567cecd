"""Small synthetic SMPL-family model files in the real ``.npz`` layout, built from closed meshes.

Keys and shapes follow ``shared/spec/datasets/body_model_files.md``: ``v_template`` (V,3),
``f`` (F,3) uint32, ``shapedirs`` (V,3,B), ``posedirs`` (V,3,P), ``J_regressor`` (J,V) dense,
``weights`` (V,J), ``kintree_table`` (2,J) with the root's parent the uint32 sentinel.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from forcelabel.skeleton import PARENTS
from pipelines.synthetic import NOMINAL_REST_JOINTS_M

ROOT_SENTINEL = 4294967295  # what SMPL's kintree_table stores as the root's parent


def smplx_parents() -> np.ndarray:
    """(55,) SMPL-X parents: body 0..21, jaw 22, eyes 23/24, left hand 25..39, right 40..54.

    Finger order per hand (as in SMPL-X): index, middle, pinky, ring, thumb; three joints each.
    """
    parents = list(PARENTS[:22]) + [15, 15, 15]
    for wrist in (20, 21):
        for _finger in range(5):
            base = len(parents)
            parents += [wrist, base, base + 1]
    return np.asarray(parents)


def smplh_parents() -> np.ndarray:
    """(52,) SMPL-H parents: body 0..21, left hand 22..36, right hand 37..51."""
    parents = list(PARENTS[:22])
    for wrist in (20, 21):
        for _finger in range(5):
            base = len(parents)
            parents += [wrist, base, base + 1]
    return np.asarray(parents)


def box_mesh(center: np.ndarray, dims: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Closed axis-aligned box, outward faces. Returns verts (8, 3) m, faces (12, 3)."""
    c, h = np.asarray(center, float), 0.5 * np.asarray(dims, float)
    signs = np.array([[x, y, z] for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)], float)
    verts = c + signs * h
    # vertex index = 4 * (x>0) + 2 * (y>0) + (z>0)
    faces = np.array([
        [0, 1, 3], [0, 3, 2],  # x = -
        [4, 6, 7], [4, 7, 5],  # x = +
        [0, 4, 5], [0, 5, 1],  # y = -
        [2, 3, 7], [2, 7, 6],  # y = +
        [0, 2, 6], [0, 6, 4],  # z = -
        [1, 5, 7], [1, 7, 3],  # z = +
    ])
    return verts, faces


def box_inertia(mass: float, dims: np.ndarray) -> np.ndarray:
    """Inertia (3, 3) kg·m² of a uniform box about its centre."""
    a, b, c = dims
    return mass / 12.0 * np.diag([b * b + c * c, a * a + c * c, a * a + b * b])


def cylinder_mesh(radius: float, levels: np.ndarray, n: int) -> tuple[np.ndarray, np.ndarray]:
    """Closed n-gonal prism along y, rings at heights ``levels`` (ascending), fan end caps.

    Ring k vertex i is at index ``2 + k n + i``: (r sin θ_i, levels[k], r cos θ_i); vertex 0 is
    the bottom centre, vertex 1 the top centre. Band k (between ring k and k+1), quad i:
    a = (k, i), b = (k, i+1), c = (k+1, i), d = (k+1, i+1), triangles (a, b, c) (two corners
    on ring k) and (b, d, c) (two corners on ring k+1), outward.
    """
    levels = np.asarray(levels, float)
    theta = 2 * np.pi * np.arange(n) / n
    rings = [np.stack([radius * np.sin(theta), np.full(n, y), radius * np.cos(theta)], 1)
             for y in levels]
    verts = np.concatenate([[[0.0, levels[0], 0.0], [0.0, levels[-1], 0.0]], *rings])

    def idx(k: int, i: int) -> int:
        return 2 + k * n + (i % n)

    faces = []
    for i in range(n):
        faces.append([0, idx(0, i + 1), idx(0, i)])  # bottom, normal -y
        faces.append([1, idx(len(levels) - 1, i), idx(len(levels) - 1, i + 1)])  # top, +y
    for k in range(len(levels) - 1):
        for i in range(n):
            a, b, c, d = idx(k, i), idx(k, i + 1), idx(k + 1, i), idx(k + 1, i + 1)
            faces.append([a, b, c])
            faces.append([b, d, c])
    return verts, np.asarray(faces)


def polygon_area(radius: float, n: int) -> float:
    """Area of the regular n-gon inscribed in a circle of ``radius``, m²."""
    return 0.5 * n * radius**2 * np.sin(2 * np.pi / n)


def regressor_for_points(
    verts: np.ndarray, groups: list[np.ndarray], targets: np.ndarray
) -> np.ndarray:
    """(J, V) regressor: row j is an affine combination of ``verts[groups[j]]`` equal to
    ``targets[j]``."""
    reg = np.zeros((len(groups), verts.shape[0]))
    for j, (g, t) in enumerate(zip(groups, targets, strict=True)):
        a = np.vstack([verts[g].T, np.ones(len(g))])
        w, *_ = np.linalg.lstsq(a, np.append(t, 1.0), rcond=None)
        reg[j, g] = w
    return reg


def model_arrays(
    verts: np.ndarray,
    faces: np.ndarray,
    weights: np.ndarray,
    j_regressor: np.ndarray,
    parents: np.ndarray,
    shapedirs: np.ndarray | None = None,
    num_betas: int = 10,
) -> dict[str, np.ndarray]:
    """The arrays of a model ``.npz`` (keys as in the real files)."""
    n_v, n_j = verts.shape[0], j_regressor.shape[0]
    if shapedirs is None:
        shapedirs = np.zeros((n_v, 3, num_betas))
    kintree = np.stack([np.asarray(parents, dtype=np.int64), np.arange(n_j)])
    kintree[0, 0] = ROOT_SENTINEL
    return {
        "v_template": np.asarray(verts, float),
        "f": np.asarray(faces, dtype=np.uint32),
        "shapedirs": shapedirs,
        "posedirs": np.zeros((n_v, 3, 9 * (n_j - 1))),
        "J_regressor": j_regressor,
        "weights": weights,
        "kintree_table": kintree,
    }


def write_model_npz(path: str | Path, arrays: dict[str, np.ndarray]) -> Path:
    """Write ``arrays`` as an uncompressed model ``.npz`` and return its path."""
    path = Path(path)
    np.savez(path, **arrays)
    return path


def nominal_joints(num_joints: int) -> np.ndarray:
    """(J, 3) m plausible rest joints: SMPL's nominal 24, extra joints near their parents."""
    parents = {24: np.asarray(PARENTS), 52: smplh_parents(), 55: smplx_parents()}[num_joints]
    joints = np.zeros((num_joints, 3))
    joints[:22] = NOMINAL_REST_JOINTS_M[:22]
    if num_joints == 24:
        joints[22:] = NOMINAL_REST_JOINTS_M[22:]
    rng = np.random.default_rng(7)
    for j in range(22, num_joints):
        if num_joints == 24:
            break
        joints[j] = joints[parents[j]] + rng.uniform(-0.03, 0.03, 3)
    return joints


def boxes_model(num_joints: int = 24, seed: int = 0) -> dict:
    """One separate closed box per model joint, its vertices fully weighted to that joint.

    Returns a dict with the model ``arrays`` plus the truth: ``centers`` (J, 3), ``dims``
    (J, 3), ``joints`` (J, 3) (each joint lies inside its box, away from the centre) and
    ``parents`` (J,).
    """
    rng = np.random.default_rng(seed)
    parents = {24: np.asarray(PARENTS), 52: smplh_parents(), 55: smplx_parents()}[num_joints]
    joints = nominal_joints(num_joints)
    dims = rng.uniform(0.02, 0.12, (num_joints, 3))
    centers = joints + rng.uniform(-0.4, 0.4, (num_joints, 3)) * dims
    verts, faces, groups = [], [], []
    for j in range(num_joints):
        v, f = box_mesh(centers[j], dims[j])
        groups.append(np.arange(8) + 8 * j)
        faces.append(f + 8 * j)
        verts.append(v)
    verts, faces = np.concatenate(verts), np.concatenate(faces)
    weights = np.zeros((verts.shape[0], num_joints))
    for j, g in enumerate(groups):
        weights[g, j] = 1.0
    reg = regressor_for_points(verts, groups, joints)
    return {
        "arrays": model_arrays(verts, faces, weights, reg, parents),
        "centers": centers, "dims": dims, "joints": joints, "parents": parents,
        "groups": groups,
    }
