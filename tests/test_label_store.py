"""The HDF5 label store: the schema, atomic shards, the index, the lazy reader, ``solve -o .h5``."""

from __future__ import annotations

import dataclasses
import errno
import json
import multiprocessing
import os
import pickle
import shutil
import sys

import h5py
import numpy as np
import pytest

from data_schema import LABELS_H5_VERSION, load_schema
from forcelabel import label_store
from forcelabel.cli import main
from forcelabel.config import Config, SolverConfig
from forcelabel.label_store import (
    CHUNK_FRAMES,
    COMPRESSION,
    LabelStoreError,
    build_index,
    open_dataset,
    write_shard,
)
from forcelabel.labeling import EXTRA_KEYS, OBJECT_SCENE_KEYS, OUTPUT_KEYS, Labels, label_sequence
from forcelabel.sequence import read_sequence, validate_sequence
from pipelines.synthetic import random_smooth_motion, standing_motion, write_npz
from tests.helpers import box_mesh, standing_files, yaw_rotations

T = 48
CFG = Config(solver=SolverConfig(window_frames=20, window_overlap=6))
MOTION_KEYS = ("root_pos", "root_orient", "pose_body")
OBJECT_MOTION = {"obj_rot": "rot", "obj_trans": "trans_m", "obj_scale": "scale"}
INFO = {
    "subject": "s01",
    "split": "train",
    "object": None,
    "object_mass_kg": None,
    "object_mass_source": None,
}


@pytest.fixture(scope="module")
def labelled():
    """A real labelled sequence: the nominal body standing, arms swinging, 48 frames."""
    seq = validate_sequence(standing_motion(T, arm_amplitude_rad=0.3), "standing")
    return seq, label_sequence(seq, CFG)


@pytest.fixture(scope="module")
def with_object(labelled):
    """A sequence with a box and labels whose object keys are random arrays at their shapes
    (solving a held object takes ~20 s; the store only needs the shapes right)."""
    _, labels = labelled
    rng = np.random.default_rng(0)
    arrays = standing_motion(T, arm_amplitude_rad=0.3)
    verts, faces = box_mesh(0.15)
    yaw = np.linspace(0.0, 0.5, T)
    rot = yaw_rotations(yaw)
    arrays.update(
        obj_verts=verts,
        obj_faces=faces,
        obj_rot=rot,
        obj_trans=np.c_[np.full(T, 0.5), np.zeros(T), np.linspace(0.15, 0.4, T)],
        obj_scale=np.linspace(1.0, 1.1, T),
        obj_mass=np.array(2.5),
    )
    seq = validate_sequence(arrays, "box_lift")
    Cos = 8
    a = dict(labels.arrays)
    a.update(
        lambda_o=rng.normal(size=a["lambda_o"].shape),
        B=rng.uniform(size=a["B"].shape),
        points_o=rng.normal(size=a["points_o"].shape),
        obj_scene_force=rng.normal(size=(T, 3)),
        A_obj=rng.uniform(size=(T, Cos, 4)),
        lambda_obj_s=rng.normal(size=(T, Cos, 3)),
        points_obj_s=rng.normal(size=(T, Cos, 3)),
        names_obj_s=np.array([f"hull_{i}" for i in range(Cos)]),
    )
    info = INFO | {"object": "box", "object_mass_kg": 2.5, "object_mass_source": "seq.npz"}
    return seq, Labels(a, labels.quality, labels.meta), info


def _expected(labels: Labels, seq) -> dict[str, np.ndarray]:
    out = dict(labels.arrays)
    out.update(root_pos=seq.root_pos_m, root_orient=seq.root_orient, pose_body=seq.pose_body)
    if seq.obj is not None:
        out.update({k: getattr(seq.obj, f) for k, f in OBJECT_MOTION.items()})
    return out


def _assert_same(got: dict, want: dict) -> None:
    assert sorted(got) == sorted(want)
    for key, value in want.items():
        assert got[key].dtype.kind == np.asarray(value).dtype.kind, key
        np.testing.assert_array_equal(got[key], value, err_msg=key, strict=True)


def _leftovers(directory) -> list[str]:
    return sorted(os.listdir(directory))


# ---- the schema ---------------------------------------------------------------------------


