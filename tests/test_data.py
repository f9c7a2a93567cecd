"""The training loader: windows, filters, items against their spec, normalisation, workers.

The stores are real labels: four short synthetic standing sequences (arms swinging) labelled
by :func:`label_sequence` (one solver build, ~1 s, shared by every sequence and, through
:func:`labelled_cases`, by ``test_train`` and ``test_dyn_loss``). Three of them carry an object
track (a box moving in front of the body) written with object label keys at their shapes (a
solve with an object takes longer; the loader only needs the keys and the object pose).
"""

from __future__ import annotations

import dataclasses
import functools
import json
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest

from forcelabel.data import (
    MIN_STD_FRACTION,
    NORMALIZED_KEYS,
    DataError,
    ForceLabelDataset,
    NormStats,
    compute_stats,
    default_stats_path,
    pack_q,
    rotation_6d,
    rotation_from_6d,
    torch_dataset,
    unpack_q,
)
from forcelabel.label_store import build_index, write_shard
from forcelabel.labeling import OBJECT_SCENE_KEYS, Labels, label_sequence
from forcelabel.layout import TAU_ROOT, TAU_ROOT_FORCE
from forcelabel.sequence import validate_sequence
from pipelines.synthetic import standing_motion
from tests.helpers import box_mesh, yaw_rotations

WINDOW, STRIDE, MIN_FRAMES = 120, 60, 30
BAD_FROM = 75
"""The bad sequence's root residual is 5 % of body weight from this frame on."""
BAD_RESIDUAL_BW = 0.05


@dataclasses.dataclass(frozen=True)
class Case:
    """One stored sequence: its name, the sequence as stored (with its object, if any), the
    body-only sequence that was labelled, the labels as stored, and its ``info``."""

    name: str
    seq: object
    body_seq: object
    labels: Labels
    info: dict


def _box_track(T: int, phase: float) -> dict[str, np.ndarray]:
    verts, faces = box_mesh(0.15)
    t = np.arange(T) / 30.0
    yaw = 0.8 * np.sin(2 * np.pi * 0.4 * t + phase)
    rot = yaw_rotations(yaw)
    trans = np.c_[
        0.3 * np.sin(2 * np.pi * 0.3 * t + phase),
        np.full(T, 0.8),
        0.6 + 0.2 * np.cos(2 * np.pi * 0.5 * t + 2 * phase),
    ]
    return {
        "obj_verts": verts,
        "obj_faces": faces,
        "obj_rot": rot,
        "obj_trans": trans,
        "obj_scale": np.ones(T),
        "obj_mass": np.array(2.0),
    }


def _with_object_keys(labels: Labels, T: int, rng: np.random.Generator) -> Labels:
    Cos = 8
    arrays = dict(labels.arrays)
    arrays.update(
        obj_scene_force=rng.normal(size=(T, 3)),
        A_obj=rng.uniform(size=(T, Cos, 4)),
        lambda_obj_s=rng.normal(size=(T, Cos, 3)),
        points_obj_s=rng.normal(size=(T, Cos, 3)),
        names_obj_s=np.array([f"hull_{i}" for i in range(Cos)]),
    )
    return Labels(arrays, labels.quality, labels.meta)


def _bad(labels: Labels, weight_N: float) -> Labels:
    """Labels whose root residual force is ``BAD_RESIDUAL_BW`` of body weight from
    ``BAD_FROM`` on (``tau`` and ``residual_root`` kept consistent)."""
    arrays = dict(labels.arrays)
    tau = arrays["tau"].copy()
    tau[BAD_FROM:, TAU_ROOT_FORCE.stop - 1] += BAD_RESIDUAL_BW * weight_N  # the root force, z
    arrays.update(tau=tau, residual_root=tau[:, TAU_ROOT])
    return Labels(arrays, labels.quality, labels.meta)


# name, frames, arm amplitude rad, arm frequency Hz, object, subject, split
SPECS = [
    ("sub1_box_000", 90, 0.3, 0.5, "box", "sub1", "train"),
    ("sub1_none_001", 60, 0.5, 0.8, None, "sub1", "train"),
    ("sub2_chair_000", 150, 0.4, 0.7, "chair", "sub2", "train"),
    ("sub16_box_000", 120, 0.6, 0.4, "box", "sub16", "test"),
]


