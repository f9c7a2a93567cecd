"""Segment inertias from SMPL-family model files, checked on synthetic files in the real layout."""

from __future__ import annotations

import pickle
import sys
import time
import types

import numpy as np
import pytest
import scipy.sparse
import trimesh

from forcelabel.body_model_file import (
    DEFAULT_HAND_JOINTS,
    load_body_model_file,
    segments_from_body_model,
    vertex_segments,
)
from forcelabel.errors import BodyModelError
from forcelabel.skeleton import NUM_JOINTS, PARENTS
from tests.synthetic_body_model import (
    box_inertia,
    box_mesh,
    boxes_model,
    cylinder_mesh,
    model_arrays,
    nominal_joints,
    polygon_area,
    regressor_for_points,
    smplx_parents,
    write_model_npz,
)

DENSITY = 985.0
# Closed-form integrals of a few hundred triangles, float64: sums of O(1e-3) terms.
INTEGRAL_RTOL = 1e-9


def _parallel_axis(mass: float, d: np.ndarray) -> np.ndarray:
    return mass * (d.dot(d) * np.eye(3) - np.outer(d, d))


def _union(masses, coms, inertias):
    """Mass, COM and inertia about the COM of rigidly joined parts (absolute COMs)."""
    m = float(np.sum(masses))
    c = np.sum(np.asarray(masses)[:, None] * np.asarray(coms), axis=0) / m
    inertia = sum(i + _parallel_axis(mi, ci - c) for mi, ci, i in zip(masses, coms, inertias,
                                                                    strict=True))
    return m, c, inertia


def _load(tmp_path, arrays, name="model.npz"):
    return load_body_model_file(write_model_npz(tmp_path / name, arrays))


# ---------------------------------------------------------------------------------------------
# (a) separate closed boxes
# ---------------------------------------------------------------------------------------------


def test_boxes_match_analytic_values(tmp_path):
    truth = boxes_model(24, seed=1)
    model = _load(tmp_path, truth["arrays"])
    seg, offsets = segments_from_body_model(model)
    assert seg.source == "body_model_file"
    mass = DENSITY * np.prod(truth["dims"], axis=1)
    np.testing.assert_allclose(seg.mass_kg, mass, rtol=INTEGRAL_RTOL)
    np.testing.assert_allclose(seg.com_m, truth["centers"] - truth["joints"], rtol=INTEGRAL_RTOL,
                               atol=1e-12)
    for j in range(NUM_JOINTS):
        np.testing.assert_allclose(
            seg.inertia_kgm2[j], box_inertia(mass[j], truth["dims"][j]), rtol=INTEGRAL_RTOL,
            atol=1e-12 * mass[j] * truth["dims"][j].max() ** 2,
        )
    assert seg.notes["num_cap_triangles"] == 0  # every box is already closed
    assert seg.notes["volume_m3"] == pytest.approx(np.prod(truth["dims"], axis=1).sum(), rel=1e-12)
    # (e) rest offsets are child joint minus parent joint, joints regressed from the mesh
    joints = truth["joints"]
    expected = np.zeros((24, 3))
    expected[1:] = joints[1:] - joints[np.asarray(PARENTS[1:])]
    np.testing.assert_allclose(offsets, expected, atol=1e-12)


def test_boxes_agree_with_trimesh(tmp_path):
    truth = boxes_model(24, seed=2)
    seg, _ = segments_from_body_model(_load(tmp_path, truth["arrays"]))
    for j in (0, 9, 17):
        v, f = box_mesh(truth["centers"][j], truth["dims"][j])
        props = trimesh.Trimesh(v, f, process=False)
        props.density = DENSITY
        assert seg.mass_kg[j] == pytest.approx(props.mass, rel=INTEGRAL_RTOL)
        np.testing.assert_allclose(seg.inertia_kgm2[j], props.moment_inertia, rtol=1e-8,
                                   atol=1e-14)


