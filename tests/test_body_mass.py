"""A body mass from the skeleton's stature when the data gives none (forcelabel.body_mass)."""

from __future__ import annotations

import warnings

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from forcelabel.body import DEFAULT_BODY_MASS_KG, build_body
from forcelabel.body_mass import (
    ADULT_BMI_KG_M2,
    MASS_SOURCES,
    estimate_body_mass,
    mass_record,
    rest_stature_m,
)
from forcelabel.errors import BodyModelError
from forcelabel.skeleton import PARENTS
from pipelines.synthetic import nominal_rest_offsets
from tests.helpers import make_sequence


def drillis_skeleton(stature_m: float) -> np.ndarray:
    """Rest offsets (24, 3) m, y up, z forward, of a standing T-pose laid out on Drillis &
    Contini's proportions (Winter 2009 Fig. 4.1) for a stature ``stature_m``: ankle 0.039 H,
    knee 0.285 H, hip 0.530 H, shoulder 0.818 H above the floor, shoulder width 0.259 H, upper
    arm 0.186 H, forearm 0.146 H, hand 0.108 H. Trunk joints between them (not used by the
    stature)."""
    H = stature_m
    s = 0.259 / 2  # shoulder half-width / H
    p = {
        0: (0.0, 0.575, 0.0),
        1: (0.045, 0.530, 0.0), 2: (-0.045, 0.530, 0.0),
        3: (0.0, 0.630, -0.005), 6: (0.0, 0.700, -0.005), 9: (0.0, 0.735, 0.0),
        4: (0.045, 0.285, 0.005), 5: (-0.045, 0.285, 0.005),
        7: (0.045, 0.039, -0.01), 8: (-0.045, 0.039, -0.01),
        10: (0.05, 0.015, 0.08), 11: (-0.05, 0.015, 0.08),
        12: (0.0, 0.845, -0.005), 15: (0.0, 0.900, 0.01),
        13: (0.04, 0.800, 0.0), 14: (-0.04, 0.800, 0.0),
        16: (s, 0.818, 0.0), 17: (-s, 0.818, 0.0),
        18: (s + 0.186, 0.818, 0.0), 19: (-s - 0.186, 0.818, 0.0),
        20: (s + 0.332, 0.818, 0.0), 21: (-s - 0.332, 0.818, 0.0),
        22: (s + 0.386, 0.818, 0.0), 23: (-s - 0.386, 0.818, 0.0),
    }  # fmt: skip
    joints = H * np.array([p[j] for j in range(24)])
    offsets = np.zeros((24, 3))
    for j in range(1, 24):
        offsets[j] = joints[j] - joints[PARENTS[j]]
    return offsets


def test_the_177_m_skeleton_of_a_70_kg_body_is_estimated_within_10_percent():
    """The issue's check. A 70 kg person of 1.77 m has a BMI of 22.3, below the adult mean the
    estimate uses (24.3): 76.1 kg, +8.8 %, inside the 10 % asked for and inside the spread."""
    offsets = drillis_skeleton(1.77)
    # the pelvis → head axis leans 0.6° forward of vertical: the span shrinks by ~1e-4
    assert rest_stature_m(offsets) == pytest.approx(1.77, abs=0.002)
    estimate = estimate_body_mass(offsets)
    assert estimate.mass_kg == pytest.approx(70.0, rel=0.10)
    assert estimate.mass_kg == pytest.approx(24.3 * 1.77**2, rel=0.003)
    lo, hi = estimate.range_kg
    assert lo < 70.0 < hi


def test_stature_does_not_depend_on_the_rest_frame():
    """Measured along the skeleton's own pelvis → head axis: any rotated rest frame (z up,
    a random one) gives the same stature."""
    for offsets in (drillis_skeleton(1.62), nominal_rest_offsets()):
        ref = rest_stature_m(offsets)
        for seed in range(3):
            R = Rotation.random(random_state=seed).as_matrix()
            assert rest_stature_m(offsets @ R.T) == pytest.approx(ref, rel=1e-12)
        z_up = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, -1.0], [0.0, 1.0, 0.0]])
        assert rest_stature_m(offsets @ z_up.T) == pytest.approx(ref, rel=1e-12)