@functools.lru_cache(maxsize=1)
def labelled_cases() -> tuple[Case, ...]:
    """The four labelled sequences and a fifth, ``sub3_bad_000``, with a bad root residual."""
    rng = np.random.default_rng(0)
    cases = []
    for i, (name, T, amplitude, frequency, obj, subject, split) in enumerate(SPECS):
        arrays = standing_motion(T, arm_amplitude_rad=amplitude, arm_frequency_hz=frequency)
        body_seq = validate_sequence(arrays, name)
        labels = label_sequence(body_seq)
        seq = body_seq
        if obj is not None:
            seq = validate_sequence(arrays | _box_track(T, phase=1.3 * i), name)
            labels = _with_object_keys(labels, T, rng)
        info = {"subject": subject, "split": split, "object": obj, "object_mass_kg": None}
        cases.append(Case(name, seq, body_seq, labels, info))
    chair = cases[2]
    weight = chair.labels.meta["body"]["total_mass_kg"] * 9.81
    bad = Labels(
        {k: v for k, v in _bad(chair.labels, weight).arrays.items() if k not in OBJECT_SCENE_KEYS},
        chair.labels.quality,
        chair.labels.meta,
    )
    info = {"subject": "sub3", "split": "train", "object": None}
    cases.append(Case("sub3_bad_000", chair.body_seq, chair.body_seq, bad, info))
    return tuple(cases)


def _record(case: Case):
    return case.name, case.labels, case.seq, case.info


def write_stores(directory: Path) -> list[Path]:
    """Two stores: an index over two shards (three training sequences) and one shard (the
    test sequence and the bad one)."""
    cases = labelled_cases()
    first = directory / "first"
    (first / "shards").mkdir(parents=True)
    shards = [
        write_shard(first / "shards" / "a.h5", [_record(cases[0]), _record(cases[1])]),
        write_shard(first / "shards" / "b.h5", [_record(cases[2])]),
    ]
    index = build_index(first, shards)
    second = write_shard(directory / "second.h5", [_record(cases[3]), _record(cases[4])])
    return [index, second]


@pytest.fixture(scope="module")
def stores(tmp_path_factory):
    return write_stores(tmp_path_factory.mktemp("stores"))


@pytest.fixture(scope="module")
def cases():
    return {c.name: c for c in labelled_cases()}


# ---- windows and filters --------------------------------------------------------------------


def _expected_windows(T: int) -> list[tuple[int, int]]:
    out = []
    for start in range(0, T, STRIDE):
        n = min(WINDOW, T - start)
        if n >= MIN_FRAMES:
            out.append((start, n))
    return out


def test_windows_follow_omomos_protocol_over_several_stores(stores, cases):
    ds = ForceLabelDataset(stores)
    want = [
        (name, s, n)
        for name in ["sub1_box_000", "sub1_none_001", "sub2_chair_000", "sub16_box_000"]
        + ["sub3_bad_000"]
        for s, n in _expected_windows(cases[name].seq.num_frames)
    ]
    assert ds.window_index() == want
    assert len(ds) == len(want) == 2 + 1 + 3 + 2 + 3
    # e.g. 150 frames: 0..119, 60..149 (90 real frames), 120..149 (30)
    assert [w[1:] for w in want if w[0] == "sub2_chair_000"] == [(0, 120), (60, 90), (120, 30)]
    short = ForceLabelDataset(stores, window=50, stride=50, min_frames=40)
    assert [w for w in short.window_index() if w[0] == "sub1_box_000"] == [
        ("sub1_box_000", 0, 50),
        ("sub1_box_000", 50, 40),
    ]


def test_filters_by_split_subject_object(stores):
    def names(**kw):
        return ForceLabelDataset(stores, **kw).sequence_names

    assert names(split="test") == ["sub16_box_000"]
    assert names(split="train") == ["sub1_box_000", "sub1_none_001", "sub2_chair_000"] + [
        "sub3_bad_000"
    ]
    assert names(subjects=["sub1", "sub16"]) == ["sub1_box_000", "sub1_none_001"] + [
        "sub16_box_000"
    ]
    assert names(objects="box") == ["sub1_box_000", "sub16_box_000"]
    assert names(objects=["chair"], split="test") == []
    assert len(ForceLabelDataset(stores, objects="lamp")) == 0


