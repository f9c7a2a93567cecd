"""The training loader (:mod:`forcelabel.data`): windows per second, and memory over an epoch.

Store: 20 synthetic sequences of 1,000 frames (every label and motion dataset at its real
shape, 18 scene and 12 hand points, uniform random values; ``bench_label_store``'s records),
written as two shards with :func:`~forcelabel.label_store.write_shard` and joined by
:func:`~forcelabel.label_store.build_index`: ~80 MB, far more than one 120-frame window
(~0.5 MB of reads). One epoch = every window (stride 60) in a seeded random order.

Rows:

- the NumPy core, ``ForceLabelDataset[i]`` with ``normalize=True``, against the bare store
  reads of the same windows (``LabelDataset.read`` of the keys an item needs) in the same run:
  the ratio is what assembling, padding and normalising costs on top of the reads;
- a ``torch.utils.data.DataLoader`` (batches of 32, default collation) with 0 and with 2
  worker processes, one whole epoch each: 2 persistent workers after a first epoch (steady
  state), and 2 workers started for the epoch (start-up included); skipped without torch;
- the growth of resident memory over an epoch (the highest RSS sampled every 16 windows,
  minus the RSS before the epoch): of this process over an epoch of the core and of the
  2-worker loader, and of the two workers together (persistent workers, after a first epoch
  opened their handles). Flat means no per-window cache grows (the store keeps ≤ 64 sequence
  groups open per process).
"""

from __future__ import annotations

import os
import tempfile
from pathlib import Path

import numpy as np

from benchmarks.bench_label_store import synthetic_record
from benchmarks.timing import best_time
from forcelabel.data import ForceLabelDataset, torch_dataset
from forcelabel.label_store import build_index, open_dataset, write_shard
from forcelabel.sequence import validate_sequence
from pipelines.synthetic import standing_motion

NUM_SEQUENCES = 20
NUM_FRAMES = 1000
BATCH = 32
SAMPLE_EVERY = 16
ITEM_KEYS = ("tau", "lambda_s", "lambda_o", "A", "B", "H", "root_pos", "root_orient")
ITEM_KEYS += ("pose_body",)


def _rss_mb() -> float:
    with open("/proc/self/statm") as fh:
        pages = int(fh.read().split()[1])
    return pages * os.sysconf("SC_PAGE_SIZE") / 2**20


def _children_rss_mb() -> float:
    """Summed RSS of this process's children (the DataLoader's workers), MB."""
    total = 0.0
    for task in Path("/proc/self/task").iterdir():
        for pid in (task / "children").read_text().split():
            try:
                pages = int(Path(f"/proc/{pid}/statm").read_text().split()[1])
            except (OSError, IndexError):
                continue
            total += pages * os.sysconf("SC_PAGE_SIZE") / 2**20
    return total


def _store(directory: Path, num_sequences: int, num_frames: int) -> Path:
    rng = np.random.default_rng(0)
    seq = validate_sequence(standing_motion(num_frames), "bench")
    records = []
    for i in range(num_sequences):
        name, labels, s, _ = synthetic_record(f"seq_{i:03d}", num_frames, rng, seq)
        labels.meta["body"] = {"total_mass_kg": 75.0}
        split = "train" if i % 5 else "test"
        records.append((name, labels, s, {"subject": f"sub{i % 4}", "split": split}))
    half = num_sequences // 2
    shards = [
        write_shard(directory / "shard_000.h5", records[:half]),
        write_shard(directory / "shard_001.h5", records[half:]),
    ]
    return build_index(directory, shards)


def _epoch_peak(run_epoch, rss=_rss_mb) -> float:
    """Highest growth (MB) of ``rss()`` over one epoch from its first sample;
    ``run_epoch(sample)`` calls ``sample()`` as it goes."""
    seen: list[float] = []

    def sample():
        seen.append(rss())

    sample()
    run_epoch(sample)
    return max(seen) - seen[0]


def run(quick: bool = False) -> list[dict]:
    num_sequences = 6 if quick else NUM_SEQUENCES
    num_frames = 400 if quick else NUM_FRAMES
    repeats = 1 if quick else 3
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        index = _store(Path(tmp), num_sequences, num_frames)
        store_mb = sum(p.stat().st_size for p in Path(tmp).glob("shard_*.h5")) / 2**20
        core = ForceLabelDataset(index, normalize=True, stats_split="train")
        order = core.order(epoch=0, seed=0)
        windows = [core.window_index()[i] for i in order]
        ds = open_dataset(index)

        def core_epoch():
            for i in order:
                core[int(i)]

        def bare_epoch():
            for name, start, n in windows:
                ds.read(name, ITEM_KEYS, start, start + n)

        core_epoch()  # open every shard and group outside the timing
        bare_epoch()
        t_core, _ = best_time(core_epoch, repeats)
        t_bare, _ = best_time(bare_epoch, repeats)
        n = len(order)
        rows.append(
            {
                "name": "loader: 120-frame items, numpy core",
                "value": n / t_core,
                "unit": "windows/s/core",
                "baseline": "bare store reads of the same windows",
                "baseline_value": n / t_bare,
                "ratio_vs_baseline": t_bare / t_core,
                "windows": n,
                "store_mb": store_mb,
            }
        )

        def core_epoch_sampled(sample):
            for k, i in enumerate(order):
                core[int(i)]
                if k % SAMPLE_EVERY == 0:
                    sample()

        growth = {"core": _epoch_peak(core_epoch_sampled)}
        try:
            import torch
            from torch.utils.data import DataLoader
        except ImportError:
            torch = None
        if torch is not None:
            torch.set_num_threads(1)
            data = torch_dataset(core)

            def loader(workers, persistent=False):
                return DataLoader(
                    data,
                    batch_size=BATCH,
                    sampler=order.tolist(),
                    num_workers=workers,
                    persistent_workers=persistent,
                )

            def epoch(batches, sample=None):
                for k, _ in enumerate(batches):
                    if sample is not None and k % max(1, SAMPLE_EVERY // BATCH) == 0:
                        sample()

            steady = loader(2, persistent=True)
            epoch(steady)  # start the workers, open their handles
            cases = [
                ("0 workers", lambda: epoch(loader(0))),
                ("2 workers, persistent (steady state)", lambda: epoch(steady)),
                ("2 workers, start-up included", lambda: epoch(loader(2))),
            ]
            for what, fn in cases:
                t, _ = best_time(fn, repeats)
                rows.append(
                    {
                        "name": f"loader: torch DataLoader, {what}, batch {BATCH}",
                        "value": n / t,
                        "unit": "windows/s",
                        "baseline": "numpy core, one process",
                        "baseline_value": n / t_core,
                        "ratio_vs_baseline": t_core / t,
                    }
                )
            growth["2 workers (main process)"] = _epoch_peak(lambda s: epoch(loader(2), s))
            workers = loader(2, persistent=True)
            epoch(workers)  # workers started, handles open: the growth is from here on
            growth["2 workers (the workers' summed RSS)"] = _epoch_peak(
                lambda s: epoch(workers, s), _children_rss_mb
            )
            del workers
            del steady
        for what, mb in growth.items():
            rows.append(
                {
                    "name": f"loader: RSS growth over an epoch, {what}",
                    "value": mb,
                    "unit": "MB peak",
                    "store_mb": store_mb,
                }
            )
        ds.close()
    return rows


if __name__ == "__main__":
    for row in run():
        print(row)