def test_schema_lists_every_label_and_describes_each_dataset():
    schema = load_schema("labels_h5", LABELS_H5_VERSION)
    datasets = schema["datasets"]
    from_labels = {k for k, s in datasets.items() if s["source"] == "labels"}
    assert from_labels == (set(OUTPUT_KEYS) - {"meta"}) | set(EXTRA_KEYS) | set(OBJECT_SCENE_KEYS)
    assert {k for k, s in datasets.items() if s["source"] == "motion"} == set(MOTION_KEYS)
    assert {k for k, s in datasets.items() if s["source"] == "object"} == set(OBJECT_MOTION)
    frames = set(schema["conventions"]) | {None}
    for key, spec in datasets.items():
        assert {"dtype", "shape", "unit", "frame", "meaning", "required"} <= set(spec), key
        assert spec["frame"] in frames, key
        assert all(isinstance(d, int) or d in schema["dims"] for d in spec["shape"]), key
    (group,) = schema["groups"]
    optional = {k for k, s in datasets.items() if not s["required"]}
    # scene_offset_m came after v1's first files: optional, so that those still read
    assert optional - {"scene_offset_m"} == set(group["all_or_none"])
    assert set(group["all_or_none"]) == set(OBJECT_SCENE_KEYS) | set(OBJECT_MOTION)
    assert "scene_offset_m" in optional
    assert set(schema["root_attributes"]) >= {
        "schema",
        "schema_version",
        "forcelabel_version",
        "config_digest",
    }
    assert schema["root_attributes"]["schema"]["value"] == label_store.SCHEMA_ID


# ---- round trip -----------------------------------------------------------------------------


def test_round_trip_gives_back_every_array_and_attribute(labelled, tmp_path):
    seq, labels = labelled
    path = write_shard(tmp_path / "shard.h5", [("stand_01", labels, seq, INFO)])
    assert _leftovers(tmp_path) == ["shard.h5"]
    with open_dataset(path) as ds:
        assert ds.names == ["stand_01"] and len(ds) == 1 and "stand_01" in ds
        assert ds.num_frames("stand_01") == T
        _assert_same(ds.read("stand_01"), _expected(labels, seq))
        attrs = ds.attrs("stand_01")
        assert attrs["meta"] == json.loads(json.dumps(labels.meta))
        assert attrs["quality"] == json.loads(json.dumps(labels.quality))
        assert attrs["info"] == INFO
        assert (attrs["name"], attrs["num_frames"], attrs["fps"]) == ("stand_01", T, 30.0)
        root = ds.root_attrs
        assert root["schema"] == "forcelabel.labels_h5" and root["kind"] == "shard"
        assert root["schema_version"] == LABELS_H5_VERSION == ds.schema_version
        assert root["config_digest"] == labels.meta["config_digest"] == CFG.digest()
        assert root["forcelabel_version"] == labels.meta["forcelabel_version"]
        assert json.loads(root["config"]) == json.loads(json.dumps(CFG.to_dict()))
    with h5py.File(path, "r") as f:  # the layout the module docstring chose
        tau = f["sequences/stand_01/tau"]
        assert tau.chunks == (min(CHUNK_FRAMES, T), 75) and tau.compression == COMPRESSION
        assert f["sequences/stand_01/lambda_s"].chunks[1:] == labels.arrays["lambda_s"].shape[1:]


def test_round_trip_with_an_object(with_object, tmp_path):
    seq, labels, info = with_object
    path = write_shard(tmp_path / "obj.h5", [("box_lift", labels, seq, info)])
    with open_dataset(path) as ds:
        got = ds.read("box_lift")
        _assert_same(got, _expected(labels, seq))
        assert set(OBJECT_SCENE_KEYS) | set(OBJECT_MOTION) <= set(ds.keys("box_lift"))
        assert got["obj_rot"].shape == (T, 3, 3) and got["names_obj_s"].shape == (8,)
        assert ds.attrs("box_lift")["info"]["object_mass_kg"] == 2.5