def test_quality_filter_drops_windows_with_a_large_root_residual(stores, cases):
    kept = ForceLabelDataset(stores, max_root_residual_bw=0.01).window_index()
    bad = [w for w in kept if w[0] == "sub3_bad_000"]
    # frames 75.. are bad: the window 0..119 has 45 of 120 bad frames (median good), the
    # windows from 60 (75 of 90 bad) and 120 (all bad) go
    assert bad == [("sub3_bad_000", 0, 120)]
    assert [w for w in kept if w[0] != "sub3_bad_000"] == [
        w for w in ForceLabelDataset(stores).window_index() if w[0] != "sub3_bad_000"
    ]
    strict = ForceLabelDataset(stores, max_root_residual_bw=0.01, residual_quantile=1.0)
    assert [w for w in strict.window_index() if w[0] == "sub3_bad_000"] == []
    # the real labels pass easily: their median root residual is a few 0.01 % of body weight
    for name in ("sub1_box_000", "sub2_chair_000"):
        assert cases[name].labels.quality["root_force_pct_bw_median"] < 0.5


# ---- items ----------------------------------------------------------------------------------


def _spec(Cs: int, Co: int, T: int = WINDOW) -> dict[str, tuple[tuple, str]]:
    return {
        "Q": ((T, 75), "f"),
        "H": ((T, 6), "f"),
        "tau": ((T, 75), "f"),
        "A": ((T, Cs, 4), "f"),
        "B": ((T, Co, 4), "f"),
        "lambda_s": ((T, Cs, 3), "f"),
        "lambda_o": ((T, Co, 3), "f"),
        "obj_rot6d": ((T, 6), "f"),
        "obj_trans": ((T, 3), "f"),
        "obj_scale": ((T,), "f"),
        "mask": ((T,), "b"),
        "length": ((), "i"),
        "start": ((), "i"),
        "has_object": ((), "b"),
        "object_id": ((), "i"),
        "scene_id": ((), "i"),
        "fps": ((), "f"),
        "weight_N": ((), "f"),
        "store": ((), "i"),
    }


STRING_KEYS = {"object", "scene", "name", "subject", "split"}


def test_every_item_matches_its_spec_and_the_stored_arrays(stores, cases):
    ds = ForceLabelDataset(stores)
    Cs, Co = len(ds.scene_point_names), len(ds.hand_point_names)
    assert (Cs, Co) == (18, 12)
    spec = _spec(Cs, Co)
    assert ds.object_vocab == ("", "<unknown>", "box", "chair")
    for i, (name, start, n) in enumerate(ds.window_index()):
        item = ds[i]
        assert set(item) == set(spec) | STRING_KEYS, name  # no missing, no extra keys
        for key, (shape, kind) in spec.items():
            value = item[key]
            assert value.shape == shape and value.dtype.kind == kind, (name, key)
            if kind == "f":
                assert value.dtype == (np.float32 if shape else np.float64), key
                assert np.all(np.isfinite(value)), key
        assert all(isinstance(item[k], str) for k in STRING_KEYS)
        case = cases[name]
        stop = start + n
        assert (item["name"], int(item["start"]), int(item["length"])) == (name, start, n)
        assert item["mask"][:n].all() and not item["mask"][n:].any()
        lab, seq = case.labels.arrays, case.seq
        want = {
            "Q": pack_q(seq.pose_body, seq.root_orient, seq.root_pos_m)[start:stop],
            **{k: lab[k][start:stop] for k in ("H", "tau", "A", "B", "lambda_s", "lambda_o")},
        }
        if seq.obj is not None:
            want["obj_rot6d"] = rotation_6d(seq.obj.rot[start:stop])
            want["obj_trans"] = seq.obj.trans_m[start:stop]
            want["obj_scale"] = seq.obj.scale[start:stop]
        for key, value in want.items():
            np.testing.assert_allclose(item[key][:n], value, rtol=1e-6, atol=1e-5, err_msg=key)
            assert not item[key][n:].any(), key  # zero padding
        assert bool(item["has_object"]) == (seq.obj is not None)
        assert ds.object_vocab[item["object_id"]] == (case.info["object"] or "")
        assert item["object"] == (case.info["object"] or "")
        assert (item["subject"], item["split"]) == (case.info["subject"], case.info["split"])
        assert item["scene"] == "" and item["scene_id"] == 0
        assert item["fps"] == 30.0
        mass = case.labels.meta["body"]["total_mass_kg"]
        assert item["weight_N"] == pytest.approx(mass * 9.81)
        if seq.obj is None:
            assert not item["obj_rot6d"].any() and not item["obj_trans"].any()


def test_q_and_the_6d_rotation_round_trip(cases):
    seq = cases["sub1_box_000"].seq
    Q = pack_q(seq.pose_body, seq.root_orient, seq.root_pos_m)
    assert Q.shape == (90, 75)
    parts = unpack_q(Q)
    np.testing.assert_array_equal(parts["pose_body"], seq.pose_body)
    np.testing.assert_array_equal(parts["root_orient"], seq.root_orient)
    np.testing.assert_array_equal(parts["root_pos"], seq.root_pos_m)
    np.testing.assert_allclose(rotation_from_6d(rotation_6d(seq.obj.rot)), seq.obj.rot, atol=1e-12)


