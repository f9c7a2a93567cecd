"""The stage-2 trainer (``pipelines/train.py --stage 2``): Q from the object and the labels,
``L_reco + λ_dyn L_dyn``. Both terms are finite and logged, ``L_dyn`` reaches the model's
parameters (and only when λ_dyn > 0), the true motion is the floor of ``L_dyn``, the
checkpoint round-trips, and the CLI trains and evaluates on the test stores of
``tests/test_data``."""

from __future__ import annotations

import numpy as np
import pytest

torch = pytest.importorskip("torch")

from forcelabel.data import torch_dataset  # noqa: E402
from pipelines import train  # noqa: E402
from pipelines.synthetic import standing_motion  # noqa: E402
from tests.test_data import SPECS, _box_track, labelled_cases, write_stores  # noqa: E402
from tests.test_train import one_thread  # noqa: E402, F401 (autouse: one torch thread here too)

WINDOWS = [("sub1_none_001", 0, 60), ("sub1_box_000", 0, 90)]
"""A body-only window and one with an object (its mesh's distance grid is built)."""


@pytest.fixture(scope="module")
def stores(tmp_path_factory):
    return write_stores(tmp_path_factory.mktemp("stage2_stores"))


@pytest.fixture(scope="module")
def setup(stores):
    data = torch_dataset(stores, split="train", normalize=True)
    index = data.core.window_index()
    two = torch.utils.data.Subset(data, [index.index(w) for w in WINDOWS])
    templates = {c.name: c.seq for c in labelled_cases()}
    terms = train.DynamicTerms(data.core, templates)
    batch = next(iter(torch.utils.data.DataLoader(two, batch_size=2)))
    return data, two, terms, batch


def _grads(model, loss):
    model.zero_grad()
    loss.backward()
    return {n: p.grad.clone() for n, p in model.named_parameters() if p.grad is not None}


def test_both_terms_logged_and_dyn_gradient_only_with_lambda(setup):
    data, two, terms, batch = setup
    torch.manual_seed(0)
    model = train.model_for(data.core, stage=2, dropout=0.0)
    assert model.cfg.stage == 2 and model.cfg.input_features() == 11 + 6 + 75 + 4 * (18 + 12)
    history = train.fit(
        model, two, epochs=2, batch_size=2, lr=1e-3, objective=train.Stage2Objective(terms, 1.0)
    )
    for row in history:
        assert np.isfinite([row["loss"], row["reco"], row["dyn"]]).all(), row
        assert row["dyn"] > 0 and row["reco"] > 0
        np.testing.assert_allclose(row["loss"], row["reco"] + row["dyn"], rtol=1e-5)

    # L_dyn alone has a gradient reaching the model: the head and the first embedding
    Q = terms.stats.denormalize("Q", model(batch)["Q"])
    dyn = _grads(model, terms.l1_bw(Q, batch))
    for name in ("head.weight", "embed.weight", "encoder.layers.0.linear1.weight"):
        assert float(dyn[name].abs().max()) > 0, name
        assert torch.isfinite(dyn[name]).all(), name

    # λ 0: the loss is L_reco, its gradient that of L_reco alone; λ > 0 adds L_dyn's
    def reco_only():
        return train.l1_loss(model(batch), batch)[0]

    reco = _grads(model, reco_only())
    loss0, parts0 = train.Stage2Objective(terms, 0.0)(model, batch)
    assert parts0["dyn"] > 0 and float(loss0.detach()) == pytest.approx(parts0["reco"], rel=1e-6)
    zero = _grads(model, loss0)
    for name, g in reco.items():
        torch.testing.assert_close(zero[name], g, rtol=0, atol=0)
    loss2, _ = train.Stage2Objective(terms, 2.0)(model, batch)
    both = _grads(model, loss2)
    for name in ("head.weight", "embed.weight"):
        torch.testing.assert_close(both[name], reco[name] + 2.0 * dyn[name], rtol=1e-4, atol=1e-6)


def test_true_motion_is_the_floor_and_metrics(setup):
    data, two, terms, batch = setup
    Q_true = terms.stats.denormalize("Q", batch["Q"])
    true = float(terms.l1_bw(Q_true, batch))
    noisy = Q_true + 0.02 * torch.randn_like(Q_true)
    # labels and their own motion agree to the labeller's residual; 0.02 rad / m of noise
    # breaks the balance by far more (on a planted foot noise sets off kinetic friction)
    assert true < 0.1 * float(terms.l1_bw(noisy, batch)), true
    torch.manual_seed(0)
    model = train.model_for(data.core, stage=2, dropout=0.0)
    m = train.motion_metrics(model, two, terms, batch_size=2)
    assert m["windows"] == 2 and m["true_dyn_l1_bw"] == pytest.approx(true, rel=1e-6)
    assert m["gen_dyn_l1_bw"] > m["true_dyn_l1_bw"]
    assert 10 < m["mpjpe_mm"] < 5000 and 0 < m["mpjpe_rel_mm"] < 5000
    # the frames L_dyn counts: real ones, away from the window's ends by the half window
    frames = terms.frame_mask(batch)
    half = terms.half_window("sub1_none_001")
    assert half == 5
    assert frames[0].sum() == 60 - 2 * half and not frames[0, :half].any()
    assert frames[1].sum() == 90 - 2 * half