@pytest.mark.parametrize("num_joints", [52, 55])
def test_smplh_and_smplx_joints_map_onto_24_segments(tmp_path, num_joints):
    truth = boxes_model(num_joints, seed=3)
    model = _load(tmp_path, truth["arrays"])
    assert model.num_joints == num_joints
    seg, offsets = segments_from_body_model(model)
    mass = DENSITY * np.prod(truth["dims"], axis=1)
    inertia = [box_inertia(m, d) for m, d in zip(mass, truth["dims"], strict=True)]
    if num_joints == 55:  # jaw + eyes into the head; fingers into the hand segments
        members = {15: [15, 22, 23, 24], 22: list(range(25, 40)), 23: list(range(40, 55))}
    else:
        members = {15: [15], 22: list(range(22, 37)), 23: list(range(37, 52))}
    hand = DEFAULT_HAND_JOINTS[num_joints]
    joints24 = np.concatenate([truth["joints"][:22], truth["joints"][list(hand)]])
    for s in range(NUM_JOINTS):
        parts = members.get(s, [s])
        m, c, i = _union(mass[parts], truth["centers"][parts], [inertia[p] for p in parts])
        assert seg.mass_kg[s] == pytest.approx(m, rel=INTEGRAL_RTOL), s
        np.testing.assert_allclose(seg.com_m[s], c - joints24[s], rtol=INTEGRAL_RTOL, atol=1e-12)
        np.testing.assert_allclose(seg.inertia_kgm2[s], i, rtol=1e-8, atol=1e-15)
    np.testing.assert_allclose(offsets[22], truth["joints"][hand[0]] - truth["joints"][20],
                               atol=1e-12)
    np.testing.assert_allclose(offsets[23], truth["joints"][hand[1]] - truth["joints"][21],
                               atol=1e-12)


def test_hand_joints_override(tmp_path):
    truth = boxes_model(55, seed=4)
    model = _load(tmp_path, truth["arrays"])
    default, off_default = segments_from_body_model(model)
    trumans, off_trumans = segments_from_body_model(model, hand_joints=(25, 40))
    joints = truth["joints"]
    np.testing.assert_allclose(off_trumans[22], joints[25] - joints[20], atol=1e-12)
    np.testing.assert_allclose(off_trumans[23], joints[40] - joints[21], atol=1e-12)
    # same mesh pieces, different reference joint for the hand segments' COM
    np.testing.assert_allclose(trumans.mass_kg, default.mass_kg, rtol=1e-14)
    np.testing.assert_allclose(trumans.com_m[22] + joints[25], default.com_m[22] + joints[28],
                               atol=1e-12)
    with pytest.raises(BodyModelError, match="left wrist"):
        segments_from_body_model(model, hand_joints=(40, 25))
    with pytest.raises(BodyModelError, match="hand_joints"):
        segments_from_body_model(model, hand_joints=(3, 40))


# ---------------------------------------------------------------------------------------------
# (b) a connected cylinder cut in two by the skinning weights
# ---------------------------------------------------------------------------------------------

RADIUS, N_SIDES = 0.06, 24
LEVELS = np.array([-0.80, -0.72, -0.61, -0.55, -0.47, -0.40, -0.32])
CUT = 3  # rings 0..CUT → lower segment, rings CUT+1.. → upper segment
LOWER, UPPER = 4, 1  # left knee (shank) below, left hip (thigh) above