def test_extra_keys_and_a_given_vocabulary(stores):
    test = ForceLabelDataset(
        stores[1], object_vocab=("", "<unknown>", "chair"), extra_keys=["residual_root"]
    )
    item = test[0]
    assert item["name"] == "sub16_box_000" and item["object_id"] == 1  # "box": unknown here
    assert item["residual_root"].shape == (WINDOW, 6)
    with pytest.raises(DataError, match="must start with"):
        ForceLabelDataset(stores, object_vocab=("box",))


def test_mismatched_point_sets_are_refused(stores, cases, tmp_path):
    case = cases["sub1_none_001"]
    arrays = dict(case.labels.arrays)
    for key in ("lambda_s", "A", "points_s"):
        arrays[key] = arrays[key][:, :-1]
    for key in ("normal_force_s", "scene_offset_m"):
        arrays[key] = arrays[key][:, :-1]
    arrays["names_s"] = arrays["names_s"][:-1]
    fewer = Labels(arrays, case.labels.quality, case.labels.meta)
    other = write_shard(tmp_path / "other.h5", [("fewer", fewer, case.seq, case.info)])
    with pytest.raises(DataError, match=r"'fewer' has 17 scene and 12 hand contact points"):
        ForceLabelDataset([stores[0], other])


def test_order_is_deterministic_per_seed_and_epoch(stores):
    a, b = ForceLabelDataset(stores), ForceLabelDataset(stores)
    np.testing.assert_array_equal(a.order(epoch=3, seed=7), b.order(epoch=3, seed=7))
    assert not np.array_equal(a.order(epoch=3, seed=7), a.order(epoch=4, seed=7))
    assert sorted(a.order(0)) == list(range(len(a)))


# ---- normalisation --------------------------------------------------------------------------


def test_stats_come_from_the_training_split_and_live_next_to_the_store(stores, cases):
    for old in stores[0].parent.glob("*.norm_stats.*"):
        old.unlink()
    path = default_stats_path(stores)
    assert path.parent == stores[0].parent and path.name.startswith("dataset.norm_stats.train.")
    before = {p: p.read_bytes() for p in [stores[1], *stores[0].parent.rglob("*.h5")]}
    ds = ForceLabelDataset(stores, normalize=True)
    assert path.exists() and ds.stats is not None
    assert {p: p.read_bytes() for p in before} == before  # the stores are untouched
    stats = NormStats.load(path)
    train = [c for c in cases.values() if c.info["split"] == "train"]
    tau = np.concatenate([c.labels.arrays["tau"] for c in train])
    np.testing.assert_allclose(stats.mean["tau"], tau.mean(axis=0), rtol=1e-9, atol=1e-9)
    sd = tau.std(axis=0)
    constant = sd <= MIN_STD_FRACTION * np.maximum(np.abs(tau.mean(axis=0)), 1.0)
    np.testing.assert_allclose(stats.std["tau"], np.where(constant, 1.0, sd), rtol=1e-6)
    assert stats.count["tau"] == sum(c.seq.num_frames for c in train) == 450
    with_object = [c for c in train if c.seq.obj is not None]
    trans = np.concatenate([c.seq.obj.trans_m for c in with_object])
    np.testing.assert_allclose(stats.mean["obj_trans"], trans.mean(axis=0), atol=1e-12)
    assert stats.count["obj_trans"] == 90 + 150
    assert not stats.mean["B"].any() and (stats.std["B"] == 1.0).all()  # body-only labels
    assert stats.source["split"] == "train"
    assert [s["sequences"] for s in stats.source["stores"]] == [3, 1]
    # a second dataset (e.g. the test split) over the same stores uses the same file
    test = ForceLabelDataset(stores, split="test", normalize=True)
    assert test.stats.source == ds.stats.source
    np.testing.assert_array_equal(test.stats.std["A"], ds.stats.std["A"])


