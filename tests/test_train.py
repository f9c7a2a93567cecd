"""The stage-1 trainer: it overfits two real windows, and its CLI trains, saves and reloads."""

from __future__ import annotations

import numpy as np
import pytest

torch = pytest.importorskip("torch")

from forcelabel.data import torch_dataset  # noqa: E402
from pipelines import train  # noqa: E402
from tests.test_data import write_stores  # noqa: E402

OVERFIT_STEPS = 300
OVERFIT_FACTOR = 5.0
"""Two windows, no dropout: a model that sees its inputs can memorise them; one that gets the
wrong inputs (e.g. identical conditioning for both) stays at the L1 of the mean, ~0.5–0.8."""


@pytest.fixture(scope="module", autouse=True)
def one_thread():
    """The model is tiny: on 2 busy cores, 2 torch threads measured 24x slower than 1."""
    before = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(before)


@pytest.fixture(scope="module")
def stores(tmp_path_factory):
    return write_stores(tmp_path_factory.mktemp("train_stores"))


@pytest.mark.slow
def test_overfits_two_windows(stores):
    torch.manual_seed(0)
    data = torch_dataset(stores, split="train", objects=["box", "chair"], normalize=True)
    names = data.core.window_index()
    picked = [names.index(("sub1_box_000", 0, 90)), names.index(("sub2_chair_000", 0, 120))]
    two = torch.utils.data.Subset(data, picked)
    model = train.model_for(data.core, dropout=0.0)
    history = train.fit(model, two, epochs=OVERFIT_STEPS, batch_size=2, lr=3e-3)
    first, last = history[0]["loss"], history[-1]["loss"]
    print(f"overfit: L1 {first:.4f} -> {last:.4f} ({first / last:.1f}x) in {OVERFIT_STEPS} steps")
    assert first / last >= OVERFIT_FACTOR, (first, last)
    for key in train.TARGETS:
        assert history[-1][key] < history[0][key], key


def test_cli_trains_saves_and_reloads(stores, tmp_path, capsys):
    out = tmp_path / "ckpt.pt"
    argv = ["--data", *map(str, stores), "--epochs", "3", "--out", str(out), "--log-every", "1"]
    assert train.main(argv) == 0
    printed = capsys.readouterr().out
    assert "epoch    3  L1" in printed and "test: 2 windows" in printed and str(out) in printed
    model, stats, ckpt = train.load_checkpoint(out)
    assert len(ckpt["history"]) == 3 and ckpt["object_vocab"] == ["", "<unknown>", "box", "chair"]
    assert ckpt["scene_point_names"] and len(ckpt["hand_point_names"]) == 12
    data = torch_dataset(stores, split="test", normalize=True, stats=stats)
    batch = next(iter(torch.utils.data.DataLoader(data, batch_size=2)))
    y = train.predict(model, stats, batch)
    assert y["tau"].shape == (2, 120, 75) and y["A"].shape == (2, 120, 18, 4)
    assert y["B"].shape == (2, 120, 12, 4) and y["H"].shape == (2, 120, 6)
    # physical units: hands about a metre up, κ around the labels' scale, not O(1)
    assert 0.3 < float(y["H"][0, :, 2].mean()) < 2.0
    kappa = y["A"][..., 0][batch["mask"]]
    assert float(kappa.abs().mean()) > 100.0
    np.testing.assert_allclose(
        stats.mean["A"], data.core.stats.mean["A"]
    )  # the checkpoint carries the training statistics
