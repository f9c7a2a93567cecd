"""Stage 1 on the labels: a small transformer predicts ``Y = {H, τ, A, B}`` from the object's
motion, trained with the paper's L1 loss, on CPU.

``python -m pipelines.train --data OUT/dataset.h5 [MORE.h5 ...] --epochs N --out ckpt.pt``

The paper's stage 1 is a transformer diffusion model ``Ŷ₀ = f_φ(Y_n, c_s, c_o, n)`` trained
with ``‖Ŷ₀ − Y₀‖₁``; this is its deterministic core (no diffusion steps: the network maps the
conditioning straight to ``Y``), small enough to check on a laptop that the labels are
learnable and that the loader (:mod:`forcelabel.data`) feeds the right arrays:

- input per frame: the object's pose ``obj_rot6d`` (6), ``obj_trans`` (3, m), ``obj_scale``
  and ``has_object`` (1 each), normalised by the training split's statistics, linearly
  embedded, plus an embedding of ``object_id`` and ``scene_id`` (the scene token ``c_s``: a
  scene id here, no voxel encoder) and a learned position embedding;
- a ``torch.nn.TransformerEncoder`` (default 2 layers, d_model 64, 4 heads, pre-norm),
  padded frames masked out of attention;
- a linear head to the normalised ``H`` (6), ``tau`` (75), ``A`` (Cs × 4), ``B`` (Co × 4);
- loss: the mean absolute error over every entry of ``Y`` on the real frames, in normalised
  units (κ is ~10⁴ N/m, H ~1 m: raw L1 would learn κ only).

One torch thread by default (``--threads``): the model is tiny, and on this 2-core machine,
busy with other jobs, 2 threads measured 24× slower per step than 1 (30 ms against 730 ms).
On the bundled sample (6 training windows) the default 1000 epochs take about 45 s.

The checkpoint (``torch.save`` of plain tensors, lists and strings: ``torch.load(...,
weights_only=True)`` reads it) holds the weights, the model's hyper-parameters, the
normalisation statistics, the vocabularies, the contact point names, the loss history and
where the data came from; :func:`load_checkpoint` rebuilds the model and :func:`predict`
returns ``Y`` in physical units.
"""

from __future__ import annotations

import argparse
import json
import math
import time
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np
import torch
from torch import nn

from forcelabel import __version__
from forcelabel.data import ForceLabelDataset, NormStats, torch_dataset

TARGETS = ("H", "tau", "A", "B")
"""The paper's ``Y``, in the order of the head's outputs."""
CONDITION_FEATURES = 6 + 3 + 1 + 1
"""Per-frame input: obj_rot6d, obj_trans, obj_scale, has_object."""


@dataclass(frozen=True)
class ModelConfig:
    """Hyper-parameters of :class:`Stage1Transformer`."""

    window: int
    num_scene_points: int
    num_hand_points: int
    num_objects: int
    num_scenes: int
    d_model: int = 64
    layers: int = 2
    heads: int = 4
    ff: int = 128
    dropout: float = 0.1

    def target_shapes(self) -> dict[str, tuple[int, ...]]:
        """Per-frame shape of each target."""
        return {
            "H": (6,),
            "tau": (75,),
            "A": (self.num_scene_points, 4),
            "B": (self.num_hand_points, 4),
        }


class Stage1Transformer(nn.Module):
    """Object motion (and object / scene ids) → normalised ``Y`` per frame."""

    def __init__(self, cfg: ModelConfig):
        super().__init__()
        self.cfg = cfg
        self.embed = nn.Linear(CONDITION_FEATURES, cfg.d_model)
        self.object = nn.Embedding(cfg.num_objects, cfg.d_model)
        self.scene = nn.Embedding(cfg.num_scenes, cfg.d_model)
        self.position = nn.Parameter(0.02 * torch.randn(1, cfg.window, cfg.d_model))
        layer = nn.TransformerEncoderLayer(
            cfg.d_model, cfg.heads, cfg.ff, cfg.dropout, batch_first=True, norm_first=True
        )
        self.encoder = nn.TransformerEncoder(layer, cfg.layers, enable_nested_tensor=False)
        self.norm = nn.LayerNorm(cfg.d_model)
        self.shapes = cfg.target_shapes()
        self.head = nn.Linear(cfg.d_model, sum(math.prod(s) for s in self.shapes.values()))

    def forward(self, batch: dict) -> dict[str, torch.Tensor]:
        """``batch``: collated loader items (normalised); returns each target (B, T, *shape)."""
        x = torch.cat(
            [
                batch["obj_rot6d"],
                batch["obj_trans"],
                batch["obj_scale"][..., None],
                batch["has_object"][:, None, None]
                .to(batch["obj_trans"].dtype)
                .expand(-1, batch["obj_trans"].shape[1], 1),
            ],
            dim=-1,
        )
        T = x.shape[1]
        h = self.embed(x) + self.position[:, :T]
        h = h + self.object(batch["object_id"])[:, None] + self.scene(batch["scene_id"])[:, None]
        h = self.encoder(h, src_key_padding_mask=~batch["mask"])
        flat = self.head(self.norm(h))
        out, at = {}, 0
        for key, shape in self.shapes.items():
            size = math.prod(shape)
            out[key] = flat[..., at : at + size].reshape(*flat.shape[:2], *shape)
            at += size
        return out


