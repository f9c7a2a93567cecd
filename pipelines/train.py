"""Stages 1 and 2 on the labels: small transformers trained on CPU. Stage 1 predicts
``Y = {H, τ, A, B}`` from the object's motion with the paper's L1 loss; stage 2 generates the
human motion ``Q`` from the object's motion and ``Y`` with ``L_reco + λ_dyn · L_dyn``.

``python -m pipelines.train --data OUT/dataset.h5 [MORE.h5 ...] --epochs N --out ckpt.pt``
``python -m pipelines.train --stage 2 --lambda-dyn 1 --data OUT/dataset.h5 --epochs N --out s2.pt``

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

Stage 2 (``--stage 2``) is the same network (:class:`LabelTransformer`, ``stage=2``) whose
per-frame input also holds the normalised labels ``H, τ, A, B`` of the window (flattened) and
whose head gives the normalised ``Q`` (75: pose_body, root_orient, root_pos), again without
diffusion steps. Its loss (:class:`Stage2Objective`) is the paper's
``L = L_reco + λ_dyn · L_dyn``:

- ``L_reco``: the L1 of the normalised ``Q`` over the real frames (as stage 1's);
- ``L_dyn``: :class:`forcelabel.torch_dyn.DynamicLoss` of the de-normalised generated ``Q``
  with the window's *given* labels ``τ, A, B`` and object pose (the labels are the
  conditioning, not predictions), as the paper's ``Σ_t ‖r_t‖₁`` with each row over body weight
  (torques over weight × 1 m), averaged over the frames and the 75 rows
  (:meth:`DynamicTerms.l1_bw`): dimensionless, 0.01 is a mean residual of 1 % of body weight
  per row. The frames it counts are the real ones at least the filter's half window from the
  window's ends (:meth:`DynamicTerms.frame_mask`);
- ``--lambda-dyn`` (default :data:`DEFAULT_LAMBDA_DYN`); with 0, ``L_dyn`` is still computed
  and logged every step, without a gradient.

``L_dyn`` needs every sequence's description (body, scene, object mesh), which a store does
not keep whole: :func:`sequence_templates` reads it from ``--templates`` (``seq.npz`` files),
or from the adapter and data root in the store's ``manifest.json`` (what ``forcelabel
label`` ran), or, for a body-only sequence, from the store. At the end the held-out split is
scored by :func:`motion_metrics`: MPJPE of the generated against the true ``Q`` (world and
root-relative, 24 joints by forward kinematics on the sequence's rest offsets, mm) and the
dynamic residual of the generated ``Q`` next to that of the true ``Q`` with the same labels.

One torch thread by default (``--threads``): the model is tiny, and on this 2-core machine,
busy with other jobs, 2 threads measured 24× slower per step than 1 (30 ms against 730 ms).
On the bundled sample (6 training windows) the default 1000 epochs of stage 1 take about
45 s; a stage-2 epoch with ``L_dyn`` about 0.5–1 s.

The checkpoint (``torch.save`` of plain tensors, lists and strings: ``torch.load(...,
weights_only=True)`` reads it) holds the weights, the model's hyper-parameters (with its
``stage``), the normalisation statistics, the vocabularies, the contact point names, the
loss history and where the data came from (stage 2 also ``lambda_dyn`` and ``val_motion``);
:func:`load_checkpoint` rebuilds the model and :func:`predict` returns its targets in
physical units.
"""

from __future__ import annotations

import argparse
import copy
import dataclasses
import hashlib
import json
import math
import pickle
import time
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np
import torch
from torch import nn

from forcelabel import __version__
from forcelabel.data import ForceLabelDataset, NormStats, torch_dataset
from forcelabel.torch_dyn import DynamicLoss

TARGETS = ("H", "tau", "A", "B")
"""The paper's ``Y``, in the order of the head's outputs (stage 1's targets)."""
LABELS = TARGETS
"""Stage 2's conditioning beside the object's: the labels ``Y`` (normalised)."""
STAGE_TARGETS = {1: TARGETS, 2: ("Q",)}
"""What each stage predicts."""
CONDITION_FEATURES = 6 + 3 + 1 + 1
"""Per-frame object input: obj_rot6d, obj_trans, obj_scale, has_object."""