def test_the_labels_rest_calibration_keeps_the_true_motion_the_floor(tmp_path):
    """A standing capture with the left sole floating 8 mm (:func:`tests.helpers.
    one_foot_floating`), labelled and stored: ``L_dyn`` of its own motion reads the labels'
    ``scene_offset_m`` from the store, so the joints balance and the root keeps the labeller's
    ``residual_root`` (a mean row under 0.1 % BW); without the calibration the left foot's
    ground is 8 mm lower than the labels assumed and the residual is many times that."""
    from forcelabel.label_store import write_shard
    from forcelabel.labeling import label_sequence
    from forcelabel.sequence import validate_sequence
    from tests.helpers import one_foot_floating

    motion, soles, _ = one_foot_floating(40)
    seq = validate_sequence(motion, "tilted")
    labels = label_sequence(seq)
    assert labels.arrays["scene_offset_m"][:, soles["left"]].min() > 0.005
    info = {"subject": "sub1", "split": "train", "object": None}
    store = write_shard(tmp_path / "tilted.h5", [("tilted", labels, seq, info)])
    data = torch_dataset([store], split="train", normalize=True, window=40, stride=40)
    terms = train.DynamicTerms(data.core, {"tilted": seq})
    batch = next(iter(torch.utils.data.DataLoader(data, batch_size=1)))
    offsets = terms.scene_offsets(batch)[0].numpy()
    np.testing.assert_allclose(offsets, labels.arrays["scene_offset_m"], atol=1e-12)
    Q = terms.stats.denormalize("Q", batch["Q"])
    calibrated = float(terms.l1_bw(Q, batch))
    assert calibrated < 1e-3, calibrated
    terms.scene_offsets = lambda b: torch.zeros(1, 40, len(data.core.scene_point_names))
    assert float(terms.l1_bw(Q, batch)) > 10 * calibrated


def test_checkpoint_round_trip(setup, tmp_path):
    data, two, terms, batch = setup
    torch.manual_seed(1)
    model = train.model_for(data.core, stage=2, dropout=0.0)
    path = tmp_path / "s2.pt"
    train.save_checkpoint(path, model, data.core, {"lambda_dyn": 0.5})
    again, stats, ckpt = train.load_checkpoint(path)
    assert again.cfg == model.cfg and ckpt["lambda_dyn"] == 0.5
    model.eval()
    y = train.predict(again, stats, batch)
    assert set(y) == {"Q"} and y["Q"].shape == (2, 120, 75)
    with torch.no_grad():
        want = data.core.stats.denormalize("Q", model(batch)["Q"])
    torch.testing.assert_close(y["Q"], want)


@pytest.mark.slow
def test_cli_stage2_trains_and_evaluates(stores, tmp_path, capsys):
    folder = tmp_path / "templates"
    folder.mkdir()
    for i, (name, T, amplitude, frequency, obj, _, _) in enumerate(SPECS):
        arrays = standing_motion(T, arm_amplitude_rad=amplitude, arm_frequency_hz=frequency)
        if obj is not None:
            arrays = arrays | _box_track(T, phase=1.3 * i)
        np.savez(folder / f"{name}.npz", **arrays)  # sub3_bad_000: from its store (body only)
    out = tmp_path / "s2.pt"
    argv = ["--data", *map(str, stores), "--stage", "2", "--epochs", "2", "--log-every", "1",
            "--templates", str(folder), "--out", str(out), "--lambda-dyn", "0.5"]  # fmt: skip
    assert train.main(argv) == 0
    printed = capsys.readouterr().out
    assert "epoch    2  L " in printed and "L_dyn" in printed and "MPJPE" in printed
    _, _, ckpt = train.load_checkpoint(out)
    assert ckpt["model_config"]["stage"] == 2 and ckpt["lambda_dyn"] == 0.5
    assert len(ckpt["history"]) == 2 and np.isfinite(ckpt["history"][-1]["dyn"])
    m = ckpt["val_motion"]
    assert m["windows"] == 2 and m["gen_dyn_l1_bw"] > m["true_dyn_l1_bw"] > 0