def _cylinder_model(num_betas: int = 3) -> dict:
    """Cylinder split between segments 4 and 1, plus a small closed box for every other one."""
    verts, faces = cylinder_mesh(RADIUS, LEVELS, N_SIDES)
    n_cyl = verts.shape[0]
    ring = np.full(n_cyl, -1)
    ring[2:] = np.repeat(np.arange(len(LEVELS)), N_SIDES)
    ring[0], ring[1] = 0, len(LEVELS) - 1
    seg_of_vertex = np.where(ring <= CUT, LOWER, UPPER)

    joints = nominal_joints(24)
    joints[UPPER] = [0.0, LEVELS[-1] + 0.01, 0.0]
    joints[LOWER] = [0.0, 0.5 * (LEVELS[CUT] + LEVELS[CUT + 1]), 0.01]
    all_v, all_f, groups = [verts], [faces], {}
    lower_idx = np.flatnonzero(seg_of_vertex == LOWER)
    upper_idx = np.flatnonzero(seg_of_vertex == UPPER)
    groups[LOWER], groups[UPPER] = lower_idx, upper_idx
    offset = n_cyl
    rng = np.random.default_rng(5)
    for j in range(NUM_JOINTS):
        if j in (LOWER, UPPER):
            continue
        v, f = box_mesh(joints[j] + [0.5, 0, 0], rng.uniform(0.02, 0.05, 3))
        all_v.append(v)
        all_f.append(f + offset)
        groups[j] = np.arange(8) + offset
        offset += 8
    verts, faces = np.concatenate(all_v), np.concatenate(all_f)
    weights = np.zeros((verts.shape[0], NUM_JOINTS))
    for j, g in groups.items():
        weights[g, j] = 1.0
    # soft weights: each cylinder vertex also carries a minority weight of the other segment
    weights[lower_idx, UPPER], weights[lower_idx, LOWER] = 0.3, 0.7
    weights[upper_idx, LOWER], weights[upper_idx, UPPER] = 0.45, 0.55
    reg = regressor_for_points(verts, [groups[j] for j in range(NUM_JOINTS)], joints)
    shapedirs = np.zeros((verts.shape[0], 3, num_betas))
    shapedirs[:, :, 0] = verts  # beta_0 scales the template about the origin by (1 + beta_0)
    shapedirs[:, :, 1:] = rng.normal(0, 0.01, (verts.shape[0], 3, num_betas - 1))
    return {
        "arrays": model_arrays(verts, faces, weights, reg, np.asarray(PARENTS), shapedirs),
        "joints": joints,
    }


def test_cut_cylinder_pieces_are_capped_exactly(tmp_path):
    truth = _cylinder_model()
    seg, _ = segments_from_body_model(_load(tmp_path, truth["arrays"]))
    area = polygon_area(RADIUS, N_SIDES)
    band = LEVELS[CUT + 1] - LEVELS[CUT]
    # The cut band's triangles go to the side that holds two of their corners, so the cut is a
    # zigzag through both rings, and its fan cap has its apex on the axis at mid-band. Seen from
    # that apex, each side holds the pyramid over its own ring (height band / 2: area band / 6)
    # plus the tetrahedra of its band triangles (each band r² sin(2π/n) / 6: area band / 3),
    # i.e. exactly half of the cut band's prism.
    v_lower = area * (LEVELS[CUT] - LEVELS[0]) + area * band / 2
    v_upper = area * (LEVELS[-1] - LEVELS[CUT + 1]) + area * band / 2
    assert seg.mass_kg[LOWER] / DENSITY == pytest.approx(v_lower, rel=1e-12)
    assert seg.mass_kg[UPPER] / DENSITY == pytest.approx(v_upper, rel=1e-12)
    assert (seg.mass_kg[LOWER] + seg.mass_kg[UPPER]) / DENSITY == pytest.approx(
        area * (LEVELS[-1] - LEVELS[0]), rel=1e-12
    )
    # one loop of 2n boundary edges on each side, one cap triangle per edge
    assert seg.notes["num_cap_triangles"] == 2 * 2 * N_SIDES

    # The two caps are the same surface with opposite orientation: joined, the pieces are the
    # whole closed prism in every moment.
    joints = truth["joints"]
    m, c, i = _union(
        seg.mass_kg[[LOWER, UPPER]],
        [joints[LOWER] + seg.com_m[LOWER], joints[UPPER] + seg.com_m[UPPER]],
        [seg.inertia_kgm2[LOWER], seg.inertia_kgm2[UPPER]],
    )
    cyl_v, cyl_f = cylinder_mesh(RADIUS, LEVELS, N_SIDES)
    whole = trimesh.Trimesh(cyl_v, cyl_f, process=False)
    whole.density = DENSITY
    assert whole.is_watertight and whole.volume > 0
    assert m == pytest.approx(whole.mass, rel=1e-12)
    np.testing.assert_allclose(c, whole.center_mass, atol=1e-12)
    np.testing.assert_allclose(i, whole.moment_inertia, rtol=1e-9, atol=1e-13)