def l1_loss(pred: dict, batch: dict) -> tuple[torch.Tensor, dict[str, float]]:
    """Mean absolute error over every entry of ``Y`` on the real frames, and per target."""
    mask = batch["mask"]
    total, count, parts = 0.0, 0, {}
    for key in TARGETS:
        err = (pred[key] - batch[key]).abs()[mask]  # (frames, *shape)
        total = total + err.sum()
        count += err.numel()
        parts[key] = float(err.detach().mean())
    return total / count, parts


def _batches(data, order: np.ndarray, batch_size: int, workers: int):
    loader = torch.utils.data.DataLoader(
        data, batch_size=batch_size, sampler=order.tolist(), num_workers=workers
    )
    yield from loader


def fit(
    model: Stage1Transformer,
    data,
    *,
    epochs: int,
    batch_size: int = 16,
    lr: float = 1e-3,
    seed: int = 0,
    workers: int = 0,
    log=None,
) -> list[dict]:
    """Train ``model`` on ``data`` (a :func:`torch_dataset` with ``normalize=True``, or a
    subset of one), in an order fixed by (seed, epoch) (as :meth:`ForceLabelDataset.order`);
    one history row per epoch (``epoch``, ``loss``, per-target losses, ``seconds``)."""
    optim = torch.optim.AdamW(model.parameters(), lr=lr, weight_decay=1e-4)
    history = []
    model.train()
    for epoch in range(epochs):
        start = time.perf_counter()
        sums, frames = dict.fromkeys(("loss", *TARGETS), 0.0), 0
        order = np.random.default_rng([seed, epoch]).permutation(len(data))
        for batch in _batches(data, order, batch_size, workers):
            loss, parts = l1_loss(model(batch), batch)
            optim.zero_grad()
            loss.backward()
            nn.utils.clip_grad_norm_(model.parameters(), 1.0)
            optim.step()
            n = int(batch["mask"].sum())
            frames += n
            sums["loss"] += float(loss.detach()) * n
            for key in TARGETS:
                sums[key] += parts[key] * n
        row = {k: v / max(frames, 1) for k, v in sums.items()}
        row.update(epoch=epoch + 1, seconds=time.perf_counter() - start)
        history.append(row)
        if log is not None:
            log(row)
    return history


@torch.no_grad()
def evaluate(model: Stage1Transformer, data, batch_size: int = 16) -> dict[str, float]:
    """Frame-weighted L1 (normalised units) of ``model`` over every window of ``data``."""
    model.eval()
    sums, frames = dict.fromkeys(("loss", *TARGETS), 0.0), 0
    for batch in _batches(data, np.arange(len(data)), batch_size, 0):
        loss, parts = l1_loss(model(batch), batch)
        n = int(batch["mask"].sum())
        frames += n
        sums["loss"] += float(loss.detach()) * n
        for key in TARGETS:
            sums[key] += parts[key] * n
    model.train()
    return {k: v / max(frames, 1) for k, v in sums.items()}


def model_for(core: ForceLabelDataset, **hyper) -> Stage1Transformer:
    """A fresh model sized for the windows, points and vocabularies of ``core``."""
    cfg = ModelConfig(
        window=core.window,
        num_scene_points=len(core.scene_point_names),
        num_hand_points=len(core.hand_point_names),
        num_objects=len(core.object_vocab),
        num_scenes=len(core.scene_vocab),
        **hyper,
    )
    return Stage1Transformer(cfg)


def save_checkpoint(path: Path, model: Stage1Transformer, core: ForceLabelDataset, extra: dict):
    """Write the checkpoint (see the module docstring)."""
    stats = core.stats
    torch.save(
        {
            "model": model.state_dict(),
            "model_config": asdict(model.cfg),
            "stats": {
                "mean": {k: torch.from_numpy(np.asarray(v)) for k, v in stats.mean.items()},
                "std": {k: torch.from_numpy(np.asarray(v)) for k, v in stats.std.items()},
                "count": dict(stats.count),
                "source": json.dumps(stats.source),
            },
            "object_vocab": list(core.object_vocab),
            "scene_vocab": list(core.scene_vocab),
            "scene_point_names": list(core.scene_point_names),
            "hand_point_names": list(core.hand_point_names),
            "data": [str(p) for p in core.paths],
            "config_digests": core.config_digests,
            "forcelabel_version": __version__,
            **extra,
        },
        path,
    )


