"""`make validate`: the solver against MuJoCo simulations with known forces (issue #4 targets).

For each scenario of :mod:`pipelines.simulate` (``a`` squat and sway, ``b`` single support,
``c`` box lift, ``d`` box push; ``e``, a box dragged by a side grasp, is a force the contact
law cannot make and is run only when asked for): simulate, label with ``forcelabel``'s own path
(:func:`forcelabel.labeling.label_sequence`), and compare with the truth, dropping
:data:`TRIM_FRAMES` frames at each end. Printed per case, with the targets:

- total ground force RMSE, % of body weight (≤ 3);
- total hand–object force RMSE, % of the object's weight (≤ 5);
- joint-torque RMSE, N·m (reported; no target);
- median root residual force, % of body weight (≤ 1);
- largest adhesive normal force of a scene point, N (≤ 1);
- largest force on a foot in frames where it is truly off the ground, % of body weight (≤ 2).
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

TRIM_FRAMES = 3
TARGETS = {
    "ground_rmse_pct_bw": 3.0,
    "hand_rmse_pct_obj": 5.0,
    "root_median_pct_bw": 1.0,
    "adhesion_N": 1.0,
    "foot_off_pct_bw": 2.0,
}


def _rmse(a: np.ndarray, b: np.ndarray) -> float:
    return float(np.sqrt(np.mean(np.sum((a - b) ** 2, axis=-1))))


def compare(labels: dict, truth: dict) -> dict:
    """Error figures of one labelled scenario against its truth (see the module docstring)."""
    sl = slice(TRIM_FRAMES, -TRIM_FRAMES)
    weight = float(truth["body_mass"]) * float(np.linalg.norm(truth["gravity"]))
    out = {
        "ground_rmse_pct_bw": 100
        * _rmse(labels["lambda_s"].sum(1)[sl], truth["ground_force"][sl])
        / weight,
        "joint_torque_rmse_Nm": float(
            np.sqrt(np.mean((labels["tau"][sl, :69] - truth["joint_torque"][sl]) ** 2))
        ),
        "joint_torque_truth_rms_Nm": float(np.sqrt(np.mean(truth["joint_torque"][sl] ** 2))),
        "root_median_pct_bw": 100
        * float(np.median(np.linalg.norm(labels["residual_root"][sl, 3:6], axis=1)))
        / weight,
        "adhesion_N": float(max(0.0, -labels["normal_force_s"][sl].min())),
    }
    if "obj_mass" in truth:
        obj_weight = float(truth["obj_mass"]) * float(np.linalg.norm(truth["gravity"]))
        hand = _rmse(labels["lambda_o"].sum(1)[sl], truth["object_force"][sl])
        out["hand_rmse_pct_obj"] = 100 * hand / obj_weight
    names = [str(n) for n in labels["names_s"]]
    worst = 0.0
    for foot, side in enumerate(("left", "right")):
        mask = np.array(
            [n.startswith(side) and any(k in n for k in ("heel", "ball", "toe")) for n in names]
        )
        off = ~truth["foot_contact"][:, foot]
        off[:TRIM_FRAMES] = off[-TRIM_FRAMES:] = False
        if off.any():
            force = np.linalg.norm(labels["lambda_s"][off][:, mask].sum(axis=1), axis=1)
            worst = max(worst, 100 * float(force.max()) / weight)
    out["foot_off_pct_bw"] = worst
    out["passed"] = all(out[k] <= v for k, v in TARGETS.items() if k in out)
    return out


def run(
    scenarios: str = "abcd", duration_s: float | None = None, out_dir: Path | None = None, cfg=None
) -> dict:
    """Simulate, label and compare each scenario; returns ``{scenario: figures}``."""
    from forcelabel.config import Config
    from forcelabel.labeling import label_sequence
    from forcelabel.sequence import read_sequence
    from pipelines.simulate import simulate

    cfg = cfg or Config()
    results = {}
    with tempfile.TemporaryDirectory() as tmp:
        root = Path(out_dir or tmp)
        for name in scenarios:
            sim = simulate(name, duration_s, out_dir=root)
            start = time.perf_counter()
            labels = label_sequence(read_sequence(sim["paths"]["seq"]), cfg)
            figures = compare(labels.arrays, sim["truth"])
            figures["solve_s"] = time.perf_counter() - start
            figures["frames"] = labels.quality["frames"]
            figures["ipopt"] = labels.quality["ipopt_status"]
            results[name] = figures
    return results


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("scenarios", nargs="?", default="abcd")
    parser.add_argument("--duration", type=float, default=None, help="seconds per scenario")
    parser.add_argument("--out", type=Path, default=None, help="keep the simulated files here")
    args = parser.parse_args(argv)
    results = run(args.scenarios, args.duration, args.out)
    print(
        f"{'case':<5}{'ground %BW':>11}{'hand %obj':>11}{'τ RMSE N·m':>12}{'root med %BW':>14}"
        f"{'adhesion N':>12}{'foot-off %BW':>14}{'time s':>8}  result"
    )
    print(f"{'target':<5}{'≤ 3':>11}{'≤ 5':>11}{'':>12}{'≤ 1':>14}{'≤ 1':>12}{'≤ 2':>14}")
    for name, r in results.items():
        hand = f"{r['hand_rmse_pct_obj']:.2f}" if "hand_rmse_pct_obj" in r else "-"
        verdict = "PASS" if r["passed"] else "FAIL"
        status = ",".join(sorted(set(r["ipopt"])))
        print(
            f"{name:<5}{r['ground_rmse_pct_bw']:>11.2f}{hand:>11}{r['joint_torque_rmse_Nm']:>12.2f}"
            f"{r['root_median_pct_bw']:>14.3f}{r['adhesion_N']:>12.2f}{r['foot_off_pct_bw']:>14.2f}"
            f"{r['solve_s']:>8.1f}  {verdict} {status}"
        )
    return 0 if all(r["passed"] for r in results.values()) else 1


if __name__ == "__main__":
    sys.exit(main())