@dataclass(frozen=True)
class ModelConfig:
    """Hyper-parameters of :class:`LabelTransformer` (``stage`` 1: object → ``Y``; 2: object
    and ``Y`` → ``Q``)."""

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
    stage: int = 1

    def label_shapes(self) -> dict[str, tuple[int, ...]]:
        """Per-frame shape of each label of ``Y``."""
        return {
            "H": (6,),
            "tau": (75,),
            "A": (self.num_scene_points, 4),
            "B": (self.num_hand_points, 4),
        }

    def target_shapes(self) -> dict[str, tuple[int, ...]]:
        """Per-frame shape of each target of the stage."""
        if self.stage == 1:
            return self.label_shapes()
        if self.stage == 2:
            return {"Q": (75,)}
        raise ValueError(f"stage must be 1 or 2, got {self.stage!r}")

    def input_features(self) -> int:
        """Per-frame input size: the object's, plus the labels' for stage 2."""
        extra = sum(math.prod(s) for s in self.label_shapes().values()) if self.stage == 2 else 0
        return CONDITION_FEATURES + extra


class LabelTransformer(nn.Module):
    """Stage 1: object motion (and object / scene ids) → normalised ``Y`` per frame; stage 2:
    the same conditioning plus the normalised labels ``Y`` → normalised ``Q`` per frame."""

    def __init__(self, cfg: ModelConfig):
        super().__init__()
        self.cfg = cfg
        self.embed = nn.Linear(cfg.input_features(), cfg.d_model)
        self.object = nn.Embedding(cfg.num_objects, cfg.d_model)
        self.scene = nn.Embedding(cfg.num_scenes, cfg.d_model)
        self.position = nn.Parameter(0.02 * torch.randn(1, cfg.window, cfg.d_model))
        layer = nn.TransformerEncoderLayer(
            cfg.d_model, cfg.heads, cfg.ff, cfg.dropout, batch_first=True, norm_first=True
        )
        self.encoder = nn.TransformerEncoder(layer, cfg.layers, enable_nested_tensor=False)
        self.norm = nn.LayerNorm(cfg.d_model)
        self.shapes = cfg.target_shapes()
        self.labels = cfg.label_shapes() if cfg.stage == 2 else {}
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
        if self.labels:
            flat = [batch[k].reshape(*x.shape[:2], -1) for k in self.labels]
            x = torch.cat([x, *flat], dim=-1)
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


Stage1Transformer = LabelTransformer
"""Stage 1's model (the name before stage 2 shared the class)."""


def l1_loss(pred: dict, batch: dict) -> tuple[torch.Tensor, dict[str, float]]:
    """Mean absolute error over every entry of the predicted targets (``Y`` for stage 1,
    ``Q`` for stage 2; normalised units) on the real frames, and per target."""
    mask = batch["mask"]
    total, count, parts = 0.0, 0, {}
    for key in pred:
        err = (pred[key] - batch[key]).abs()[mask]  # (frames, *shape)
        total = total + err.sum()
        count += err.numel()
        parts[key] = float(err.detach().mean())
    return total / count, parts


def stage1_objective(model: nn.Module, batch: dict) -> tuple[torch.Tensor, dict[str, float]]:
    """Stage 1's loss: :func:`l1_loss` of the model's ``Y``."""
    return l1_loss(model(batch), batch)


def _batches(data, order: np.ndarray, batch_size: int, workers: int):
    loader = torch.utils.data.DataLoader(
        data, batch_size=batch_size, sampler=order.tolist(), num_workers=workers
    )
    yield from loader