def test_window_reads_equal_the_slice_and_read_only_the_window(labelled, tmp_path, monkeypatch):
    seq, labels = labelled
    path = write_shard(tmp_path / "shard.h5", [("a", labels, seq, INFO)])
    full = _expected(labels, seq)
    per_frame = {k for k, v in full.items() if k[:5] != "names"}
    with open_dataset(path) as ds:
        for start, stop in [(0, T), (0, 1), (T - 1, T), (7, 7), (5, 37), (11, None)]:
            window = ds.read("a", start=start, stop=stop)
            for key, value in full.items():
                want = value[start:stop] if key in per_frame else value
                np.testing.assert_array_equal(window[key], want, err_msg=key, strict=True)
        picked = ds.read("a", keys=["tau", "names_s"], start=3, stop=9)
        assert sorted(picked) == ["names_s", "tau"] and picked["tau"].shape == (6, 75)

        calls = []
        original = h5py.Dataset.__getitem__

        def spy(self, args, *rest, **kw):
            calls.append((self.name.rsplit("/", 1)[-1], args))
            return original(self, args, *rest, **kw)

        monkeypatch.setattr(h5py.Dataset, "__getitem__", spy)
        ds.read("a", start=10, stop=30)
    reads = {key: args for key, args in calls if key in per_frame}
    assert set(reads) == per_frame
    assert all(args == slice(10, 30) for args in reads.values()), reads


def test_bad_reads_are_refused_with_what_exists(labelled, tmp_path):
    seq, labels = labelled
    path = write_shard(tmp_path / "shard.h5", [("stand_01", labels, seq, INFO)])
    with open_dataset(path) as ds:
        with pytest.raises(LabelStoreError, match=r"0 <= start <= stop <= T = 48"):
            ds.read("stand_01", start=40, stop=49)
        with pytest.raises(LabelStoreError, match=r"0 <= start <= stop <= T"):
            ds.read("stand_01", start=-1)
        with pytest.raises(LabelStoreError, match=r"no dataset 'lambda'.*lambda_s"):
            ds.read("stand_01", keys=["lambda"])
        with pytest.raises(LabelStoreError, match=r"no sequence 'stand_1'.*'stand_01'"):
            ds.num_frames("stand_1")


def test_large_meta_attribute_round_trips(labelled, tmp_path):
    """HDF5's compact attribute storage stops at 64 KiB; a large meta must still fit."""
    seq, labels = labelled
    meta = labels.meta | {"notes": "x" * 200_000}
    path = write_shard(tmp_path / "big.h5", [("a", Labels(labels.arrays, {}, meta), seq, {})])
    with open_dataset(path) as ds:
        assert ds.attrs("a")["meta"]["notes"] == "x" * 200_000


# ---- validation -----------------------------------------------------------------------------


def _with(labels: Labels, **changes) -> Labels:
    arrays = {k: v for k, v in (dict(labels.arrays) | changes).items() if v is not None}
    return Labels(arrays, labels.quality, labels.meta)


@pytest.mark.parametrize(
    "change, key, words",
    [
        (lambda a: {"lambda_s": a["lambda_s"][:, :-1]}, "lambda_s", "Cs = 18"),
        (lambda a: {"tau": a["tau"][:-1]}, "tau", "frame count mismatch"),
        (lambda a: {"H": a["H"][:, :5]}, "H", "axis 1 has size 5, not 6"),
        (lambda a: {"points_o": a["points_o"][..., 0]}, "points_o", "3 dimensions"),
        (lambda a: {"A": a["A"].astype(np.int64)}, "A", "wrong dtype"),
        (lambda a: {"names_s": np.arange(18)}, "names_s", "expected str"),
        (lambda a: {"tau": None}, "tau", "missing required"),
        (lambda a: {"taus": a["tau"]}, "taus", "did you mean 'tau'"),
        (lambda a: {"obj_scene_force": a["H"][:, :3]}, "A_obj", "object group"),
    ],
)
def test_validation_names_the_sequence_the_key_and_the_problem(
    labelled, tmp_path, change, key, words
):
    seq, labels = labelled
    bad = _with(labels, **change(labels.arrays))
    path = tmp_path / "shard.h5"
    with pytest.raises(LabelStoreError) as err:
        write_shard(path, [("good", labels, seq, INFO), ("bad_one", bad, seq, INFO)])
    message = str(err.value)
    assert str(path) in message and f"sequence 'bad_one': key '{key}'" in message
    assert words in message and "'good'" not in message
    assert _leftovers(tmp_path) == []


def test_object_keys_are_checked_against_their_point_count(with_object, tmp_path):
    seq, labels, info = with_object
    bad = _with(labels, lambda_obj_s=labels.arrays["lambda_obj_s"][:, :5])
    with pytest.raises(LabelStoreError, match=r"key 'lambda_obj_s'.*Cos = 8"):
        write_shard(tmp_path / "x.h5", [("box", bad, seq, info)])
    no_object = dataclasses.replace(seq, obj=None)  # object labels, but no object motion
    with pytest.raises(LabelStoreError, match=r"key 'obj_rot': the object group"):
        write_shard(tmp_path / "x.h5", [("box", labels, no_object, info)])
    assert _leftovers(tmp_path) == []


