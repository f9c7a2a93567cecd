"""``forcelabel label --dataset sample`` end to end: frames/s with 1 and 2 jobs, then reads.

Each run is a fresh ``python -m forcelabel.cli label --dataset sample`` process writing into a
fresh folder, timed from start to exit: reading and planning, worker start-up, **every solver
build** (the force stage's QP solver, about 1 ms, once per QP size per worker process: a
built solver cannot be shared between processes), the solves, the shard writes and the
index. The full benchmark labels the sample's four small-box sequences (304
frames, one window shape, so each worker builds one solver; the two large-box pushes have
another shape, whose build would be most of their cost). ``quick`` labels the two shortest (61 + 76
frames), the smallest subset that gives both workers a sequence. Scaling efficiency =
fps₂ / (2 · fps₁); with one build per worker and 2 cores, the build (the ``build_s`` field,
per worker) bounds it.

Then the finished dataset's read speed: random 60-frame windows (2 s; every sample sequence
is longer), every dataset, through ``OUT/dataset.h5`` (one external link per sequence, one
shard per sequence), one handle; baseline (same run, same file): the whole sequence read, then
the window sliced out. Both give identical arrays (asserted).
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from benchmarks.timing import best_time
from data_schema import LABELS_H5_VERSION, load_schema
from forcelabel.label_store import open_dataset

REPO = Path(__file__).resolve().parent.parent
FULL_ONLY = ("sub1_smallbox_000", "sub2_smallbox_002", "sub2_smallbox_003", "sub16_smallbox_004")
"""The sample's four small-box sequences (61, 91, 76, 76 frames; every window converges)."""
QUICK_ONLY = ("sub1_smallbox_000", "sub2_smallbox_003")
"""The sample's two shortest sequences (61 and 76 frames)."""
WINDOW_FRAMES = 60
NUM_WINDOWS = 400
CHECKED_WINDOWS = 20
TIMEOUT_S = 3600


def _label(out: Path, jobs: int, only: tuple[str, ...]) -> tuple[float, int, list[float]]:
    """(wall s, frames labelled, solver build s per worker) of one ``forcelabel label`` run."""
    cmd = [sys.executable, "-m", "forcelabel.cli", "label", "--dataset", "sample"]
    cmd += ["--out", str(out), "--jobs", str(jobs), "--quiet"]
    cmd += ["--only", *only]
    start = time.perf_counter()
    done = subprocess.run(
        cmd, cwd=REPO, capture_output=True, text=True, timeout=TIMEOUT_S, env=dict(os.environ)
    )
    wall = time.perf_counter() - start
    manifest = json.loads((out / "manifest.json").read_text())
    entries = manifest["sequences"].values()
    failed = [e for e in entries if e["state"] != "done"]
    if done.returncode != 0 or failed:
        raise RuntimeError(f"forcelabel label failed ({done.returncode}): {done.stderr[-2000:]}")
    frames = sum(e["frames"] for e in entries)
    builds = {}
    with open_dataset(out / "dataset.h5") as ds:
        for name in ds.names:
            worker = manifest["sequences"][name]["worker"]
            builds[worker] = ds.attrs(name)["meta"]["solver"]["build_s"]
    return wall, frames, sorted(builds.values())


def _read_rates(index: Path, num_windows: int, repeats: int) -> tuple[float, float]:
    rng = np.random.default_rng(0)
    with open_dataset(index) as ds:
        names = ds.names
        picks = rng.integers(0, len(names), num_windows)
        windows = [
            (names[i], int(rng.integers(0, ds.num_frames(names[i]) - WINDOW_FRAMES + 1)))
            for i in picks
        ]
        datasets = load_schema("labels_h5", LABELS_H5_VERSION)["datasets"]
        per_frame = {k for k, spec in datasets.items() if spec["shape"][:1] == ["T"]}

        def window_reads():
            for n, s in windows:
                ds.read(n, start=s, stop=s + WINDOW_FRAMES)

        def whole_reads():
            for n, s in windows:
                full = ds.read(n)
                _ = {
                    k: v[s : s + WINDOW_FRAMES].copy() if k in per_frame else v
                    for k, v in full.items()
                }

        window_reads()  # open every shard outside the timing
        t_ours, _ = best_time(window_reads, repeats)
        t_base, _ = best_time(whole_reads, repeats)
        for n, s in windows[:CHECKED_WINDOWS]:
            ours = ds.read(n, start=s, stop=s + WINDOW_FRAMES)
            full = ds.read(n)
            assert ours.keys() == full.keys()
            for k, v in ours.items():
                assert np.array_equal(
                    v, full[k][s : s + WINDOW_FRAMES] if k in per_frame else full[k]
                )
    return num_windows / t_ours, num_windows / t_base


def run(quick: bool = False) -> list[dict]:
    only = QUICK_ONLY if quick else FULL_ONLY
    subset = f"{len(QUICK_ONLY)} shortest sequences" if quick else "4 small-box sequences"
    with tempfile.TemporaryDirectory() as tmp:
        wall1, frames1, build1 = _label(Path(tmp) / "jobs1", 1, only)
        wall2, frames2, build2 = _label(Path(tmp) / "jobs2", 2, only)
        assert frames1 == frames2
        fps1, fps2 = frames1 / wall1, frames2 / wall2
        reads, base = _read_rates(
            Path(tmp) / "jobs2" / "dataset.h5", 60 if quick else NUM_WINDOWS, 1 if quick else 3
        )
    efficiency = fps2 / (2 * fps1)
    common = {"subset": subset, "frames": frames1}
    return [
        {
            "name": f"label sample, 1 job ({subset}, end to end)",
            "value": fps1,
            "unit": "frames/s",
            "wall_s": wall1,
            "build_s": build1,
            **common,
        },
        {
            "name": f"label sample, 2 jobs ({subset}, end to end)",
            "value": fps2,
            "unit": "frames/s",
            "baseline": "1 job",
            "baseline_value": fps1,
            "ratio_vs_baseline": fps2 / fps1,
            "wall_s": wall2,
            "build_s": build2,
            **common,
        },
        {
            "name": "label sample: scaling efficiency, 2 jobs",
            "value": 100 * efficiency,
            "unit": "% (fps2 / 2 fps1)",
            **common,
        },
        {
            "name": f"sample dataset: random {WINDOW_FRAMES}-frame windows",
            "value": reads,
            "unit": "windows/s/core",
            "baseline": "whole-sequence read + slice",
            "baseline_value": base,
            "ratio_vs_baseline": reads / base if base else 0.0,
        },
    ]


if __name__ == "__main__":
    import argparse

    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--quick", action="store_true")
    for row in run(quick=parser.parse_args().quick):
        print(row)