def test_normalize_then_denormalize_gives_the_item_back(stores):
    raw = ForceLabelDataset(stores)
    norm = ForceLabelDataset(stores, normalize=True)
    for i in range(len(raw)):
        a, b = raw[i], norm[i]
        n = int(a["length"])
        back = norm.denormalize(b)
        for key in NORMALIZED_KEYS:
            if key.startswith("obj_") and not a["has_object"]:
                assert not b[key].any()
                continue
            scale = np.abs(a[key][:n]).max() + 1.0
            np.testing.assert_allclose(back[key][:n], a[key][:n], atol=1e-5 * scale, err_msg=key)
            assert not b[key][n:].any(), key
    values = np.concatenate([norm[i]["tau"][: int(norm[i]["length"])] for i in range(3)])
    assert np.abs(values.mean(axis=0)).max() < 3.0  # standardised (not raw N·m / N)


def test_stale_statistics_are_refused(stores, cases, tmp_path):
    shard = write_shard(tmp_path / "one.h5", [_record(cases["sub1_none_001"])])
    compute_stats(shard, out=tmp_path / "stats.npz")
    ForceLabelDataset(shard, normalize=True, stats=tmp_path / "stats.npz")
    write_shard(shard, [_record(cases["sub1_none_001"]), _record(cases["sub3_bad_000"])])
    with pytest.raises(DataError, match="other sequences than the 'train' split"):
        ForceLabelDataset(shard, normalize=True, stats=tmp_path / "stats.npz")
    with pytest.raises(DataError, match="no sequence in split 'val'"):
        ForceLabelDataset(stores[1], split="test", normalize=True, stats_split="val")


# ---- torch ----------------------------------------------------------------------------------


def test_torch_dataloader_with_two_workers_gives_the_same_batches(stores):
    torch = pytest.importorskip("torch")
    from torch.utils.data import DataLoader

    data = torch_dataset(stores, normalize=True)
    item = data[0]
    assert isinstance(item["tau"], torch.Tensor) and item["tau"].dtype == torch.float32
    assert isinstance(item["mask"], torch.Tensor) and item["mask"].dtype == torch.bool
    assert isinstance(item["name"], str)

    def batches(workers):
        loader = DataLoader(data, batch_size=3, shuffle=False, num_workers=workers)
        return list(loader)

    serial, parallel = batches(0), batches(2)
    assert len(serial) == len(parallel) == 4  # 11 windows
    for a, b in zip(serial, parallel):
        assert a.keys() == b.keys()
        for key in a:
            if isinstance(a[key], torch.Tensor):
                assert torch.equal(a[key], b[key]), key
            else:
                assert a[key] == b[key], key
    assert serial[0]["A"].shape == (3, WINDOW, 18, 4)
    back = data.core.denormalize(serial[0])
    np.testing.assert_allclose(
        back["tau"][0, :10].numpy(), ForceLabelDataset(stores)[0]["tau"][:10], rtol=1e-4, atol=1e-3
    )


def test_torch_dataset_pickles(stores):
    pytest.importorskip("torch")
    import pickle

    from forcelabel import data

    wrapped = torch_dataset(stores)
    again = pickle.loads(pickle.dumps(wrapped))
    assert isinstance(again, data.ForceLabelTorchDataset) and len(again) == len(wrapped)


def test_the_loader_and_the_labeller_import_without_torch(stores):
    """``sys.modules['torch'] = None`` makes ``import torch`` fail, as if not installed."""
    script = textwrap.dedent(
        f"""
        import sys
        sys.modules["torch"] = None
        import forcelabel.labeling, forcelabel.batch, forcelabel.cli
        import forcelabel.data, forcelabel.dyn_loss
        ds = forcelabel.data.ForceLabelDataset({json.dumps([str(p) for p in stores])})
        assert ds[0]["tau"].shape == (120, 75)
        try:
            forcelabel.data.torch_dataset(ds)
        except ImportError:
            pass
        else:
            raise SystemExit("torch_dataset worked without torch")
        print("ok")
        """
    )
    done = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True)
    assert done.returncode == 0 and done.stdout.strip() == "ok", done.stderr[-2000:]
    plain = "import sys, forcelabel.data, forcelabel.dyn_loss; print('torch' in sys.modules)"
    done = subprocess.run([sys.executable, "-c", plain], capture_output=True, text=True)
    assert done.stdout.strip() == "False", done.stderr[-2000:]


def test_items_reuse_the_open_store_handles(stores, monkeypatch):
    """Items read through the store's cached handle: no reopen per item."""
    ds = ForceLabelDataset(stores)
    ds[0]
    opened = []
    import forcelabel.label_store as store

    real = store._open_h5
    monkeypatch.setattr(store, "_open_h5", lambda p: opened.append(p) or real(p))
    for i in range(len(ds)):
        ds[i]
    assert opened == []