def test_nominal_smpl_skeleton_has_an_adult_stature_and_scales():
    offsets = nominal_rest_offsets()
    stature = rest_stature_m(offsets)
    assert 1.65 < stature < 1.78  # SMPL's neutral template: an average adult
    assert rest_stature_m(1.1 * offsets) == pytest.approx(1.1 * stature, rel=1e-12)
    male, female = estimate_body_mass(offsets, "male"), estimate_body_mass(offsets, "female")
    assert male.mass_kg == pytest.approx(ADULT_BMI_KG_M2["male"] * stature**2, rel=1e-12)
    assert female.mass_kg > male.mass_kg  # the women's mean BMI is the higher one (24.4)


def test_implausible_stature_and_gender_are_refused():
    with pytest.raises(BodyModelError, match="stature"):
        estimate_body_mass(100.0 * nominal_rest_offsets())  # centimetres
    with pytest.raises(BodyModelError, match="gender"):
        estimate_body_mass(nominal_rest_offsets(), "child")


def test_body_without_mass_gets_the_stature_estimate_with_a_warning():
    seq = make_sequence(5, body_mass=None, gender=np.array("male"))
    with pytest.warns(UserWarning, match=r"estimated .* kg from the skeleton's stature"):
        body = build_body(seq)
    expected = estimate_body_mass(seq.rest_offsets_m, "male")
    assert body.total_mass_kg == pytest.approx(expected.mass_kg, rel=1e-12)
    record = mass_record(body.segments, body.total_mass_kg)
    assert record["source"] == "stature" and record["estimated"] is True
    assert record["stature_m"] == pytest.approx(expected.stature_m)
    assert record["bmi_kg_m2"] == 24.2


def test_given_mass_is_the_file_source_and_is_not_warned():
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        body = build_body(make_sequence(5, body_mass=np.array(62.5)))
    record = mass_record(body.segments, body.total_mass_kg)
    assert record == {"kg": pytest.approx(62.5), "source": "file", "estimated": False}
    assert set(MASS_SOURCES) >= {record["source"]}


def test_skeleton_without_a_stature_falls_back_to_the_default(monkeypatch):
    """A skeleton whose stature is outside the human range (here: the range narrowed below
    it) gets the 75 kg default, said so in the warning and the record."""
    import forcelabel.body_mass as body_mass

    monkeypatch.setattr(body_mass, "STATURE_RANGE_M", (2.0, 2.6))
    seq = make_sequence(5, body_mass=None)
    with pytest.warns(UserWarning, match="assuming 75.0 kg"):
        body = build_body(seq)
    assert body.total_mass_kg == pytest.approx(DEFAULT_BODY_MASS_KG, rel=1e-12)
    record = mass_record(body.segments, body.total_mass_kg)
    assert record["source"] == "default" and record["estimated"] is True
    assert "stature" in record["why"]


def test_model_volume_is_the_source_with_a_model_file_and_no_mass(tmp_path):
    from tests.synthetic_body_model import boxes_model, write_model_npz

    path = write_model_npz(tmp_path / "SMPL_TEST.npz", boxes_model(24, seed=1)["arrays"])
    body = build_body(make_sequence(5, betas=np.zeros(10), body_mass=None), body_model_file=path)
    assert mass_record(body.segments, body.total_mass_kg)["source"] == "model_volume"
    body = build_body(
        make_sequence(5, betas=np.zeros(10), body_mass=np.array(70.0)), body_model_file=path
    )
    record = mass_record(body.segments, body.total_mass_kg)
    assert record["source"] == "file" and record["kg"] == pytest.approx(70.0)


# ---- through forcelabel label: the manifest, the summary, the shard's meta, the report -------


def mass_sequences(data_root=None, *, body_masses=None, split=None, only=None, limit=None):
    """Three standing sequences without ``body_mass``; a ``body_masses`` file (keys: names)
    gives some of them one, the way the dataset adapters do (importable by name)."""
    from pipelines.body_masses import BodyMasses
    from pipelines.datasets import SequenceItem
    from pipelines.synthetic import standing_motion

    table = None if body_masses is None else BodyMasses(body_masses)
    for i in range(3):
        name = f"seq_{i:02d}"
        arrays = standing_motion(20, arm_amplitude_rad=0.05 + 0.05 * i, arm_frequency_hz=0.5)
        arrays["seq_name"] = np.array(name)
        del arrays["body_mass"]
        info = {"subject": f"sub{i}"}
        entry = None if table is None else table.first([name])
        if entry is not None:
            arrays["body_mass"] = np.array(entry.mass_kg)
            info.update(table.info(entry))
        yield SequenceItem(name, arrays, f"mass.p:{name}", info)


