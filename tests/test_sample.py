"""The bundled sample (``pipelines/sample_data``, written by ``pipelines/sample.py``).

It is OMOMO's file layout, read by the OMOMO adapter; each sequence is a MuJoCo run with known
forces. Checked: the files are there and small, the adapter reads every sequence without an
error and the contract validator accepts it, both splits are present, the masses are the
simulated ones, the joint positions after the adapter's conversion and forcelabel's forward
kinematics are the simulated ones, the labeller's default body for the sample is the simulated
body, and a fresh simulation of one sequence reproduces the bundled files (so the sample is
not stale against ``pipelines/simulate.py``).
"""

from __future__ import annotations

import warnings

import joblib
import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from forcelabel.body import build_body
from forcelabel.rest_frame import rest_frame_axes
from forcelabel.sequence import validate_sequence
from pipelines import omomo, sample

MAX_SAMPLE_BYTES = 5 * 1024 * 1024
"""The sample is committed: keep it under 5 MB."""
FK_TOL_M = 1e-6
"""Joint positions of the adapter's arrays vs the simulator's (the issue's bound). The chain is
exact in float64 (measured 1e-16 m against a fresh run); against the float32 ``joint_pos``
of the truth files the rounding is ≤ 1.2e-7 m at 2 m from the origin (measured 6e-8)."""
POSE_TOL = 1e-12
"""Object pose and OMOMO entries against a fresh run on the same code: float64 round-off only."""
SEGMENT_RTOL = 1e-12
"""Body built from the sample vs the simulated body: the same de Leva computation."""


@pytest.fixture(scope="module")
def items():
    return list(sample.iter_sequences())


def test_layout_and_size():
    root = sample.SAMPLE_DIR
    for filename in omomo.SPLIT_FILES.values():
        assert (root / filename).is_file()
    for obj in {s.object for s in sample.SEQUENCES}:
        assert (root / omomo.OBJECTS_DIR / f"{obj}_cleaned_simplified.obj").is_file()
    truth = sorted(p.stem for p in (root / sample.TRUTH_DIR).iterdir())
    assert truth == sorted(s.name for s in sample.SEQUENCES)
    total = sum(p.stat().st_size for p in root.rglob("*") if p.is_file())
    assert 0 < total < MAX_SAMPLE_BYTES


def test_masses_are_the_simulated_boxes():
    pytest.importorskip("mujoco")
    assert (sample.SAMPLE_DIR / sample.MASSES_FILE).read_text() == sample.masses_toml()
    masses = omomo.load_masses(sample.SAMPLE_DIR / sample.MASSES_FILE)
    for name, box in sample.sample_boxes().items():
        assert masses[name].mass_kg == box.mass_kg


def test_adapter_reads_every_sequence(items):
    assert [it.name for it in items] == [s.name for s in sample.SEQUENCES]
    masses = omomo.load_masses(sample.SAMPLE_DIR / sample.MASSES_FILE)
    for it, spec in zip(items, sample.SEQUENCES):
        assert it.error is None, it.error
        seq = validate_sequence(it.arrays, it.source)
        assert seq.num_frames == round(spec.duration_s * 30) + 1 and seq.fps_hz == 30.0
        assert it.info["split"] == spec.split and it.info["subject"] == spec.subject
        assert it.info["obj_mass_kg"] == masses[spec.object].mass_kg == seq.obj.mass_kg
        assert it.info["obj_mass_source"].startswith("override:")
        assert it.info["obj_mass_source"].endswith(sample.MASSES_FILE)
        assert it.info["truth"].endswith(f"{it.name}.npz")
    splits = {it.info["split"] for it in items}
    assert splits == {"train", "test"}
    assert [it.name for it in sample.iter_sequences(split="test")] == [
        s.name for s in sample.SEQUENCES if s.split == "test"
    ]


def test_joint_positions_are_the_simulated_ones(items):
    for it in items:
        truth = np.load(it.info["truth"])
        jp = sample.joint_positions(it.arrays)
        assert np.abs(jp - truth["joint_pos"]).max() < FK_TOL_M, it.name


def test_default_body_is_the_simulated_body(items):
    pytest.importorskip("mujoco")
    from pipelines.simulate import nominal_body

    ref = nominal_body().segments
    seq = validate_sequence(items[0].arrays, items[0].source)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # (no warning expected: body_masses.toml gives 75 kg)
        body = build_body(seq)
    np.testing.assert_allclose(body.segments.mass_kg, ref.mass_kg, rtol=SEGMENT_RTOL)
    np.testing.assert_allclose(body.segments.com_m, ref.com_m, rtol=SEGMENT_RTOL, atol=1e-15)
    # The simulated body is de Leva on SMPL's exact axes, the labeller's on the axes it infers
    # from the skeleton (0.41° away, forcelabel.rest_frame): an inertia turned by θ changes by
    # at most 2 sin θ of its largest moment (measured: 0.71 sin θ)
    theta = Rotation.from_matrix(rest_frame_axes(seq.rest_offsets_m)).magnitude()
    largest = np.linalg.eigvalsh(ref.inertia_kgm2)[:, -1]
    change = np.abs(body.segments.inertia_kgm2 - ref.inertia_kgm2).max(axis=(1, 2))
    assert np.all(change <= 2 * np.sin(theta) * largest)