# ---------------------------------------------------------------------------------------------
# (c) betas, (d) body mass, (e) joints
# ---------------------------------------------------------------------------------------------


@pytest.mark.parametrize("beta", [-0.2, 0.15])
def test_scaling_beta_scales_volumes_by_cube(tmp_path, beta):
    truth = _cylinder_model()
    model = _load(tmp_path, truth["arrays"])
    base, off0 = segments_from_body_model(model)
    scaled, off1 = segments_from_body_model(model, betas=[beta])  # fewer betas than components
    k = 1.0 + beta
    np.testing.assert_allclose(scaled.mass_kg, k**3 * base.mass_kg, rtol=1e-12)
    np.testing.assert_allclose(scaled.com_m, k * base.com_m, rtol=1e-10, atol=1e-13)
    np.testing.assert_allclose(scaled.inertia_kgm2, k**5 * base.inertia_kgm2, rtol=1e-10,
                               atol=1e-15)
    np.testing.assert_allclose(off1, k * off0, rtol=1e-12, atol=1e-14)
    assert scaled.notes["betas"] == [beta]


def test_body_mass_scales_masses_and_inertias(tmp_path):
    model = _load(tmp_path, boxes_model(24, seed=6)["arrays"])
    base, _ = segments_from_body_model(model)
    scaled, _ = segments_from_body_model(model, body_mass_kg=71.3)
    assert scaled.total_mass_kg == pytest.approx(71.3, rel=1e-12)
    factor = 71.3 / base.total_mass_kg
    assert scaled.notes["mass_scale"] == pytest.approx(factor, rel=1e-14)
    np.testing.assert_allclose(scaled.mass_kg, factor * base.mass_kg, rtol=1e-14)
    np.testing.assert_allclose(scaled.inertia_kgm2, factor * base.inertia_kgm2, rtol=1e-14)
    np.testing.assert_array_equal(scaled.com_m, base.com_m)


def test_joints_are_regressed_from_the_shaped_mesh(tmp_path):
    truth = _cylinder_model(num_betas=4)
    model = _load(tmp_path, truth["arrays"])
    betas = np.array([0.1, -1.0, 0.5])
    _, offsets = segments_from_body_model(model, betas=betas)
    a = truth["arrays"]
    v_shaped = a["v_template"] + a["shapedirs"][:, :, :3] @ betas
    joints = a["J_regressor"] @ v_shaped
    expected = np.zeros((24, 3))
    expected[1:] = joints[1:] - joints[np.asarray(PARENTS[1:])]
    np.testing.assert_allclose(offsets, expected, rtol=1e-12, atol=1e-14)


# ---------------------------------------------------------------------------------------------
# file formats
# ---------------------------------------------------------------------------------------------


def test_pkl_with_sparse_regressor_matches_npz(tmp_path):
    arrays = boxes_model(24, seed=8)["arrays"]
    from_npz, _ = segments_from_body_model(_load(tmp_path, arrays))
    raw = dict(arrays)
    raw["J_regressor"] = scipy.sparse.csc_matrix(arrays["J_regressor"])
    raw["bs_style"] = "lbs"
    path = tmp_path / "basicmodel_m.pkl"
    path.write_bytes(pickle.dumps(raw, protocol=2))
    model = load_body_model_file(path)
    assert model.parents[0] == -1 and model.faces.dtype == np.int64
    from_pkl, _ = segments_from_body_model(model)
    # the sparse product sums in another order: equal to rounding
    np.testing.assert_allclose(from_pkl.mass_kg, from_npz.mass_kg, rtol=1e-14)
    np.testing.assert_allclose(from_pkl.com_m, from_npz.com_m, rtol=1e-12, atol=1e-15)
    np.testing.assert_allclose(from_pkl.inertia_kgm2, from_npz.inertia_kgm2, rtol=1e-12,
                               atol=1e-17)