def mass_label(seq, cfg):
    """Instant labels whose meta has the real ``body_mass`` record of the sequence's body."""
    from tests.test_batch import fake_label

    labels = fake_label(seq, cfg)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        body = build_body(seq)
    labels.meta["body_mass"] = mass_record(body.segments, body.total_mass_kg)
    return labels


def test_label_run_records_sources_and_counts_estimated_masses(tmp_path):
    from forcelabel.batch import read_manifest, run_dataset
    from forcelabel.label_store import open_dataset
    from forcelabel.report import build_report

    masses = tmp_path / "body.toml"
    masses.write_text("seq_01 = 68.5\n")
    out = tmp_path / "out"
    report = run_dataset(mass_sequences, out, label_fn=mass_label, jobs=1, body_masses=masses)
    assert sorted(report.labelled) == ["seq_00", "seq_01", "seq_02"]
    assert report.body_mass_sources == {"catalogue": 1, "stature": 2}
    assert report.body_mass_estimated == 2
    text = "\n".join(report.lines())
    assert "body mass  estimated for 2 of 3 sequences" in text and "catalogue 1" in text
    entries = read_manifest(out)["sequences"]
    assert entries["seq_01"]["body_mass"]["source"] == "catalogue"
    assert entries["seq_01"]["body_mass"]["file"] == str(masses)
    assert entries["seq_01"]["body_mass"]["kg"] == pytest.approx(68.5)
    assert entries["seq_00"]["body_mass"]["source"] == "stature"
    assert entries["seq_00"]["body_mass"]["stature_m"] > 1.5
    with open_dataset(out / "dataset.h5") as ds:
        meta = ds.attrs("seq_01")["meta"]
        assert meta["body_mass"]["source"] == "catalogue"
        assert meta["body_mass"]["entry"] == "seq_01"
        assert ds.attrs("seq_02")["meta"]["body_mass"]["estimated"] is True
    page = build_report(out, tmp_path / "report.html", worst=0, render=False).path.read_text()
    assert "for 2 of 3 labelled sequences" in page and "68.5 (catalogue)" in page


def test_cli_body_masses_flag_reaches_the_adapter_and_a_bad_file_is_named(tmp_path, capsys):
    from forcelabel.cli import main

    bad = tmp_path / "body.toml"
    bad.write_text("seq_01 = 0\n")
    args = ["label", "--dataset", "tests.test_body_mass:mass_sequences", "--out"]
    code = main([*args, str(tmp_path / "out"), "--body-masses", str(bad), "--quiet"])
    err = capsys.readouterr().err
    assert code == 2
    assert f"{bad}: key 'seq_01': mass_kg must be finite and > 0, got 0" in err


def test_check_says_the_mass_was_estimated_and_from_what(tmp_path, capsys):
    from forcelabel.cli import main
    from pipelines.synthetic import random_smooth_motion, write_npz

    arrays = random_smooth_motion(10)
    del arrays["body_mass"]
    assert main(["check", str(write_npz(tmp_path / "seq.npz", arrays))]) == 0
    captured = capsys.readouterr()
    assert "(mass from stature)" in captured.out
    assert "no 'body_mass'; estimated" in captured.err and "stature 1.713 m" in captured.err


@pytest.mark.slow
def test_a_70_kg_simulation_through_the_trumans_adapter(tmp_path):
    """The issue's measurement, one short box lift (~15 s): with the stature estimate the
    ground force is off by what the mass is off (the nominal skeleton: 1.713 m, 71.3 kg,
    +1.9 %), where the old 75 kg default gave +6.8 %; with the mass from a per-subject file it
    matches the simulation's (the labels reproduce a simulated box lift to ~0.1 %)."""
    pytest.importorskip("mujoco")
    from pipelines.body_mass_check import measure, write_fixture

    write_fixture(tmp_path / "release", ["c"], duration_s=2.0)
    (row,) = measure(tmp_path / "release")
    assert row["source"] == "stature" and row["truth_kg"] == 70.0
    mass_error = 100 * (row["body_kg"] / 70.0 - 1)
    assert mass_error == pytest.approx(1.9, abs=0.1)
    assert row["ground_force_error_pct"] == pytest.approx(mass_error, abs=0.5)
    (tmp_path / "body.toml").write_text('"2023-03-01" = 70.0\n')
    (row,) = measure(tmp_path / "release", tmp_path / "body.toml")
    assert row["source"] == "catalogue" and row["body_kg"] == pytest.approx(70.0)
    assert abs(row["ground_force_error_pct"]) < 0.5