def fit(
    model: nn.Module,
    data,
    *,
    epochs: int,
    batch_size: int = 16,
    lr: float = 1e-3,
    seed: int = 0,
    workers: int = 0,
    log=None,
    objective=None,
) -> list[dict]:
    """Train ``model`` on ``data`` (a :func:`torch_dataset` with ``normalize=True``, or a
    subset of one), in an order fixed by (seed, epoch) (as :meth:`ForceLabelDataset.order`);
    one history row per epoch (``epoch``, ``loss``, the objective's parts, ``seconds``).

    ``objective(model, batch) -> (loss, parts)``: default :func:`stage1_objective` (parts:
    the L1 of each target); stage 2 passes a :class:`Stage2Objective` (parts ``reco``,
    ``dyn``). Parts are averaged over the epoch's real frames."""
    objective = stage1_objective if objective is None else objective
    optim = torch.optim.AdamW(model.parameters(), lr=lr, weight_decay=1e-4)
    history = []
    model.train()
    for epoch in range(epochs):
        start = time.perf_counter()
        sums: dict[str, float] = {"loss": 0.0}
        frames = 0
        order = np.random.default_rng([seed, epoch]).permutation(len(data))
        for batch in _batches(data, order, batch_size, workers):
            loss, parts = objective(model, batch)
            optim.zero_grad()
            loss.backward()
            nn.utils.clip_grad_norm_(model.parameters(), 1.0)
            optim.step()
            n = int(batch["mask"].sum())
            frames += n
            sums["loss"] += float(loss.detach()) * n
            for key, value in parts.items():
                sums[key] = sums.get(key, 0.0) + value * n
        row = {k: v / max(frames, 1) for k, v in sums.items()}
        row.update(epoch=epoch + 1, seconds=time.perf_counter() - start)
        history.append(row)
        if log is not None:
            log(row)
    return history


@torch.no_grad()
def evaluate(model: nn.Module, data, batch_size: int = 16, objective=None) -> dict[str, float]:
    """Frame-weighted loss and parts of ``model`` over every window of ``data`` (stage 1:
    the L1 in normalised units)."""
    objective = stage1_objective if objective is None else objective
    model.eval()
    sums: dict[str, float] = {"loss": 0.0}
    frames = 0
    for batch in _batches(data, np.arange(len(data)), batch_size, 0):
        loss, parts = objective(model, batch)
        n = int(batch["mask"].sum())
        frames += n
        sums["loss"] += float(loss.detach()) * n
        for key, value in parts.items():
            sums[key] = sums.get(key, 0.0) + value * n
    model.train()
    return {k: v / max(frames, 1) for k, v in sums.items()}


def model_for(core: ForceLabelDataset, **hyper) -> LabelTransformer:
    """A fresh model sized for the windows, points and vocabularies of ``core`` (``stage=2``
    in ``hyper`` for stage 2)."""
    cfg = ModelConfig(
        window=core.window,
        num_scene_points=len(core.scene_point_names),
        num_hand_points=len(core.hand_point_names),
        num_objects=len(core.object_vocab),
        num_scenes=len(core.scene_vocab),
        **hyper,
    )
    return LabelTransformer(cfg)


def save_checkpoint(path: Path, model: LabelTransformer, core: ForceLabelDataset, extra: dict):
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


def load_checkpoint(path: str | Path) -> tuple[LabelTransformer, NormStats, dict]:
    """The model (eval mode, either stage), its normalisation statistics, and the whole
    checkpoint."""
    ckpt = torch.load(path, map_location="cpu", weights_only=True)
    model = LabelTransformer(ModelConfig(**ckpt["model_config"]))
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
def predict(model: LabelTransformer, stats: NormStats, batch: dict) -> dict[str, torch.Tensor]:
    """The model's targets in physical units for a normalised batch: stage 1 ``Y`` (H m,
    tau N·m / N, A and B coefficients), stage 2 ``Q`` (rad, m)."""
    model.eval()
    return {k: stats.denormalize(k, v) for k, v in model(batch).items()}


# --------------------------------------------------------------------------------------------
# Stage 2: Q from the object and the labels, L_reco + λ_dyn L_dyn
# --------------------------------------------------------------------------------------------

_MOTION_FIELDS = ("source", "seq_name", "root_pos_m", "root_orient", "pose_body")
_TRACK_FIELDS = ("rot", "trans_m", "scale")


