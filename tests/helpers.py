"""Shared test fixtures: valid sequences and bodies built from the synthetic generator."""

from __future__ import annotations

import numpy as np

from forcelabel.segments import SegmentInertia
from forcelabel.sequence import Sequence, validate_sequence
from pipelines.synthetic import random_smooth_motion


def make_sequence(num_frames: int = 60, seed: int = 0, **overrides) -> Sequence:
    """A valid :class:`Sequence` of smooth random motion; ``overrides`` replace/add keys
    (``None`` removes one)."""
    arrays = random_smooth_motion(num_frames, seed=seed)
    arrays.update(overrides)
    arrays = {k: v for k, v in arrays.items() if v is not None}
    return validate_sequence(arrays, f"synthetic_seed{seed}")


def random_segments(seed: int = 0) -> SegmentInertia:
    """Random but physical segment inertias with full (non-diagonal) inertia tensors."""
    rng = np.random.default_rng(seed)
    mass = rng.uniform(0.5, 10.0, 24)
    com = rng.normal(0.0, 0.05, (24, 3))
    inertia = np.zeros((24, 3, 3))
    for j in range(24):
        principal = rng.uniform(0.01, 0.05, 3)
        principal[2] = rng.uniform(abs(principal[0] - principal[1]), principal[0] + principal[1])
        Q, _ = np.linalg.qr(rng.normal(size=(3, 3)))
        inertia[j] = mass[j] * 0.1 * Q @ np.diag(principal) @ Q.T
    return SegmentInertia(mass, com, inertia, "segment_arrays")


def segment_arrays(seed: int = 0) -> dict[str, np.ndarray]:
    """``segment_*`` keys for ``seq.npz`` from :func:`random_segments`."""
    seg = random_segments(seed)
    return {
        "segment_mass": seg.mass_kg,
        "segment_com": seg.com_m,
        "segment_inertia": seg.inertia_kgm2,
    }


def box_mesh(half: float = 0.1) -> tuple[np.ndarray, np.ndarray]:
    """A cube of half-size ``half`` (m) about its centre: 8 vertices and 12 outward triangles
    (vertex index = 4 (x > 0) + 2 (y > 0) + (z > 0))."""
    verts = half * np.array([[x, y, z] for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)], float)
    faces = np.array(
        [[0, 1, 3], [0, 3, 2], [4, 6, 7], [4, 7, 5], [0, 4, 5], [0, 5, 1]]
        + [[2, 3, 7], [2, 7, 6], [0, 2, 6], [0, 6, 4], [1, 5, 7], [1, 7, 3]]
    )
    return verts, faces


def yaw_rotations(yaw_rad: np.ndarray) -> np.ndarray:
    """(T, 3, 3) rotations about the world z axis by ``yaw_rad`` (T,)."""
    c, s = np.cos(yaw_rad), np.sin(yaw_rad)
    rot = np.zeros((len(yaw_rad), 3, 3))
    rot[:, 0, 0], rot[:, 0, 1], rot[:, 1, 0], rot[:, 1, 1], rot[:, 2, 2] = c, -s, s, c, 1.0
    return rot


def standing_files(folder, num_frames: int = 20):
    """``stand_seq.npz`` (the nominal body standing still, with a full optional-key set from
    the synthetic generator) and ``cfg.toml`` (one window of ``num_frames``) in ``folder``,
    for command-line tests; returns both paths."""
    from pathlib import Path

    from pipelines.synthetic import standing_motion, write_npz

    seq = validate_sequence(standing_motion(num_frames), "stand")
    arrays = random_smooth_motion(num_frames)
    arrays.update(root_pos=seq.root_pos_m, root_orient=seq.root_orient, pose_body=seq.pose_body)
    path = write_npz(Path(folder) / "stand_seq.npz", arrays)
    cfg = Path(folder) / "cfg.toml"
    cfg.write_text(f"[solver]\nwindow_frames = {num_frames}\nwindow_overlap = 6\n")
    return path, cfg


def one_foot_floating(num_frames: int = 20, rise_m: float = 0.008):
    """``(motion, soles, lowest_left_z)``: :func:`pipelines.synthetic.standing_motion` tilted
    sideways about the right sole's mean point (a floor plane registered off) until the left
    sole's mean point is ``rise_m`` higher; ``soles`` the scene-point indices of each foot
    (``{"left": [...], "right": [...]}``), ``lowest_left_z`` the left sole's lowest point, m."""
    from scipy.spatial.transform import Rotation

    from forcelabel.config import Config
    from forcelabel.contact_points import point_part
    from forcelabel.labeling import prepare_stages
    from pipelines.synthetic import standing_motion

    motion = standing_motion(num_frames)
    probe = prepare_stages(validate_sequence(motion, "probe"), Config(), None)
    names = probe.scene_in.names
    soles = {
        side: [i for i, n in enumerate(names) if n.startswith(side + "_")
               and point_part(n) == "foot"]
        for side in ("left", "right")
    }  # fmt: skip
    p = probe.scene_in.points_W[0]
    pivot = np.array([p[soles["right"], 0].mean(), 0.0, 0.0])
    tilt = Rotation.from_rotvec([0.0, -rise_m / (p[soles["left"], 0].mean() - pivot[0]), 0.0])
    motion["root_pos"] = tilt.apply(motion["root_pos"] - pivot) + pivot
    motion["root_orient"] = (tilt * Rotation.from_rotvec(motion["root_orient"])).as_rotvec()
    lowest_left = float((tilt.apply(p[soles["left"]] - pivot) + pivot)[:, 2].min())
    return motion, soles, lowest_left