def test_records_must_share_one_config_and_unique_names(labelled, tmp_path):
    seq, labels = labelled
    other = Labels(labels.arrays, labels.quality, labels.meta | {"config_digest": "f00"})
    with pytest.raises(LabelStoreError, match=r"mixed config_digest.*'f00': b"):
        write_shard(tmp_path / "x.h5", [("a", labels, seq, {}), ("b", other, seq, {})])
    with pytest.raises(LabelStoreError, match=r"'a': duplicate name"):
        write_shard(tmp_path / "x.h5", [("a", labels, seq, {}), ("a", labels, seq, {})])
    with pytest.raises(LabelStoreError, match=r"info field 'object_mass_kg'.*expected float"):
        write_shard(tmp_path / "x.h5", [("a", labels, seq, {"object_mass_kg": "2 kg"})])
    with pytest.raises(LabelStoreError, match=r"sequence name 'a/b'"):
        write_shard(tmp_path / "x.h5", [("a/b", labels, seq, {})])
    with pytest.raises(LabelStoreError, match="no sequences"):
        write_shard(tmp_path / "x.h5", [])
    assert _leftovers(tmp_path) == []


# ---- failures leave nothing behind ---------------------------------------------------------


@pytest.mark.skipif(os.name != "posix" or os.geteuid() == 0, reason="root ignores permissions")
def test_unwritable_directory(labelled, tmp_path):
    seq, labels = labelled
    out = tmp_path / "ro"
    out.mkdir()
    out.chmod(0o500)
    try:
        with pytest.raises(LabelStoreError, match=r"ro/shard\.h5: cannot write.*ermission denied"):
            write_shard(out / "shard.h5", [("a", labels, seq, INFO)])
        assert _leftovers(out) == []
    finally:
        out.chmod(0o700)


def test_permission_denied_is_reported_with_the_path(labelled, tmp_path, monkeypatch):
    """The same failure as above, simulated, so it is checked when the tests run as root."""
    seq, labels = labelled

    def refuse(name, *args, **kwargs):
        raise PermissionError(errno.EACCES, os.strerror(errno.EACCES), str(name))

    monkeypatch.setattr(label_store.h5py, "File", refuse)
    with pytest.raises(LabelStoreError, match=r"shard\.h5: cannot write the label shard: .*13"):
        write_shard(tmp_path / "shard.h5", [("a", labels, seq, INFO)])
    assert _leftovers(tmp_path) == []


def _fail_create_dataset(monkeypatch):
    original = h5py.Group.create_dataset
    count = [0]

    def create_dataset(self, *args, **kwargs):
        count[0] += 1
        if count[0] == 5:  # mid-write: four datasets are already in the file
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
        return original(self, *args, **kwargs)

    monkeypatch.setattr(h5py.Group, "create_dataset", create_dataset)


def _fail_os(name):
    def patch(monkeypatch):
        def fail(*args):
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))

        monkeypatch.setattr(label_store.os, name, fail)

    return patch


@pytest.mark.parametrize(
    "fail",
    [_fail_create_dataset, _fail_os("fsync"), _fail_os("replace")],
    ids=["mid-write", "fsync", "rename"],
)
def test_failed_write_leaves_no_file_and_keeps_the_old_shard(labelled, tmp_path, monkeypatch, fail):
    seq, labels = labelled
    path = write_shard(tmp_path / "shard.h5", [("old", labels, seq, INFO)])
    before = path.read_bytes()
    fail(monkeypatch)
    with pytest.raises(LabelStoreError) as err:
        write_shard(path, [("new", labels, seq, INFO), ("new_2", labels, seq, INFO)])
    assert f"{path}: cannot write the label shard: [Errno 28] No space left" in str(err.value)
    monkeypatch.undo()
    assert _leftovers(tmp_path) == ["shard.h5"] and path.read_bytes() == before
    with open_dataset(path) as ds:
        assert ds.names == ["old"]


# ---- the index ------------------------------------------------------------------------------