def description_digest(seq) -> str:
    """sha256 of a :class:`forcelabel.sequence.Sequence` without its motion, name and object
    track: two sequences with equal digests have the same body, scene, object mesh and
    mass, and frame rate, so one :class:`DynamicLoss` serves both (up to the ground
    calibration, see :class:`DynamicTerms`)."""
    digest = hashlib.sha256()
    for f in dataclasses.fields(seq):
        if f.name in _MOTION_FIELDS:
            continue
        value = getattr(seq, f.name)
        if f.name == "obj" and value is not None:
            value = {g.name: getattr(value, g.name) for g in dataclasses.fields(value)
                     if g.name not in _TRACK_FIELDS}  # fmt: skip
        digest.update(f.name.encode())
        digest.update(pickle.dumps(value, protocol=4))
    return digest.hexdigest()


def _manifest(store: Path) -> dict | None:
    for folder in (store.parent, store.parent.parent):
        path = folder / "manifest.json"
        if path.is_file():
            return json.loads(path.read_text())
    return None


def sequence_templates(core: ForceLabelDataset, templates_dir: Path | None = None) -> dict:
    """``{name: Sequence}``, the description (body, scene, object mesh) of every sequence of
    ``core``, which :class:`DynamicLoss` needs and a store does not keep whole. In order:
    ``templates_dir / <name>.npz`` or ``templates_dir / <name> / seq.npz``; the adapter and
    data root of the store's ``manifest.json`` (what ``forcelabel label`` ran, read again
    through :func:`forcelabel.batch.resolve_adapter`); for a body-only sequence,
    :func:`forcelabel.dyn_loss.template_from_store`."""
    from forcelabel.batch import resolve_adapter
    from forcelabel.dyn_loss import template_from_store
    from forcelabel.label_store import open_dataset
    from forcelabel.sequence import read_sequence, validate_sequence

    wanted = set(core.sequence_names)
    out = {}
    if templates_dir is not None:
        for name in wanted:
            for path in (templates_dir / f"{name}.npz", templates_dir / name / "seq.npz"):
                if path.is_file():
                    out[name] = read_sequence(path)
                    break
    for store in core.paths:
        ds = open_dataset(store)
        missing = [n for n in ds.names if n in wanted and n not in out]
        manifest = _manifest(Path(store)) if missing else None
        if manifest is not None and manifest.get("dataset") and manifest.get("data_root"):
            _, adapter = resolve_adapter(manifest["dataset"])
            for item in adapter(manifest["data_root"], only=missing):
                if item.arrays is not None and item.name in missing:
                    out[item.name] = validate_sequence(item.arrays, item.source)
        for name in (n for n in missing if n not in out):
            out[name] = template_from_store(ds, name)  # body-only, or it says what is missing
    return out


