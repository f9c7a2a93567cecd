"""End-to-end labelling throughput: read, geometry, dynamics, solve, write.

Ours: ``forcelabel solve``'s path (``read_sequence`` → ``label_sequence`` → ``Labels.save``)
on 300-frame sequences, reported with the one-off solver build excluded (what every further
sequence of the same shape costs) and included. Baseline, measured in the same run: the
straightforward formulation (:mod:`forcelabel.solve.reference`: all 75 Euler–Lagrange rows as
residuals, all ``τ`` as variables, the contact law substituted, constants embedded, one NLP)
on the first ``BASELINE_FRAMES`` frames of the same sequence, its stage preparation included
(it does not scale to 300 in a benchmark's time).

Sequences: a synthetic person standing (18 scene points), and the issue's cases — a simulated
4 kg box lift (``pipelines.simulate`` scenario c, MuJoCo, dev extra; 18 scene + 12 hand + 8
object-hull points) as simulated and with capture-like pose jitter (0.5 mm / 0.0015 rad,
:func:`pipelines.perturb.jitter_lo`). Each is labelled once cold (the solver build and the
process's first imports included) and then :data:`WARM_REPEATS` times, the best of which is
what every further sequence of the same shape costs (this machine's speed varies from minute
to minute by up to 1.5×; the best of a few runs is the least disturbed). The baseline runs
once (tens of seconds), so the ratio may lean towards ours by that noise.
"""

from __future__ import annotations

import tempfile
import time
from pathlib import Path

import numpy as np

from forcelabel.config import Config
from forcelabel.labeling import label_sequence, prepare_stages
from forcelabel.sequence import read_sequence
from forcelabel.solve.reference import straightforward_solve
from pipelines.synthetic import standing_motion, write_npz

TARGET_FPS = {"standing": 100.0, "box lift": 300.0, "box lift, jitter": 100.0}
"""frames/s/core the issue asks of each (#4: standing; #8: the box lift, clean and jittered)."""
BASELINE_FRAMES = 10
WARM_REPEATS = 3


def _baseline_fps(seq, cfg: Config, num_frames: int) -> float:
    """Frames per second of the straightforward NLP on the first ``num_frames`` frames."""
    start = time.perf_counter()
    straightforward_solve(prepare_stages(seq, cfg, None), cfg, num_frames, max_iter=200)
    return num_frames / (time.perf_counter() - start)


def _label_runs(path: Path, out: Path, cfg: Config) -> tuple[list[float], object, object]:
    """Wall times (s) of one cold and :data:`WARM_REPEATS` warm labellings of ``path``."""
    walls = []
    for _ in range(1 + WARM_REPEATS):  # cold (build, first imports), then warm
        start = time.perf_counter()
        seq = read_sequence(path)
        labels = label_sequence(seq, cfg)
        labels.save(out)
        walls.append(time.perf_counter() - start)
    return walls, seq, labels


def _rows(name: str, walls, seq, labels, cfg: Config, quick: bool) -> list[dict]:
    T = seq.num_frames
    points = sum(
        len(labels.arrays[k]) for k in ("names_s", "names_o", "names_obj_s") if k in labels.arrays
    )
    frames = 5 if quick else BASELINE_FRAMES
    baseline = _baseline_fps(seq, cfg, frames)
    fps = T / min(walls[1:])
    target = TARGET_FPS[name]
    return [
        {
            "name": f"label {name} {T} frames, {points} points, built",
            "value": fps,
            "unit": "frames/s/core",
            "baseline": f"straightforward NLP ({frames} frames)",
            "baseline_value": baseline,
            "ratio_vs_baseline": fps / baseline,
            "target": f">= {target:.0f} frames/s/core",
            "met": fps >= target,
            "converged": bool(labels.quality["converged"]),
        },
        {
            "name": f"label {name} {T} frames incl. solver build",
            "value": T / walls[0],
            "unit": "frames/s/core",
        },
    ]


def _box_lift(cfg: Config, quick: bool) -> list[dict]:
    try:
        from pipelines.perturb import jitter_lo
        from pipelines.simulate import simulate
    except ImportError:  # mujoco (dev extra) missing
        return []
    num_frames = 90 if quick else 300
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        sim = simulate("c", num_frames / 30.0, out_dir=Path(tmp))
        jittered = write_npz(
            Path(tmp) / "jitter_seq.npz", jitter_lo(dict(sim["seq"]), np.random.default_rng(0))
        )
        for name, path in (("box lift", sim["paths"]["seq"]), ("box lift, jitter", jittered)):
            walls, seq, labels = _label_runs(path, Path(tmp) / "labels.npz", cfg)
            rows += _rows(name, walls, seq, labels, cfg, quick)
    return rows


def run(quick: bool = False) -> list[dict]:
    num_frames = 90 if quick else 300
    cfg = Config()
    with tempfile.TemporaryDirectory() as tmp:
        path = write_npz(
            Path(tmp) / "standing_seq.npz", standing_motion(num_frames, arm_amplitude_rad=0.6)
        )
        walls, seq, labels = _label_runs(path, Path(tmp) / "labels.npz", cfg)
        rows = _rows("standing", walls, seq, labels, cfg, quick)
    return rows + _box_lift(cfg, quick)
