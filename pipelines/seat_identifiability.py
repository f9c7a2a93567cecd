"""Can any labeller meet the seated targets? Sitters with one motion and different forces.

``python -m pipelines.seat_identifiability [--scenario i] [--out DIR]`` (dev extra: MuJoCo)
simulates the seated lean once per sitter of :data:`SITTERS`: one person, one reference
motion, three controllers that settle the seat-vs-feet split differently
(:class:`pipelines.simulate.Gains`: the nominal lever rule, a stronger one, relaxed legs). It
labels each clean capture and prints, per sitter, the labels' seat split and τ ratio
(:func:`pipelines.validate.compare`), and per pair of sitters:

- how far apart their captures are (root position, mm; joint rotations, rad);
- how far apart their true seat forces (% BW RMS) and true joint-torque norms (N·m RMS) are;
- what that implies for *any* labeller that gives both captures the same labels: by the
  triangle inequality its worst seat split over the pair is at least half the truths'
  distance, and both τ ratios ≤ ``r`` need ``r · (RMS_A + RMS_B)`` ≥ their distance.

Where two captures differ by less than capture error and their truths by more than twice a
target, no labeller can meet that target on both (docs/decisions.md#seated-split).
"""

from __future__ import annotations

import argparse
import sys
import tempfile
from itertools import combinations
from pathlib import Path

import numpy as np
from scipy.spatial.transform import Rotation

from pipelines.validate import NUM_BODY_JOINTS, TORQUE_TARGET, TRIM_FRAMES

SITTERS = {
    "lever 0.6": (),
    "lever 0.9": ("seat_feet_lever=0.9",),
    "relaxed legs": ("reg_leg_torque=1e-4",),
}
"""Simulated sitters, by their controller settings over :class:`pipelines.simulate.Gains`
(``NAME=VALUE``): the nominal person (feet pulled to 0.6 × the lever rule's share, with a
brace), one pulled to 0.9 × it, and one whose leg torques are pulled to zero (no brace)."""


def capture_distance(seq_a: dict, seq_b: dict) -> dict:
    """How far apart two captures of the contract (``root_pos`` (T, 3) m, ``pose_body``
    (T, 69) axis-angle rad, parent-local) are, over the frames :data:`TRIM_FRAMES` in from each
    end: ``root_mm`` the RMS root-position distance, mm; ``joint_rad`` the RMS joint-rotation
    angle over all joints and frames, rad; ``worst_joint_rad`` the largest per-joint RMS."""
    sl = slice(TRIM_FRAMES, -TRIM_FRAMES)
    root = np.linalg.norm(seq_a["root_pos"][sl] - seq_b["root_pos"][sl], axis=1)
    rot_a = Rotation.from_rotvec(np.reshape(seq_a["pose_body"][sl], (-1, 3)))
    rot_b = Rotation.from_rotvec(np.reshape(seq_b["pose_body"][sl], (-1, 3)))
    angle = (rot_a * rot_b.inv()).magnitude().reshape(len(root), -1)
    return {
        "root_mm": 1000 * float(np.sqrt(np.mean(root**2))),
        "joint_rad": float(np.sqrt(np.mean(angle**2))),
        "worst_joint_rad": float(np.sqrt(np.mean(angle**2, axis=0)).max()),
    }


def torque_norms(truth: dict) -> np.ndarray:
    """(T', J) N·m: the per-joint norms ‖τ_j‖ of ``joint_torque`` (T, 3 J), trimmed."""
    tau = truth["joint_torque"][TRIM_FRAMES:-TRIM_FRAMES]
    return np.linalg.norm(np.reshape(tau, (len(tau), NUM_BODY_JOINTS, 3)), axis=-1)