class DynamicTerms:
    """``L_dyn`` of generated motions of ``core``'s windows, through
    :class:`forcelabel.torch_dyn.DynamicLoss` with each window's own labels.

    One :class:`DynamicLoss` per sequence description (:func:`description_digest`) and
    ground calibration (the store's ``meta["ground_offset_m"]``); the signed-distance grid
    of an object mesh (seconds to build) is built once per digest and shared by the
    sequences that differ only in their ground calibration.

    Per window, the padded frames take the last real frame's values (motion, labels,
    object pose, rest calibration), and the frames that count (:meth:`frame_mask`) are the
    real frames at least the filter's half window (5 frames by default) from either end of
    the window: there the window's filter is one-sided, unlike the labeller's over the whole
    sequence. The labels' rest calibration (``scene_offset_m``, read from the store for each
    window; zero where a store predates it) moves the scene out to the resting parts as the
    labeller did, so the labels' own motion keeps its floor: ``A`` was fitted to those
    distances.
    """

    def __init__(self, core: ForceLabelDataset, templates: dict, dtype=torch.float64):
        from forcelabel.dyn_loss import labelling_config
        from forcelabel.label_store import open_dataset

        if core.stats is None:
            raise ValueError("stage 2 needs a normalised dataset (normalize=True)")
        self.core, self.stats, self.dtype = core, core.stats, dtype
        self.templates = templates
        self._calibration: dict[str, dict] = {}  # DynamicLoss's calibration keywords
        self._cfg: dict[str, object] = {}
        self.rest_offsets: dict[str, np.ndarray] = {}
        self._stores = [open_dataset(store) for store in core.paths]
        for ds in self._stores:
            cfg = labelling_config(ds)
            for name in ds.names:
                meta = ds.attrs(name)["meta"]
                self._calibration[name] = {
                    "ground_offset_m": float(meta.get("ground_offset_m", 0.0)),
                    "hand_offset_m": meta.get("hand_offset_m") or {},
                    "object_offset_m": float(meta.get("object_offset_m", 0.0)),
                }
                self._cfg[name] = cfg
                self.rest_offsets[name] = np.asarray(meta["body"]["rest_offsets_m"], float)
        self._shared: dict[str, DynamicLoss] = {}
        self._losses: dict[tuple[str, float], DynamicLoss] = {}
        self._key: dict[str, tuple[str, float]] = {}

    def loss_for(self, name: str) -> DynamicLoss:
        """The :class:`DynamicLoss` of sequence ``name`` (built on first use)."""
        key = self._key.get(name)
        if key is None:
            template = self.templates[name]
            cfg = self._cfg[name]
            calibration = dict(self._calibration[name])
            ground = calibration.pop("ground_offset_m")  # the rest: hand and object
            digest = hashlib.sha256(
                (description_digest(template) + cfg.digest()
                 + json.dumps(calibration, sort_keys=True)).encode()
            ).hexdigest()  # fmt: skip
            key = self._key[name] = (digest, ground)
        if key not in self._losses:
            template = self.templates[name]
            base = self._shared.get(key[0])
            if base is None:
                base = DynamicLoss(
                    template, self.core.window, cfg=self._cfg[name], **self._calibration[name]
                ).to(self.dtype)
                self._shared[key[0]] = base
                loss = base
            else:  # the same body and object: share the object's grid, own scene
                from forcelabel.torch_dyn.geometry import StaticScene

                loss = copy.copy(base)
                loss._modules = dict(base._modules)
                loss.scene = StaticScene.from_sequence(template, key[1]).to(self.dtype)
            self._losses[key] = loss
        return self._losses[key]

    def half_window(self, name: str) -> int:
        return int(self.loss_for(name).filter.window_index.shape[1] // 2)

    def frame_mask(self, batch: dict) -> torch.Tensor:
        """(B, T) bool: the frames ``L_dyn`` counts (see the class docstring)."""
        T = batch["mask"].shape[1]
        t = torch.arange(T)[None]
        half = torch.tensor([self.half_window(n) for n in batch["name"]])[:, None]
        length = batch["length"][:, None]
        return (t >= half) & (t < length - half) & batch["mask"]

    def scene_offsets(self, batch: dict) -> torch.Tensor:
        """(B, T, Cs) m: each window's rest calibration, the labels' ``scene_offset_m`` of its
        frames (zero where the store has none), padded frames holding the last real one."""
        T, Cs = batch["mask"].shape[1], len(self.core.scene_point_names)
        out = np.zeros((len(batch["name"]), T, Cs))
        for i, (name, store, start, n) in enumerate(
            zip(batch["name"], batch["store"], batch["start"], batch["length"])
        ):
            ds, start, n = self._stores[int(store)], int(start), int(n)
            if "scene_offset_m" in ds.keys(name):
                out[i, :n] = ds.read(name, ["scene_offset_m"], start, start + n)["scene_offset_m"]
                out[i, n:] = out[i, n - 1]
        return torch.from_numpy(out).to(self.dtype)

    @staticmethod
    def _hold_last(x: torch.Tensor, length: torch.Tensor) -> torch.Tensor:
        """Padded frames of ``x`` (B, T, ...) replaced by the last real frame (keeps the
        gradient of the real ones)."""
        T = x.shape[1]
        index = torch.minimum(torch.arange(T)[None], (length - 1)[:, None])  # (B, T)
        index = index.reshape(*index.shape, *([1] * (x.ndim - 2))).expand_as(x)
        return torch.gather(x, 1, index)

    def residuals(self, Q: torch.Tensor, batch: dict):
        """Per window group of one :class:`DynamicLoss`: ``(rows, output, loss module)``,
        ``rows`` the batch indices, ``output`` the :class:`DynamicLossOutput` of motions
        ``Q`` (B, T, 75) physical (rad, m) with the batch's labels, masked by
        :meth:`frame_mask`."""
        from forcelabel.data import rotation_from_6d

        dt = self.dtype
        length = batch["length"]
        frames = self.frame_mask(batch)
        groups: dict[tuple[str, float], list[int]] = {}
        for i, name in enumerate(batch["name"]):
            self.loss_for(name)
            groups.setdefault(self._key[name], []).append(i)
        held = {
            k: self._hold_last(self.stats.denormalize(k, batch[k]).to(dt), length)
            for k in ("tau", "A", "B")
        }
        Q = self._hold_last(Q.to(dt), length)
        offsets = self.scene_offsets(batch)
        out = []
        for key, rows in groups.items():
            loss = self._losses[key]
            idx = torch.tensor(rows)
            obj_rot = obj_trans = B = None
            if loss.object_surface is not None:
                six = self.stats.denormalize("obj_rot6d", batch["obj_rot6d"][idx]).double()
                six = self._hold_last(six, length[idx])
                obj_rot = torch.from_numpy(rotation_from_6d(six.numpy())).to(dt)
                obj_trans = self._hold_last(
                    self.stats.denormalize("obj_trans", batch["obj_trans"][idx]).to(dt),
                    length[idx],
                )
                B = held["B"][idx]
            res = loss(Q[idx], held["tau"][idx], held["A"][idx], B, obj_rot, obj_trans,
                       frames[idx], scene_offset_m=offsets[idx])  # fmt: skip
            out.append((idx, res, loss))
        return out, frames

    def l1_bw(self, Q: torch.Tensor, batch: dict) -> torch.Tensor:
        """The training term: the paper's ``Σ_t ‖r_t‖₁`` with each row over body weight
        (torques over weight × 1 m), averaged over the counted frames and the 75 rows
        (dimensionless; 0.01 = a mean residual of 1 % of body weight per row)."""
        groups, frames = self.residuals(Q, batch)
        total = Q.new_zeros((), dtype=self.dtype)
        for idx, res, loss in groups:
            per_frame = (res.residual.abs() / loss.normaliser).mean(-1)  # (b, T)
            total = total + (per_frame * frames[idx]).sum()
        return total / frames.sum().clamp(min=1)


class Stage2Objective:
    """``L = L_reco + λ_dyn · L_dyn`` for a stage-2 model.

    ``L_reco``: :func:`l1_loss` of the normalised ``Q`` on the real frames. ``L_dyn``:
    :meth:`DynamicTerms.l1_bw` of the de-normalised generated ``Q`` with the window's given
    labels ``τ, A, B`` (and object pose). With ``lambda_dyn`` 0 ``L_dyn`` is still computed
    and logged, without a gradient (no graph is built for it)."""

    def __init__(self, terms: DynamicTerms, lambda_dyn: float):
        self.terms, self.lambda_dyn = terms, float(lambda_dyn)

    def __call__(self, model: nn.Module, batch: dict) -> tuple[torch.Tensor, dict[str, float]]:
        pred = model(batch)
        reco, _ = l1_loss(pred, batch)
        Q = self.terms.stats.denormalize("Q", pred["Q"])
        if self.lambda_dyn > 0:
            dyn = self.terms.l1_bw(Q, batch)
            loss = reco + self.lambda_dyn * dyn.to(reco.dtype)
        else:
            with torch.no_grad():
                dyn = self.terms.l1_bw(Q.detach(), batch)
            loss = reco
        return loss, {"reco": float(reco.detach()), "dyn": float(dyn.detach())}


@torch.no_grad()
def motion_metrics(model: nn.Module, data, terms: DynamicTerms, batch_size: int = 16) -> dict:
    """Held-out metrics of a stage-2 model over every window of ``data``, for the generated
    ``Q`` and, as the floor, the true ``Q`` with the same labels: ``dyn_l1_bw`` (the
    training term), ``dyn_mse_bw`` (mean square / BW²), ``root_force_bw_pct`` (median
    ‖root residual force‖ in % of body weight), ``joint_rms_Nm`` (RMS of the joint rows),
    over :meth:`DynamicTerms.frame_mask`; ``mpjpe_mm`` (mean world joint position error of
    the 24 joints by forward kinematics on the sequence's rest offsets,
    :func:`forcelabel.render.forward_kinematics`) and ``mpjpe_rel_mm`` (root-relative:
    pelvis subtracted), over the real frames."""
    from forcelabel.dynamics import JOINTS, ROOT_FORCE
    from forcelabel.render import forward_kinematics

    model.eval()
    acc = {k: [] for k in ("gen", "true")}
    err, err_rel = [], []
    for batch in _batches(data, np.arange(len(data)), batch_size, 0):
        Q_gen = terms.stats.denormalize("Q", model(batch)["Q"])
        Q_true = terms.stats.denormalize("Q", batch["Q"])
        for which, Q in (("gen", Q_gen), ("true", Q_true)):
            groups, frames = terms.residuals(Q, batch)
            for idx, res, loss in groups:
                keep = frames[idx]
                r = res.residual[keep]  # (frames, 75)
                weight = loss.weight_N
                acc[which].append(
                    (r / loss.normaliser, r[:, ROOT_FORCE].norm(dim=-1) / weight, r[:, JOINTS])
                )
        for i, name in enumerate(batch["name"]):
            n = int(batch["length"][i])
            rest = terms.rest_offsets[name]
            joints = []
            for Q in (Q_gen, Q_true):
                q = Q[i, :n].double().numpy()
                joints.append(forward_kinematics(q[:, 72:75], q[:, 69:72], q[:, :69], rest)[0])
            d = joints[0] - joints[1]  # (n, 24, 3) m
            err.append(np.linalg.norm(d, axis=-1))
            err_rel.append(np.linalg.norm(d - d[:, :1], axis=-1)[:, 1:])
    model.train()
    out = {
        "windows": len(data),
        "mpjpe_mm": 1000 * float(np.concatenate(err).mean()),
        "mpjpe_rel_mm": 1000 * float(np.concatenate(err_rel).mean()),
    }
    for which, rows in acc.items():
        normed = torch.cat([r[0] for r in rows])
        out[f"{which}_dyn_l1_bw"] = float(normed.abs().mean())
        out[f"{which}_dyn_mse_bw"] = float((normed**2).mean())
        out[f"{which}_root_force_bw_pct"] = 100 * float(torch.cat([r[1] for r in rows]).median())
        out[f"{which}_joint_rms_Nm"] = float(torch.cat([r[2] for r in rows]).pow(2).mean().sqrt())
    return out


DEFAULT_LAMBDA_DYN = 1.0
"""Stage 2's default ``λ_dyn``. ``L_dyn`` (:meth:`DynamicTerms.l1_bw`) is an L1 in units of
body weight per row, ``L_reco`` an L1 in units of each entry's std: at the first epoch
``L_reco`` ≈ 0.9 and ``L_dyn`` ≈ 0.02 (the true motion: 0.0006 on the bundled sample, 0 on
simulations). Measured (README, "Stage 2 on the labels"), against λ 0: λ 1 changes the
held-out residual's mean square by 1.3× up to 1.6× down for 0.7–14 mm more MPJPE; λ 10
lowers it 2–2.6× for 20–29 mm more. λ 1 is the milder default; 10 the stronger physics."""


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        prog="python -m pipelines.train",
        description="Train the stage-1 transformer (object motion -> H, tau, A, B) or, with "
        "--stage 2, the stage-2 one (object motion + H, tau, A, B -> Q) on labels.",
    )
    parser.add_argument("--data", nargs="+", required=True, type=Path, help="label store(s)")
    parser.add_argument("--stage", type=int, choices=(1, 2), default=1)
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
    parser.add_argument(
        "--lambda-dyn", type=float, default=DEFAULT_LAMBDA_DYN,
        help=f"stage 2: weight of L_dyn (default {DEFAULT_LAMBDA_DYN:g}; 0: L_reco only)",
    )  # fmt: skip
    parser.add_argument(
        "--templates", type=Path, default=None,
        help="stage 2: folder of <name>.npz / <name>/seq.npz sequence descriptions (default: "
        "the stores' manifest adapters, or the store for body-only sequences)",
    )  # fmt: skip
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
        core, d_model=args.d_model, layers=args.layers, heads=args.heads, dropout=args.dropout,
        stage=args.stage,
    )  # fmt: skip
    print(f"stage {args.stage} model: {sum(p.numel() for p in model.parameters()):,} parameters")
    val = None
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
    objective = terms = None
    if args.stage == 2:
        import forcelabel.render  # noqa: F401  (motion_metrics' FK: fail now, not after training)

        start = time.perf_counter()
        templates = sequence_templates(core, args.templates)
        if val is not None:
            templates.update(sequence_templates(val.core, args.templates))
        terms = DynamicTerms(core, templates)
        objective = Stage2Objective(terms, args.lambda_dyn)
        print(
            f"L_dyn: {len(templates)} sequence descriptions ({time.perf_counter() - start:.1f} "
            f"s); lambda_dyn {args.lambda_dyn:g}"
        )

    def log(row):
        if row["epoch"] % args.log_every == 0 or row["epoch"] in (1, args.epochs):
            if args.stage == 1:
                parts = "  ".join(f"{k} {row[k]:.4f}" for k in TARGETS)
                text = f"L1 {row['loss']:.4f}  ({parts})"
            else:
                text = f"L {row['loss']:.4f}  L_reco {row['reco']:.4f}  L_dyn {row['dyn']:.5f}"
            print(f"epoch {row['epoch']:4d}  {text}  {row['seconds']:.2f} s", flush=True)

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
        objective=objective,
    )
    wall = time.perf_counter() - start
    result = {
        "history": history,
        "train_s": wall,
        "args": {k: str(v) for k, v in vars(args).items()},
    }
    if args.stage == 2:
        result["lambda_dyn"] = float(args.lambda_dyn)
    save_checkpoint(args.out, model, core, result)  # the trained model, whatever comes next
    if val is not None and len(val):
        if args.stage == 1:
            result["val"] = evaluate(model, val, args.batch_size)
            print(f"{args.val_split}: {len(val)} windows, L1 {result['val']['loss']:.4f}")
        else:
            result["val"] = evaluate(model, val, args.batch_size, objective)
            result["val_motion"] = motion_metrics(model, val, terms, args.batch_size)
            m = result["val_motion"]
            print(
                f"{args.val_split}: {len(val)} windows, L_reco {result['val']['reco']:.4f}, "
                f"L_dyn {result['val']['dyn']:.5f}; generated Q: MPJPE {m['mpjpe_mm']:.1f} mm "
                f"(root-relative {m['mpjpe_rel_mm']:.1f}), L_dyn {m['gen_dyn_l1_bw']:.5f}, "
                f"mse/BW² {m['gen_dyn_mse_bw']:.2e}, root force {m['gen_root_force_bw_pct']:.2f}"
                f" % BW, joint RMS {m['gen_joint_rms_Nm']:.2f} N·m; true Q: L_dyn "
                f"{m['true_dyn_l1_bw']:.5f}, mse/BW² {m['true_dyn_mse_bw']:.2e}, root force "
                f"{m['true_root_force_bw_pct']:.2f} % BW, joint RMS "
                f"{m['true_joint_rms_Nm']:.2f} N·m"
            )
    save_checkpoint(args.out, model, core, result)
    first, last = history[0]["loss"], history[-1]["loss"]
    name = "L1" if args.stage == 1 else "L"
    print(
        f"trained {args.epochs} epochs in {wall:.1f} s: {name} {first:.4f} -> {last:.4f} "
        f"({first / last:.1f}x); checkpoint {args.out}"
    )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