def test_npz_with_object_arrays_loads(tmp_path):
    arrays = dict(boxes_model(24, seed=9)["arrays"])
    holder = np.array(None, dtype=object)
    holder[()] = scipy.sparse.csr_matrix(arrays["J_regressor"])
    arrays["J_regressor"] = holder
    path = tmp_path / "objects.npz"
    np.savez(path, **arrays)
    model = load_body_model_file(path)
    assert model.J_regressor.shape == (24, 24 * 8)


def test_chumpy_pickle_without_chumpy_says_use_npz(tmp_path, monkeypatch):
    try:
        import chumpy  # noqa: F401
    except ImportError:
        pass
    else:
        pytest.skip("chumpy is installed")
    fake_pkg, fake_ch = types.ModuleType("chumpy"), types.ModuleType("chumpy.ch")

    class Ch:  # stands in for chumpy.ch.Ch while pickling
        pass

    Ch.__module__, Ch.__qualname__ = "chumpy.ch", "Ch"
    fake_ch.Ch = Ch
    fake_pkg.ch = fake_ch
    monkeypatch.setitem(sys.modules, "chumpy", fake_pkg)
    monkeypatch.setitem(sys.modules, "chumpy.ch", fake_ch)
    blob = pickle.dumps({"v_template": Ch()}, protocol=2)
    monkeypatch.delitem(sys.modules, "chumpy")
    monkeypatch.delitem(sys.modules, "chumpy.ch")
    path = tmp_path / "basicModel_f_lbs_10_207_0_v1.0.0.pkl"
    path.write_bytes(blob)
    with pytest.raises(BodyModelError, match=r"chumpy.*\.npz") as info:
        load_body_model_file(path)
    assert str(path) in str(info.value)


# ---------------------------------------------------------------------------------------------
# (f) bad files
# ---------------------------------------------------------------------------------------------


def _broken(kind: str) -> dict:
    a = dict(boxes_model(24, seed=10)["arrays"])
    if kind == "missing":
        del a["weights"]
    elif kind == "v_template":
        a["v_template"] = a["v_template"][:, :2]
    elif kind == "weights":
        a["weights"] = a["weights"][:, :23]
    elif kind == "shapedirs":
        a["shapedirs"] = a["shapedirs"][:-1]
    elif kind == "f":
        a["f"] = a["f"].astype(np.int64) + 10_000
    elif kind == "kintree_table":
        a["kintree_table"] = a["kintree_table"].copy()
        a["kintree_table"][0, 5] = 3  # knee under the spine: not SMPL
    elif kind == "J_regressor":
        a["J_regressor"] = a["J_regressor"][:20]
        a["weights"] = a["weights"][:, :20]
        a["kintree_table"] = a["kintree_table"][:, :20]
    return a


@pytest.mark.parametrize(
    "kind", ["missing", "v_template", "weights", "shapedirs", "f", "kintree_table", "J_regressor"]
)
def test_bad_files_name_file_and_key(tmp_path, kind):
    path = write_model_npz(tmp_path / f"bad_{kind}.npz", _broken(kind))
    key = "weights" if kind == "missing" else kind
    with pytest.raises(BodyModelError, match=f"'{key}'") as info:
        load_body_model_file(path)
    assert str(path) in str(info.value)