def test_index_presents_two_shards_as_one_and_survives_a_move(
    labelled, with_object, tmp_path, monkeypatch
):
    seq, labels = labelled
    oseq, olabels, oinfo = with_object
    root = tmp_path / "store"
    (root / "shards").mkdir(parents=True)
    a = write_shard(root / "shards" / "a.h5", [("s1", labels, seq, INFO), ("s2", labels, seq, {})])
    b = write_shard(root / "shards" / "b.h5", [("box", olabels, oseq, oinfo)])
    index = build_index(root, [a, b])
    assert index == root / "dataset.h5" and _leftovers(root) == ["dataset.h5", "shards"]
    with h5py.File(index, "r") as f:
        link = f["sequences"].get("box", getlink=True)
        assert isinstance(link, h5py.ExternalLink) and link.filename == "shards/b.h5"
    moved = tmp_path / "elsewhere" / "store"
    moved.parent.mkdir()
    shutil.move(root, moved)
    monkeypatch.chdir(tmp_path)  # relative links resolve from the index's directory, not here
    with open_dataset(moved / "dataset.h5") as ds:
        assert ds.names == ["box", "s1", "s2"] and len(ds) == 3
        assert [ds.num_frames(n) for n in ds.names] == [T, T, T]
        assert ds.root_attrs["kind"] == "index"
        assert ds.config_digest == labels.meta["config_digest"]
        assert ds.forcelabel_version == labels.meta["forcelabel_version"]
        _assert_same(ds.read("s2"), _expected(labels, seq))
        _assert_same(ds.read("box"), _expected(olabels, oseq))
        np.testing.assert_array_equal(
            ds.read("box", ["lambda_obj_s"], 4, 9)["lambda_obj_s"],
            olabels.arrays["lambda_obj_s"][4:9],
        )
        assert ds.attrs("box")["info"] == oinfo and ds.attrs("s1")["info"] == INFO


def test_index_refuses_duplicates_mixed_configs_and_mixed_versions(labelled, tmp_path):
    seq, labels = labelled
    a = write_shard(tmp_path / "a.h5", [("s1", labels, seq, {})])
    b = write_shard(tmp_path / "b.h5", [("s1", labels, seq, {})])
    with pytest.raises(LabelStoreError, match=r"'s1' is in two shards: .*a\.h5 and .*b\.h5"):
        build_index(tmp_path, [a, b])
    other = Labels(labels.arrays, labels.quality, labels.meta | {"config_digest": "f00"})
    c = write_shard(tmp_path / "c.h5", [("s3", other, seq, {})])
    with pytest.raises(LabelStoreError, match=r"shards differ in config_digest"):
        build_index(tmp_path, [a, c])
    d = write_shard(tmp_path / "d.h5", [("s4", labels, seq, {})])
    with h5py.File(d, "r+") as f:
        f.attrs["schema_version"] = np.int64(2)
    with pytest.raises(LabelStoreError, match=r"shards differ in schema_version \(1 in .*2 in"):
        build_index(tmp_path, [a, d])
    with pytest.raises(LabelStoreError, match=r"d\.h5: labels_h5 schema_version 2"):
        build_index(tmp_path, [d])
    index = build_index(tmp_path, [a], index_name="one.h5")
    with pytest.raises(LabelStoreError, match=r"one\.h5: is a label store 'index', not a shard"):
        build_index(tmp_path, [index])
    assert sorted(p for p in _leftovers(tmp_path) if p != "one.h5") == [
        "a.h5",
        "b.h5",
        "c.h5",
        "d.h5",
    ]


def test_index_names_a_missing_shard(labelled, tmp_path):
    seq, labels = labelled
    a = write_shard(tmp_path / "a.h5", [("s1", labels, seq, {})])
    b = write_shard(tmp_path / "b.h5", [("s2", labels, seq, {})])
    index = build_index(tmp_path, [a, b])
    b.unlink()
    with open_dataset(index) as ds:
        assert ds.names == ["s1", "s2"] and ds.read("s1", "tau", 0, 2)["tau"].shape == (2, 75)
        with pytest.raises(LabelStoreError, match=r"'s2' \(external link to b\.h5\) cannot be"):
            ds.read("s2")


# ---- the reader refuses what it cannot read ------------------------------------------------