def test_resting_box_truth_and_clearance(items):
    for it, spec in zip(items, sample.SEQUENCES):
        truth = np.load(it.info["truth"])
        if spec.scenario != "a":
            assert str(truth["box_truth"]) == "simulated"
            continue
        assert str(truth["box_truth"]).startswith("analytic")
        m = float(truth["obj_mass"])
        frames = truth["time_s"].shape[0]
        np.testing.assert_allclose(truth["box_floor_force"], np.tile([0, 0, m * 9.81], (frames, 1)))
        assert np.all(truth["box_hand_force"] == 0) and np.all(truth["object_force"] == 0)
        seq = validate_sequence(it.arrays, it.source)
        assert np.ptp(seq.obj.trans_m, axis=0).max() == 0.0
        lowest = (seq.obj.verts_m @ seq.obj.rot[0].T + seq.obj.trans_m[0])[:, 2].min()
        assert lowest == 0.0  # on the ground plane


def test_fresh_simulation_reproduces_the_bundled_sequence(items):
    """Simulate the shortest sequence again (~3 s): the adapter's joint positions equal the
    simulator's seq.npz ones after FK, the object pose is the simulated box pose, and the
    bundled entry and truth are what the generator writes today."""
    pytest.importorskip("mujoco")
    spec = min(sample.SEQUENCES, key=lambda s: s.duration_s)
    item = next(it for it in items if it.name == spec.name)
    run = sample.simulate_sequence(spec)
    sim_joints = sample.joint_positions(run.seq)
    assert np.abs(sample.joint_positions(item.arrays) - sim_joints).max() < FK_TOL_M
    np.testing.assert_allclose(item.arrays["obj_rot"], run.seq["obj_rot"], atol=POSE_TOL)
    np.testing.assert_allclose(item.arrays["obj_trans"], run.seq["obj_trans"], atol=POSE_TOL)
    np.testing.assert_array_equal(item.arrays["obj_verts"], run.seq["obj_verts"])

    hint = "stale sample: regenerate with python -m pipelines.sample --out pipelines/sample_data"
    bundled = joblib.load(sample.SAMPLE_DIR / omomo.SPLIT_FILES[spec.split])
    entry = next(e for e in bundled.values() if e["seq_name"] == spec.name)
    assert sorted(entry) == sorted(run.record), hint
    for key, value in run.record.items():
        if isinstance(value, np.ndarray):
            np.testing.assert_allclose(entry[key], value, atol=POSE_TOL, err_msg=hint)
        else:
            assert entry[key] == value, hint
    truth = np.load(item.info["truth"])
    assert sorted(truth.files) == sorted(run.truth), hint
    for key in ("ground_force", "object_force", "joint_torque", "joint_pos"):
        np.testing.assert_allclose(truth[key], run.truth[key], rtol=1e-5, atol=1e-4, err_msg=hint)


def test_quality_reports_the_hands_squeeze_against_issue_8s_limit(items):
    """The carried box (c) and the pushed one (d): the quality's largest summed hand normal
    force over ``3 m (g + |a|) + 20 N`` is the one the labels' hand forces make (each point's
    force along the object's outward normal there), and below 1: no squeeze. The box resting
    beside the person (a) is not touched: 0 (below 1e-6)."""
    from forcelabel.config import Config
    from forcelabel.labeling import SQUEEZE_FACTOR, label_sequence, prepare_stages

    for it, spec in zip(items, sample.SEQUENCES):
        if it.name not in ("sub1_smallbox_000", "sub1_largebox_001", "sub2_smallbox_003"):
            continue
        seq = validate_sequence(it.arrays, it.source)
        labels = label_sequence(seq)
        quality = labels.quality
        stages = prepare_stages(seq, Config(), None)
        normal = np.einsum("tci,tci->tc", labels.arrays["lambda_o"], stages.hand_in.normal)
        squeeze = np.maximum(normal, 0.0).sum(axis=1)
        g = float(np.linalg.norm(seq.gravity_mps2))
        acc_norm = np.linalg.norm(stages.obj_dyn.acom_W, axis=1)
        limit = SQUEEZE_FACTOR * seq.obj.mass_kg * (g + acc_norm) + 20.0
        assert quality["hand_squeeze_N_max"] == pytest.approx(squeeze.max(), rel=1e-9, abs=1e-9)
        ratio = quality["hand_squeeze_ratio_max"]
        assert ratio == pytest.approx((squeeze / limit).max(), rel=1e-9, abs=1e-12)
        if spec.scenario == "a":
            assert ratio < 1e-6
        else:
            assert 0.0 < ratio < 1.0, it.name