def load_checkpoint(path: str | Path) -> tuple[Stage1Transformer, NormStats, dict]:
    """The model (eval mode), its normalisation statistics, and the whole checkpoint."""
    ckpt = torch.load(path, map_location="cpu", weights_only=True)
    model = Stage1Transformer(ModelConfig(**ckpt["model_config"]))
    model.load_state_dict(ckpt["model"])
    model.eval()
    s = ckpt["stats"]
    stats = NormStats(
        {k: v.numpy() for k, v in s["mean"].items()},
        {k: v.numpy() for k, v in s["std"].items()},
        dict(s["count"]),
        json.loads(s["source"]),
    )
    return model, stats, ckpt


@torch.no_grad()
def predict(model: Stage1Transformer, stats: NormStats, batch: dict) -> dict[str, torch.Tensor]:
    """``Y`` in physical units (H m, tau N·m / N, A and B coefficients) for a normalised
    batch."""
    model.eval()
    return {k: stats.denormalize(k, v) for k, v in model(batch).items()}


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        prog="python -m pipelines.train",
        description="Train the stage-1 transformer (object motion -> H, tau, A, B) on labels.",
    )
    parser.add_argument("--data", nargs="+", required=True, type=Path, help="label store(s)")
    parser.add_argument("--epochs", type=int, default=1000, help="about 45 s on the sample")
    parser.add_argument("--out", type=Path, default=Path("ckpt.pt"))
    parser.add_argument("--split", default="train", help="training split (info['split'])")
    parser.add_argument("--val-split", default="test", help="evaluated at the end ('' none)")
    parser.add_argument("--window", type=int, default=120)
    parser.add_argument("--stride", type=int, default=60)
    parser.add_argument("--max-root-residual", type=float, default=None, help="fraction of BW")
    parser.add_argument("--batch-size", type=int, default=16)
    parser.add_argument("--lr", type=float, default=1e-3)
    parser.add_argument("--d-model", type=int, default=64)
    parser.add_argument("--layers", type=int, default=2)
    parser.add_argument("--heads", type=int, default=4)
    parser.add_argument("--dropout", type=float, default=0.1)
    parser.add_argument("--workers", type=int, default=0, help="DataLoader worker processes")
    parser.add_argument(
        "--threads", type=int, default=1, help="torch CPU threads (0: torch's default)"
    )
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--log-every", type=int, default=10, help="epochs between loss lines")
    args = parser.parse_args(argv)
    if args.threads:
        torch.set_num_threads(args.threads)
    torch.manual_seed(args.seed)
    common = dict(
        window=args.window, stride=args.stride, max_root_residual_bw=args.max_root_residual
    )
    train = torch_dataset(
        args.data, split=args.split or None, normalize=True, stats_split=args.split, **common
    )
    core = train.core
    if len(train) == 0:
        print(f"no training windows in split {args.split!r} of {', '.join(map(str, args.data))}")
        return 2
    print(
        f"train: {len(train)} windows of {core.window} frames from "
        f"{len(core.sequence_names)} sequences; objects {list(core.object_vocab[2:])}; "
        f"Cs {len(core.scene_point_names)}, Co {len(core.hand_point_names)}"
    )
    model = model_for(
        core, d_model=args.d_model, layers=args.layers, heads=args.heads, dropout=args.dropout
    )
    print(f"model: {sum(p.numel() for p in model.parameters()):,} parameters")

    def log(row):
        if row["epoch"] % args.log_every == 0 or row["epoch"] in (1, args.epochs):
            parts = "  ".join(f"{k} {row[k]:.4f}" for k in TARGETS)
            print(
                f"epoch {row['epoch']:4d}  L1 {row['loss']:.4f}  ({parts})  {row['seconds']:.2f} s"
            )

    start = time.perf_counter()
    history = fit(
        model,
        train,
        epochs=args.epochs,
        batch_size=args.batch_size,
        lr=args.lr,
        seed=args.seed,
        workers=args.workers,
        log=log,
    )
    wall = time.perf_counter() - start
    result = {
        "history": history,
        "train_s": wall,
        "args": {k: str(v) for k, v in vars(args).items()},
    }
    if args.val_split:
        val = torch_dataset(
            args.data,
            split=args.val_split,
            stats=core.stats,
            normalize=True,
            object_vocab=core.object_vocab,
            scene_vocab=core.scene_vocab,
            **common,
        )
        if len(val):
            result["val"] = evaluate(model, val, args.batch_size)
            print(f"{args.val_split}: {len(val)} windows, L1 {result['val']['loss']:.4f}")
    save_checkpoint(args.out, model, core, result)
    first, last = history[0]["loss"], history[-1]["loss"]
    print(
        f"trained {args.epochs} epochs in {wall:.1f} s: L1 {first:.4f} -> {last:.4f} "
        f"({first / last:.1f}x); checkpoint {args.out}"
    )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