def test_reader_refuses_unknown_schema_versions_and_foreign_files(labelled, tmp_path):
    seq, labels = labelled
    path = write_shard(tmp_path / "shard.h5", [("a", labels, seq, INFO)])
    with h5py.File(path, "r+") as f:
        f.attrs["schema_version"] = np.int64(7)
    with pytest.raises(LabelStoreError) as err:
        open_dataset(path)
    message = str(err.value)
    assert str(path) in message and "schema_version 7" in message and "version 1" in message
    with h5py.File(path, "r+") as f:
        del f.attrs["schema_version"]
    with pytest.raises(LabelStoreError, match=r"schema_version missing is not supported"):
        open_dataset(path)
    with h5py.File(path, "r+") as f:
        f.attrs["schema"] = "someone.else"
    with pytest.raises(LabelStoreError, match=r"not a forcelabel label store.*'someone\.else'"):
        open_dataset(path)
    with h5py.File(tmp_path / "plain.h5", "w") as f:
        f["x"] = np.zeros(3)
    with pytest.raises(LabelStoreError, match=r"plain\.h5: .*'schema' is missing"):
        open_dataset(tmp_path / "plain.h5")
    (tmp_path / "text.h5").write_text("not hdf5")
    with pytest.raises(LabelStoreError, match=r"text\.h5: cannot open as HDF5"):
        open_dataset(tmp_path / "text.h5")
    with pytest.raises(LabelStoreError, match=r"absent\.h5: cannot open: no such file"):
        open_dataset(tmp_path / "absent.h5")


# ---- processes ------------------------------------------------------------------------------


def _child_reads(ds, queue):
    try:
        inherited = ds._file
        window = ds.read("s2", start=3, stop=43)
        queue.put((os.getpid(), ds._pid, ds._file is not inherited, window))
    except BaseException as exc:  # report, so the parent's assertion shows it
        queue.put(repr(exc))


@pytest.mark.skipif(sys.platform != "linux", reason="fork start method")
def test_a_forked_worker_opens_its_own_handle(labelled, tmp_path):
    seq, labels = labelled
    a = write_shard(tmp_path / "a.h5", [("s1", labels, seq, {})])
    b = write_shard(tmp_path / "b.h5", [("s2", labels, seq, {})])
    ds = open_dataset(build_index(tmp_path, [a, b]))
    want = {k: v[3:43] if k[:5] != "names" else v for k, v in _expected(labels, seq).items()}
    _assert_same(ds.read("s2", start=3, stop=43), want)  # the parent's handles are open
    ctx = multiprocessing.get_context("fork")
    queue = ctx.Queue()
    child = ctx.Process(target=_child_reads, args=(ds, queue))
    child.start()
    result = queue.get(timeout=120)
    child.join(60)
    assert not isinstance(result, str), result
    pid, handle_pid, reopened, window = result
    assert child.exitcode == 0 and pid == handle_pid == child.pid and reopened
    _assert_same(window, want)
    _assert_same(ds.read("s2", start=3, stop=43), want)  # the parent is unaffected
    again = pickle.loads(pickle.dumps(ds))  # what a spawned worker receives: the path
    assert again._file is None
    _assert_same(again.read("s2", start=3, stop=43), want)
    again.close()
    ds.close()


# ---- the command line -----------------------------------------------------------------------


def test_cli_solve_writes_a_one_sequence_shard(tmp_path, capsys):
    path, cfg = standing_files(tmp_path, 20)
    out = tmp_path / "labels.h5"
    assert main(["solve", str(path), "-o", str(out), "--config", str(cfg)]) == 0
    assert str(out) in capsys.readouterr().out
    npz = tmp_path / "labels.npz"
    assert main(["solve", str(path), "-o", str(npz), "--config", str(cfg)]) == 0
    assert _leftovers(tmp_path) == ["cfg.toml", "labels.h5", "labels.npz", "stand_seq.npz"]
    with open_dataset(out) as ds, np.load(npz) as ref:
        (name,) = ds.names
        assert name == "synthetic_seed0" and ds.num_frames(name) == 20
        got = ds.read(name)
        for key in sorted(set(ref.files) - {"meta"}):
            np.testing.assert_array_equal(got[key], ref[key], err_msg=key)
        np.testing.assert_array_equal(got["root_pos"], read_sequence(path).root_pos_m)
        meta = ds.attrs(name)["meta"]
        assert meta["config"]["solver"]["window_frames"] == 20
        assert (
            ds.config_digest
            == meta["config_digest"]
            == json.loads(str(ref["meta"]))["config_digest"]
        )


def test_cli_refuses_other_output_suffixes(tmp_path, capsys):
    path = write_npz(tmp_path / "seq.npz", random_smooth_motion(20))
    assert main(["solve", str(path), "-o", str(tmp_path / "labels.hdf")]) == 2
    assert "must be .npz or .h5" in capsys.readouterr().err