def test_too_many_betas(tmp_path):
    path = write_model_npz(tmp_path / "m.npz", boxes_model(24, seed=11)["arrays"])
    model = load_body_model_file(path)
    with pytest.raises(BodyModelError, match="'shapedirs'.*11 betas.*10") as info:
        segments_from_body_model(model, betas=np.zeros(11))
    assert str(path) in str(info.value)


def test_segment_without_faces(tmp_path):
    a = dict(boxes_model(24, seed=12)["arrays"])
    w = a["weights"].copy()
    w[:, 10], w[8 * 11:8 * 12, 10] = w[:, 11], 1.0  # box 11 weighted to 10 as well
    w[8 * 11:8 * 12, 11] = 0.0
    a["weights"] = w
    model = _load(tmp_path, a)
    with pytest.raises(BodyModelError, match=r"segment\(s\) \[11\]"):
        segments_from_body_model(model)


def test_other_failures(tmp_path):
    with pytest.raises(BodyModelError, match="no such file"):
        load_body_model_file(tmp_path / "absent.npz")
    (tmp_path / "model.json").write_text("{}")
    with pytest.raises(BodyModelError, match="unsupported"):
        load_body_model_file(tmp_path / "model.json")
    (tmp_path / "junk.npz").write_bytes(b"not a zip")
    with pytest.raises(BodyModelError, match="junk.npz"):
        load_body_model_file(tmp_path / "junk.npz")


# ---------------------------------------------------------------------------------------------
# an SMPL-X-sized mesh
# ---------------------------------------------------------------------------------------------


def test_smplx_sized_mesh_is_fast(tmp_path):
    """10242 vertices / 20480 faces / 55 joints: band-shaped segments along a long ellipsoid."""
    sphere = trimesh.creation.icosphere(subdivisions=5, radius=1.0)
    verts = sphere.vertices * np.array([0.15, 0.9, 0.12])
    parents = smplx_parents()
    # the 24-layout segment of each SMPL-X joint (see the module docstring of body_model_file)
    seg_of_joint = np.concatenate([np.arange(22), [15, 15, 15], np.full(15, 22), np.full(15, 23)])
    # one 7.5 cm band per segment, wider than any triangle, so no face touches three segments
    # and neighbouring segments share whole boundary loops
    band_y = np.linspace(-0.9, 0.9, 25)
    rng = np.random.default_rng(13)
    joints = np.zeros((55, 3))
    joints[:, 1] = 0.5 * (band_y[seg_of_joint] + band_y[seg_of_joint + 1])
    joints[:, 1] += rng.uniform(-0.005, 0.005, 55)
    band = np.clip(np.searchsorted(band_y, verts[:, 1]) - 1, 0, 23)
    weights = rng.uniform(0.0, 0.2, (verts.shape[0], 55))
    for v, s in enumerate(band):
        members = np.flatnonzero(seg_of_joint == s)
        weights[v, members[v % members.size]] += 1.0
    weights /= weights.sum(axis=1, keepdims=True)
    reg = np.zeros((55, verts.shape[0]))
    nearest = np.argmin(np.abs(verts[:, 1][None, :] - joints[:, 1][:, None]), axis=1)
    reg[np.arange(55), nearest] = 1.0
    arrays = model_arrays(verts, sphere.faces, weights, reg, parents)
    model = _load(tmp_path, arrays)
    np.testing.assert_array_equal(vertex_segments(model), band)
    t0 = time.perf_counter()
    seg, _ = segments_from_body_model(model, body_mass_kg=70.0)
    elapsed = time.perf_counter() - t0
    assert seg.total_mass_kg == pytest.approx(70.0, rel=1e-12)
    # neighbours share whole loops, so their caps cancel: the pieces add up to the whole volume
    whole = trimesh.Trimesh(verts, sphere.faces, process=False)
    assert seg.notes["volume_m3"] == pytest.approx(whole.volume, rel=1e-12)
    assert elapsed < 5.0  # ~0.05 s here; generous so that a loaded machine does not fail it