def truth_distance(truth_a: dict, truth_b: dict, tau_ratio: float) -> dict:
    """How far apart two seated truths are, and what any one labelling of both must miss.

    ``seat_pct_bw``: RMS distance of the seats' total forces on the body (T, 3) N, % of
    ``truth_a``'s body weight; ``split_bound_pct_bw``: half of it, the least worst-case seat
    split over the two. ``tau_Nm``: RMS distance of the per-joint torque norms;
    ``tau_reachable``: whether one labelling can be within ``tau_ratio`` × each truth's RMS
    torque norm of both (``tau_ratio · (RMS_a + RMS_b) ≥ tau_Nm``).
    """
    sl = slice(TRIM_FRAMES, -TRIM_FRAMES)
    weight = float(truth_a["body_mass"]) * float(np.linalg.norm(truth_a["gravity"]))
    seat = np.linalg.norm(truth_a["seat_force"][sl] - truth_b["seat_force"][sl], axis=1)
    seat_pct = 100 * float(np.sqrt(np.mean(seat**2))) / weight
    norm_a, norm_b = torque_norms(truth_a), torque_norms(truth_b)
    tau = float(np.sqrt(np.mean((norm_a - norm_b) ** 2)))
    rms_a, rms_b = (float(np.sqrt(np.mean(n**2))) for n in (norm_a, norm_b))
    return {
        "seat_pct_bw": seat_pct,
        "split_bound_pct_bw": seat_pct / 2,
        "tau_Nm": tau,
        "tau_allowed_Nm": tau_ratio * (rms_a + rms_b),
        "tau_reachable": tau <= tau_ratio * (rms_a + rms_b),
    }


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scenario", default="i", help="a seated scenario letter (i or j)")
    parser.add_argument("--out", type=Path, default=None, help="keep the simulations here")
    args = parser.parse_args(argv)

    from forcelabel.labeling import label_sequence
    from forcelabel.sequence import validate_sequence
    from pipelines.validate import compare, scenario_data

    root = args.out or Path(tempfile.mkdtemp(prefix="seat_identifiability_"))
    data, figures = {}, {}
    for name, gains in SITTERS.items():
        seq, truth = scenario_data(args.scenario, None, root, 0, gains)
        if "seat_force" not in truth:
            parser.error(f"scenario {args.scenario} is not seated (its truth has no seat_force)")
        labels = label_sequence(validate_sequence(seq, f"{args.scenario}/{name}")).arrays
        data[name], figures[name] = (seq, truth), compare(labels, truth)
    print(f"scenario {args.scenario}, clean captures (simulations in {root})")
    print(f"{'sitter':14s} {'feet % BW':>9s} {'seat split':>10s} {'τ ratio':>7s}")
    for name, (_, truth) in data.items():
        weight = float(truth["body_mass"]) * float(np.linalg.norm(truth["gravity"]))
        feet = 100 * truth["ground_force"][TRIM_FRAMES:-TRIM_FRAMES, 2].mean() / weight
        f = figures[name]
        print(
            f"{name:14s} {feet:9.2f} {f['seat_split_pct_bw']:10.2f} {f['torque_norm_ratio']:7.2f}"
        )
    exact = TORQUE_TARGET["exact"]
    print(
        f"\n{'pair':28s} {'root mm':>7s} {'joint rad':>9s} {'worst':>6s} {'seat Δ':>6s} "
        f"{'split ≥':>7s} {'τ Δ N·m':>7s} {f'≤{exact}×':>6s}"
    )
    for a, b in combinations(data, 2):
        cap = capture_distance(data[a][0], data[b][0])
        tru = truth_distance(data[a][1], data[b][1], exact)
        print(
            f"{a + ' / ' + b:28s} {cap['root_mm']:7.2f} {cap['joint_rad']:9.4f} "
            f"{cap['worst_joint_rad']:6.4f} {tru['seat_pct_bw']:6.2f} "
            f"{tru['split_bound_pct_bw']:7.2f} {tru['tau_Nm']:7.2f} "
            f"{'yes' if tru['tau_reachable'] else 'no':>6s}"
        )
    print(
        "\nsplit ≥: the least worst-case seat split (% BW) of any labelling that gives the pair "
        f"the same labels; ≤{exact}×: whether such a labelling can meet the τ ratio on both."
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
