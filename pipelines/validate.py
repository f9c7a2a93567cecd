"""`make validate`: the labeller against MuJoCo simulations with known forces (issues #4, #8).

Each scenario of :mod:`pipelines.simulate` is simulated **once** (cached under ``--out``), then
labelled under every capture-like perturbation of :mod:`pipelines.perturb` (the truth stays,
only the ``seq.npz`` arrays the labeller is given change) by ``forcelabel``'s own path
(:func:`forcelabel.labeling.label_sequence`) and compared with the truth, dropping
:data:`TRIM_FRAMES` frames at each end. Scenario properties (object, push, holding grasp, run
by default) come from :data:`SCENARIOS`; only letters :mod:`pipelines.simulate` has are run.

Columns of the one printed table, with the targets (a case passes when it meets them all):

- ``ground``: total ground-force RMSE, % of body weight, ≤ ``floor`` + 0.5. Seated
  scenarios (:attr:`ScenarioProps.seat`): the truth's ``ground_force`` is the floor's force on
  the feet alone, so ``ground`` compares the labels' foot points (:func:`_is_foot_point`)
  with it, and the target applies to the total, feet + seat (every scene point against
  ``ground_force + seat_force``), ≤ ``floor`` + 0.5: how the body's load divides between
  seat and feet is statically indeterminate, and has its own column and target, ``seat``;
- ``floor`` (Newton floor): the RMSE the given kinematics alone imply, with the labeller's
  own body and filter: ``m (a_com − g)`` (the root-force row of
  ``prepare_stages(...).dyn.tau_id``) minus the truth's ``object_force``, against the truth's
  ``ground_force`` (seated: ``ground_force + seat_force``, the total);
- ``seat`` (seated scenarios): the seat-vs-floor split, RMSE of the summed force of the labels'
  other scene points (buttocks, thighs, back, palms: everything but the feet) against the
  truth's ``seat_force`` (the seat's force on the human), % of body weight, ≤ 3, or where
  the law itself cannot come that close, within :data:`ORACLE_FACTOR` of ``soracle``;
- ``soracle`` (seated): the seat oracle's split (:func:`seat_oracle`): the same force stage
  over exactly the law's reachable forces, with the root rows as weighted as in the labels and
  a row pulling the seat points' summed force to the truth's: the closest split the law
  allows with the body balanced;
- ``hand``: total hand–object force RMSE, % of the object's weight, ≤ ``hfloor`` + 3
  (push scenarios: reported only, in parentheses: a box sliding on the floor is explained as
  well by a push against friction as by a smaller push against less friction, so the split of
  its resistance between hands and floor is not in the motion; the ground's error is the same
  newtons, so push scenarios have no ground target either, until a friction can be given);
- ``hfloor``: the same floor for the hands: ``−(m_o (a_o − g) − box_floor_force)`` from the
  labeller's object dynamics (``obj_dyn.wrench_W``) against the truth's ``object_force``;
- ``τ ratio``: RMSE of the per-joint torque norms ``‖τ_j‖`` (23 per frame; frame-free, so a
  rotated rest frame does not matter) over the RMS of the truth's norms, ≤ 0.3 (0.5 with
  jitter, 0.6 in push scenarios);
- ``oracle``: the torque oracle's ratio (:func:`torque_oracle`): the same force stage over
  exactly the law's reachable forces, minimising the distance from the truth's joint torques
  instead of their size: the best the contact law allows. Where it exceeds the target, the
  labels must come within :data:`ORACLE_FACTOR` (1.2) of it instead (not for ``zup_frame``,
  whose joint frames are not the truth's);
- ``root``: median root residual force, % of body weight, ≤ 1;
- ``adh``: largest adhesive normal force of a scene point, N, ≤ 1;
- ``foot``: largest force on a foot in frames where it is truly off the ground and more than
  the law's buffer d0 above it (:data:`FOOT_OFF_CLEARANCE_M`), % BW, ≤ 2;
- ``squeeze`` (holding scenarios): the largest ratio over frames of the summed hand normal
  force ``Σ_c max(0, λ_c · n_c)`` (``n`` the object's outward normal at each hand point,
  ``prepare_stages(...).hand_in.normal``) to ``3 m_o (g + ‖a_o‖) + 20 N`` (``a_o`` the truth's
  box acceleration), ≤ 1: no squeeze;
- ``conv``: every solve window converged (``labels.quality["converged"]``).

Usage: ``python -m pipelines.validate [SCENARIOS] [--perturb p1,p2|all] [--duration S]
[--out DIR] [--jobs N] [--draw K] [--sim-seed S]``; exit status 1 when any case misses a
target. ``--draw`` / ``--sim-seed`` run the same cases with other noise draws / other
simulated amplitudes: held-out-like versions of the table.
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import time
import zlib
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from forcelabel.contact_points import point_joint
from forcelabel.errors import describe_exception
from forcelabel.labeling import hand_squeeze
from forcelabel.layout import (
    FOOT_JOINTS,
    NUM_BODY_JOINTS,
    SIDES,
    TAU_JOINTS,
    TAU_ROOT_FORCE,
    WRENCH_FORCE,
)
from pipelines import perturb as P

TRIM_FRAMES = 3


@dataclass(frozen=True)
class ScenarioProps:
    """What the validator needs to know of a scenario.

    has_object : an object is in the sequence (hand columns, ``hands_*`` perturbations).
    push : the hands push the object along the floor (hand force reported only, looser τ).
    holding : the hands hold the object off the floor (the squeeze check applies).
    seat : the body sits on a static seat; the truth has ``seat_force`` besides the feet's
        ``ground_force`` (the ``seat`` column; ``ground`` compares the feet only).
    default : run when no scenarios are named.
    """

    has_object: bool = False
    push: bool = False
    holding: bool = False
    seat: bool = False
    default: bool = True


SCENARIOS: dict[str, ScenarioProps] = {
    "a": ScenarioProps(),  # squat and sway
    "b": ScenarioProps(),  # single support
    "c": ScenarioProps(has_object=True, holding=True),  # box lift
    "d": ScenarioProps(has_object=True, push=True),  # box push
    "e": ScenarioProps(has_object=True, push=True),  # side-grasp drag
    "f": ScenarioProps(),  # arm swing
    "g": ScenarioProps(has_object=True, holding=True),  # flat-palm box hold
    "h": ScenarioProps(has_object=True, push=True),  # tall box push
    "i": ScenarioProps(seat=True),  # sitting, the seat a scene mesh
    "j": ScenarioProps(seat=True),  # sitting, the same seat a 2 cm occupancy grid
}
"""Scenario properties by letter (letters :mod:`pipelines.simulate` lacks are skipped)."""

TARGETS = {
    "root_median_pct_bw": 1.0,
    "adhesion_N": 1.0,
    "foot_off_pct_bw": 2.0,
    "ground_excess_pct_bw": 0.5,
    "hand_excess_pct_obj": 3.0,
    "squeeze_ratio": 1.0,
    "seat_split_pct_bw": 3.0,
}
"""Upper limits of figures of :func:`compare` (``ground_excess_pct_bw`` = ground RMSE − Newton
floor, seated: the total's RMSE − floor; ``hand_excess_pct_obj`` = hand RMSE − hand floor, not
in push scenarios; ``seat_split_pct_bw``, seated only: issue #8's seat-vs-floor split); the
joint torque target is per case (:func:`torque_target`), and every window must converge."""
ORACLE_FACTOR = 1.2
"""Where the torque oracle shows the law cannot reach the target, the labels must come within
this factor of it (issue #8)."""
TORQUE_TARGET = {"exact": 0.3, "jitter": 0.5, "push": 0.6}
"""Joint-torque norm RMSE over the truth's RMS norm: exact kinematics, jittered, push."""
FOOT_OFF_CLEARANCE_M = 0.005
"""A foot counts as off the ground (``foot``) where the truth lifts it and its lowest sole point is
more than this above the (calibrated) ground in the labelled kinematics, before the rest calibration
(``[contact_law] rest_calibration_m`` moves the ground up to a floating planted foot; that foot
still counts as lifted here): the contact law's buffer ``d0``. Closer, a hovering foot and a
touching one differ by less than a capture's height error (scenario b's foot bounces 0.2–0.9 mm
above the floor for 6 frames after it first touches down) and the load between the feet is the force
criterion's choice."""


FRICTION_CASES = {"mu_known": ("clean", 1.0), "mu_known_jitter_lo": ("jitter_lo", 1.0),
                  "mu_off50": ("clean", 1.5), "mu_low50": ("clean", 0.5)}  # fmt: skip
"""Push scenarios only (issue #9): the case labelled with the box's floor friction given as
``obj_scene_friction``, ``(perturbation, factor × the simulator's μ)``. Given the true μ, the
hand force must come within its floor + :data:`KNOWN_FRICTION_HAND_PCT_OBJ`, the ground force
within its floor + 0.5 % BW and the joint torques within 0.3 × the truth's RMS (0.5 jittered);
``mu_off50`` and ``mu_low50`` (guesses 50 % too high and too low) are reported with no
target."""
KNOWN_FRICTION_HAND_PCT_OBJ = 5.0
KNOWN_FRICTION = ("mu_known", "mu_known_jitter_lo")


def floor_friction(scenario: str) -> float | None:
    """The simulator's Coulomb friction of the box on the floor in ``scenario`` (None: no
    box on the floor)."""
    from pipelines import simulate as S

    box = {"d": S.BOX_D, "e": S.BOX_D, "h": S.BOX_H}.get(scenario)
    return None if box is None else float(box.floor_friction)


def props(scenario: str) -> ScenarioProps:
    """The properties of ``scenario`` (unknown letters: no object, no push, no holding)."""
    return SCENARIOS.get(scenario, ScenarioProps(default=False))


def torque_target(scenario: str, perturbation: str) -> float:
    """Joint-torque target of a case (:data:`TORQUE_TARGET`; the loosest that applies)."""
    if props(scenario).push and perturbation not in KNOWN_FRICTION:
        return TORQUE_TARGET["push"]
    perturbation = FRICTION_CASES.get(perturbation, (perturbation,))[0]
    return TORQUE_TARGET["jitter" if perturbation in P.NOISY else "exact"]


def _rmse(a: np.ndarray, b: np.ndarray) -> float:
    return float(np.sqrt(np.mean(np.sum((a - b) ** 2, axis=-1))))


def _is_foot_point(name: str, side: str) -> bool:
    """A point of ``side``'s foot: fixed to its ankle or foot segment
    (:data:`forcelabel.layout.FOOT_JOINTS`, the points of part ``foot``), by the joint its
    stored name gives (:func:`forcelabel.contact_points.point_joint`): a default sole point
    (``left_heel_medial``, ``left_toe``) or an explicit candidate (``scene3_left_ankle``,
    ``scene4_left_foot``)."""
    return point_joint(name) in FOOT_JOINTS[side]


def scene_force_truth(truth: dict) -> np.ndarray:
    """The truth's total force of the static scene on the human (T, 3) N: ``ground_force``,
    plus ``seat_force`` when seated."""
    total = np.asarray(truth["ground_force"], float)
    return total + truth["seat_force"] if "seat_force" in truth else total


def foot_mask(names) -> np.ndarray:
    """(Cs,) bool: the scene points that are sole points of either foot
    (:func:`_is_foot_point`), the ones the truth's ``ground_force`` of a seated scenario
    covers."""
    return np.array([any(_is_foot_point(str(n), s) for s in SIDES) for n in names])


def floors(stages, truth: dict) -> dict:
    """Newton floors (see the module docstring): what the given kinematics alone imply.

    Returns ``ground_floor_pct_bw`` (seated: against the truth's ground + seat force) and,
    with an object, ``hand_floor_pct_obj``.
    """
    sl = slice(TRIM_FRAMES, -TRIM_FRAMES)
    weight = float(truth["body_mass"]) * float(np.linalg.norm(truth["gravity"]))
    implied = stages.dyn.tau_id[:, TAU_ROOT_FORCE].copy()
    if "object_force" in truth and "obj_mass" in truth:
        implied -= truth["object_force"]
    out = {"ground_floor_pct_bw": 100 * _rmse(implied[sl], scene_force_truth(truth)[sl]) / weight}
    if stages.obj_dyn is not None and "box_floor_force" in truth:
        obj_weight = float(truth["obj_mass"]) * float(np.linalg.norm(truth["gravity"]))
        on_human = -(stages.obj_dyn.wrench_W[:, WRENCH_FORCE] - truth["box_floor_force"])
        out["hand_floor_pct_obj"] = (
            100 * _rmse(on_human[sl], truth["object_force"][sl]) / obj_weight
        )
    return out


def compare(labels: dict, truth: dict, stages=None) -> dict:
    """Error figures of one labelled case against its truth (see the module docstring).

    ``stages`` (:func:`forcelabel.labeling.prepare_stages` of the labelled sequence) adds the
    floors and the squeeze figure.
    """
    sl = slice(TRIM_FRAMES, -TRIM_FRAMES)
    g = float(np.linalg.norm(truth["gravity"]))
    weight = float(truth["body_mass"]) * g
    tau_l = labels["tau"][sl, TAU_JOINTS].reshape(-1, NUM_BODY_JOINTS, 3)
    tau_t = truth["joint_torque"][sl].reshape(-1, NUM_BODY_JOINTS, 3)
    norm_l, norm_t = np.linalg.norm(tau_l, axis=-1), np.linalg.norm(tau_t, axis=-1)
    lambda_s = labels["lambda_s"]
    total = 100 * _rmse(lambda_s.sum(1)[sl], scene_force_truth(truth)[sl]) / weight
    out = {
        "ground_rmse_pct_bw": total,
        "joint_torque_rmse_Nm": float(np.sqrt(np.mean((tau_l - tau_t) ** 2))),
        "joint_torque_truth_rms_Nm": float(np.sqrt(np.mean(tau_t**2))),
        "torque_norm_rmse_Nm": float(np.sqrt(np.mean((norm_l - norm_t) ** 2))),
        "torque_norm_truth_rms_Nm": float(np.sqrt(np.mean(norm_t**2))),
        "root_median_pct_bw": 100
        * float(np.median(np.linalg.norm(labels["residual_root"][sl, WRENCH_FORCE], axis=1)))
        / weight,
        "adhesion_N": float(max(0.0, -labels["normal_force_s"][sl].min())),
    }
    out["torque_norm_ratio"] = out["torque_norm_rmse_Nm"] / max(
        out["torque_norm_truth_rms_Nm"], 1e-12
    )
    if "seat_force" in truth:  # the floor's force on the feet, the seat's on the rest
        feet = foot_mask(labels["names_s"])
        out["total_rmse_pct_bw"] = total
        out["ground_rmse_pct_bw"] = (
            100 * _rmse(lambda_s[:, feet].sum(1)[sl], truth["ground_force"][sl]) / weight
        )
        out["seat_split_pct_bw"] = (
            100 * _rmse(lambda_s[:, ~feet].sum(1)[sl], truth["seat_force"][sl]) / weight
        )
    if "obj_mass" in truth:
        obj_weight = float(truth["obj_mass"]) * g
        hand = _rmse(labels["lambda_o"].sum(1)[sl], truth["object_force"][sl])
        out["hand_rmse_pct_obj"] = 100 * hand / obj_weight
    names = [str(n) for n in labels["names_s"]]
    worst = 0.0
    for foot, side in enumerate(SIDES):
        mask = np.array([_is_foot_point(n, side) for n in names])
        off = ~truth["foot_contact"][:, foot]
        off[:TRIM_FRAMES] = off[-TRIM_FRAMES:] = False
        if stages is not None and mask.any():  # and clear of the law's contact buffer
            # as captured: before the rest calibration
            height = stages.scene_in.signed_distance_m + stages.scene_offset_m
            height = height[:, mask].min(axis=1)
            off &= height > FOOT_OFF_CLEARANCE_M
        if off.any() and mask.any():
            force = np.linalg.norm(labels["lambda_s"][off][:, mask].sum(axis=1), axis=1)
            worst = max(worst, 100 * float(force.max()) / weight)
    out["foot_off_pct_bw"] = worst
    if stages is not None:
        out.update(floors(stages, truth))
        ground = out.get("total_rmse_pct_bw", out["ground_rmse_pct_bw"])
        out["ground_excess_pct_bw"] = ground - out["ground_floor_pct_bw"]
        if "hand_rmse_pct_obj" in out and "hand_floor_pct_obj" in out:
            out["hand_excess_pct_obj"] = out["hand_rmse_pct_obj"] - out["hand_floor_pct_obj"]
        if stages.hand_in is not None and "obj_mass" in truth:
            acc = truth["box_acc"] if "box_acc" in truth else stages.obj_dyn.acom_W
            normal = np.einsum("tci,tci->tc", labels["lambda_o"], stages.hand_in.normal)
            squeeze, limit = hand_squeeze(normal, float(truth["obj_mass"]), acc, g)
            out["hand_normal_max_N"] = float(squeeze[sl].max())
            out["squeeze_ratio"] = float((squeeze / limit)[sl].max())
    return out


def verdict(figures: dict, scenario: str, perturbation: str) -> list[str]:
    """The targets a case misses (empty: it passes)."""
    p = props(scenario)
    missed = []
    if perturbation in ("mu_off50", "mu_low50"):  # reported only
        return [] if figures.get("converged", True) else ["converged"]
    known = perturbation in KNOWN_FRICTION
    for key, limit in TARGETS.items():
        if key not in figures:
            continue
        if key == "seat_split_pct_bw" and "seat_oracle_pct_bw" in figures:
            limit = max(limit, ORACLE_FACTOR * figures["seat_oracle_pct_bw"])
        if key in ("hand_excess_pct_obj", "ground_excess_pct_bw") and p.push and not known:
            continue
        if key == "hand_excess_pct_obj" and known:
            limit = KNOWN_FRICTION_HAND_PCT_OBJ
        if key == "squeeze_ratio" and not p.holding:
            continue
        if not figures[key] <= limit:
            missed.append(key)
    target = torque_target(scenario, perturbation)
    oracle = figures.get("torque_oracle_ratio")
    if oracle is not None:  # where the law itself cannot do better: within 1.2 × the oracle
        target = max(target, ORACLE_FACTOR * oracle)
    if not figures["torque_norm_ratio"] <= target:
        missed.append("torque_norm_ratio")
    if not figures.get("converged", True):
        missed.append("converged")
    return missed


# --------------------------------------------------------------------------------------------
# Running
# --------------------------------------------------------------------------------------------


def _load_npz(path: Path) -> dict:
    with np.load(path, allow_pickle=False) as f:
        return {k: f[k] for k in f.files}


def scenario_data(
    name: str, duration_s: float | None, root: Path, sim_seed: int = 0, sim_gains=(),
    fps_hz: float | None = None, sim_person=(),
) -> tuple[dict, dict]:  # fmt: skip
    """``(seq, truth)`` arrays of scenario ``name``: read from ``root`` when a simulation of
    the same length (simulator seed: 0 the nominal amplitudes, others vary them by up to
    ±15 %; controller settings ``sim_gains``, ``NAME=VALUE`` texts of
    :func:`pipelines.simulate.parse_gains`; the body ``sim_person``, ``NAME=VALUE`` texts of
    :func:`pipelines.simulate.parse_person`; recorded at ``fps_hz``, default the simulator's
    30 fps) is there, else simulated (and written there)."""
    from pipelines import simulate as S

    gains, person = S.parse_gains(sim_gains), S.parse_person(sim_person)
    fps = float(fps_hz or S.FPS_HZ)
    folder = root / f"{name}_{S.SCENARIO_NAMES.get(name, name)}"
    if sim_seed:
        folder = folder.with_name(f"{folder.name}_seed{sim_seed}")
    for text in sorted(sim_gains):
        folder = folder.with_name(f"{folder.name}_{text.replace('=', '')}")
    folder = folder.with_name(folder.name + person.suffix() + S.rate_suffix(fps))
    length = duration_s if duration_s is not None else S.DEFAULT_DURATION_S[name]
    frames = int(round(length * fps)) + 1
    seq_path, truth_path = folder / "seq.npz", folder / "truth.npz"
    if seq_path.exists() and truth_path.exists():
        seq, truth = _load_npz(seq_path), _load_npz(truth_path)
        if len(truth["time_s"]) == frames and len(seq["root_orient"]) == frames:
            return seq, truth
    sim = S.simulate(name, duration_s, seed=sim_seed, fps_hz=fps, gains=gains, person=person)
    folder.mkdir(parents=True, exist_ok=True)
    S.write_npz(seq_path, sim["seq"])
    S.write_npz(truth_path, sim["truth"])
    return sim["seq"], sim["truth"]


def _simulated(name: str, *args) -> tuple[dict, dict] | str:
    """:func:`scenario_data`, or the simulator's error as text where the simulation fails
    (e.g. diverges for another body, ``--sim-person``)."""
    try:
        return scenario_data(name, *args)
    except RuntimeError as exc:
        return f"simulation: {exc}"


def case_seed(scenario: str, perturbation: str, draw: int = 0) -> int:
    """The deterministic seed of a case's perturbation; ``draw`` > 0 gives other noise
    draws of the same perturbation (the held-out-like check of ``--draw``).

    >>> table, other = case_seed("b", "jitter_lo", 0), case_seed("b", "jitter_lo", 1)
    >>> table == case_seed("b", "jitter_lo") != other
    True
    """
    suffix = f"/draw{draw}" if draw else ""
    return zlib.crc32(f"{scenario}/{perturbation}{suffix}".encode())


ORACLE_SKIPS = frozenset({"zup_frame"})
"""Perturbations whose joint frames differ from the truth's (the oracle compares components)."""
ORACLE_W_JOINT_TORQUE = 1.0
"""``w_joint_torque`` of the torque oracle: 1000 × the default, so the torque error decides
over the prior."""


def torque_oracle(seq, stages, truth: dict, cfg) -> float:
    """The torque oracle's ratio (see ``torque_norm_ratio``): the force stage over exactly the
    law's reachable forces, its joint-torque term measuring the distance from the truth's
    torques (:func:`forcelabel.solve.force_stage.solve_forces`): the best the law allows."""
    import dataclasses

    from forcelabel.labeling import _assemble, _problem
    from forcelabel.solve import solve_forces

    oracle_cfg = dataclasses.replace(
        cfg, solver=dataclasses.replace(cfg.solver, w_joint_torque=ORACLE_W_JOINT_TORQUE)
    )
    data = _problem(stages, seq.num_frames)
    result = solve_forces(data, oracle_cfg, joint_torque_reference=truth["joint_torque"])
    labels = _assemble(seq, oracle_cfg, stages, data, result, 0.0)
    return compare(labels.arrays, truth)["torque_norm_ratio"]


SEAT_ORACLE_WEIGHT = 1.0
"""Weight of the seat oracle's rows ``(Σ_seat λ − seat_force) / W`` (per body weight², like the
solver's weights): above the joint term (1e-3) and the prior, below the root rows (1e3), so the
body stays balanced (median root residual 0.001 % BW on the seated lean)."""


def seat_oracle(seq, stages, truth: dict, cfg) -> float:
    """The seat oracle's split, % BW (see ``soracle``): the force stage with rows pulling the
    summed force of the non-foot scene points (:func:`foot_mask`) to the truth's
    ``seat_force``."""
    from forcelabel.labeling import _assemble, _problem
    from forcelabel.solve import solve_forces

    data = _problem(stages, seq.num_frames)
    T, C = data.num_frames, data.num_points
    seat = np.flatnonzero(~foot_mask(stages.scene_in.names))
    w = np.sqrt(SEAT_ORACLE_WEIGHT) / data.weight_N
    maps = np.zeros((T, C, 3, 3))
    maps[:, seat] = w * np.eye(3)
    targets = w * np.asarray(truth["seat_force"], dtype=float)
    result = solve_forces(data, cfg, extra_rows=(maps, targets))
    labels = _assemble(seq, cfg, stages, data, result, 0.0)
    return compare(labels.arrays, truth)["seat_split_pct_bw"]


def run_case(
    scenario: str, perturbation: str, seq_arrays: dict, truth: dict, cfg=None, out_dir=None,
    draw: int = 0,
) -> dict:  # fmt: skip
    """Perturb (noise draw ``draw``, :func:`case_seed`), label and compare one case; returns
    its figures (``error`` when it failed)."""
    from forcelabel.config import Config
    from forcelabel.labeling import label_sequence, prepare_stages
    from forcelabel.sequence import validate_sequence

    cfg = cfg or Config()
    start = time.perf_counter()
    try:
        if perturbation in FRICTION_CASES:  # a push labelled with a given floor friction
            base, factor = FRICTION_CASES[perturbation]
            arrays = P.perturb(base, seq_arrays, case_seed(scenario, base, draw))
            arrays["obj_scene_friction"] = np.array(factor * floor_friction(scenario))
        else:
            arrays = P.perturb(perturbation, seq_arrays, case_seed(scenario, perturbation, draw))
        seq = validate_sequence(arrays, f"{scenario}/{perturbation}")
        labels = label_sequence(seq, cfg)
        stages = prepare_stages(seq, cfg, None)
        figures = compare(labels.arrays, truth, stages)
        if perturbation not in ORACLE_SKIPS:
            figures["torque_oracle_ratio"] = torque_oracle(seq, stages, truth, cfg)
        if "seat_force" in truth:
            figures["seat_oracle_pct_bw"] = seat_oracle(seq, stages, truth, cfg)
        figures["converged"] = bool(labels.quality["converged"])
        figures["frames"] = labels.quality["frames"]
        figures["ipopt"] = list(labels.quality["ipopt_status"])
        if out_dir is not None:
            folder = Path(out_dir)
            folder.mkdir(parents=True, exist_ok=True)
            np.savez(folder / "seq.npz", **arrays)
            labels.save(folder / "labels.npz")
    except Exception as exc:  # one broken case must not hide the others
        figures = {"error": describe_exception(exc)}
    figures["solve_s"] = time.perf_counter() - start
    figures["missed"] = (
        ["error"] if "error" in figures else verdict(figures, scenario, perturbation)
    )
    figures["passed"] = not figures["missed"]
    return figures


def available_scenarios(scenarios: str | None) -> list[str]:
    """The scenario letters to run: those named (or the defaults) that the simulator has."""
    from pipelines.simulate import SCENARIOS as SIMULATED

    if not scenarios:
        return [s for s in SIMULATED if props(s).default]
    unknown = [s for s in scenarios if s not in SIMULATED]
    if unknown:
        raise ValueError(f"unknown scenario(s) {''.join(unknown)}; choose from {SIMULATED}")
    return list(dict.fromkeys(scenarios))


def parse_perturbations(text: str | None) -> list[str]:
    """``"all"`` / None → every perturbation of the table; ``"variants"`` → the held-out-like
    :data:`pipelines.perturb.VARIANTS`; ``"a,b"`` → those (validated)."""
    known = list(P.PERTURBATIONS) + list(FRICTION_CASES)
    if text is None or text == "all":
        return known
    if text == "variants":
        return list(P.VARIANTS)
    known += list(P.VARIANTS)
    names = [t.strip() for t in text.split(",") if t.strip()]
    unknown = [n for n in names if n not in known]
    if unknown:
        raise ValueError(f"unknown perturbation(s) {unknown}; choose from {known}")
    return names


def run(
    scenarios: str | None = None,
    duration_s: float | None = None,
    out_dir: Path | None = None,
    cfg=None,
    perturbations: list[str] | None = None,
    jobs: int = 1,
    draw: int = 0,
    sim_seed: int = 0,
    sim_gains=(),
    fps_hz: float | None = None,
    sim_person=(),
) -> dict:
    """Simulate each scenario once, label it under each perturbation and compare.

    Returns ``{scenario: {perturbation: figures}}`` (``hands_*`` only for scenarios with an
    object). ``jobs`` > 1 runs simulations and cases in that many processes. ``draw`` and
    ``sim_seed`` (0: the table's) give other noise draws and other simulated amplitudes of
    the same cases: targets should hold on them too. ``sim_gains`` (``NAME=VALUE`` texts)
    simulate another controller (:class:`pipelines.simulate.Gains`), ``sim_person`` another
    body (:class:`pipelines.simulate.Person`: mass, stature, gender); ``fps_hz`` records the
    simulations at another rate (default the simulator's 30 fps).
    """
    from joblib import Parallel, delayed

    names = available_scenarios(scenarios)
    perts = list(perturbations) if perturbations is not None else parse_perturbations("all")
    parallel = Parallel(n_jobs=jobs) if jobs > 1 else None

    def map_(fn, args):
        if parallel is None:
            return [fn(*a) for a in args]
        return parallel(delayed(fn)(*a) for a in args)

    with tempfile.TemporaryDirectory() as tmp:
        root = Path(out_dir or tmp)
        root.mkdir(parents=True, exist_ok=True)
        sims = map_(
            _simulated,
            [(n, duration_s, root, sim_seed, sim_gains, fps_hz, sim_person) for n in names],
        )
        data = {n: sim for n, sim in zip(names, sims) if not isinstance(sim, str)}
        cases = [
            (n, p)
            for n in data
            for p in perts
            if p not in P.NEEDS_OBJECT or "obj_verts" in data[n][0]
            if p not in P.NEEDS_SCENE or {"scene_verts", "scene_origin"} & set(data[n][0])
            if p not in FRICTION_CASES
        ] + [(n, p) for n in data for p in perts if p in FRICTION_CASES and props(n).push]
        cases_dir = None if out_dir is None else root / "cases"
        args = [
            (n, p, data[n][0], data[n][1], cfg, cases_dir and cases_dir / f"{n}_{p}", draw)
            for n, p in cases
        ]
        figures = map_(run_case, args)
    results: dict = {n: {} for n in names}
    for n, sim in zip(names, sims):
        if isinstance(sim, str):  # the simulator failed: one failed row, the others go on
            results[n]["simulation"] = {"error": sim, "solve_s": 0.0, "missed": ["simulation"],
                                        "passed": False}  # fmt: skip
    for (n, p), f in zip(cases, figures):
        results[n][p] = f
    return results


# --------------------------------------------------------------------------------------------
# Table
# --------------------------------------------------------------------------------------------

COLUMNS = (
    # header, width, target text
    ("case", 17, "target"),
    ("ground", 8, "≤fl+.5"),
    ("floor", 7, ""),
    ("seat", 6, "≤3"),
    ("soracle", 8, "×1.2"),
    ("hand", 8, "≤hf+3"),
    ("hfloor", 7, ""),
    ("τ ratio", 11, "≤.3/.5/.6"),
    ("oracle", 7, "×1.2"),
    ("root", 7, "≤1"),
    ("adh", 6, "≤1"),
    ("foot", 6, "≤2"),
    ("squeeze", 8, "≤1"),
    ("conv", 5, "yes"),
    ("time", 6, ""),
)


def _row(cells: list[str]) -> str:
    first = f"{cells[0]:<{COLUMNS[0][1]}}"
    return first + "".join(f"{c:>{w}}" for c, (_, w, _) in zip(cells[1:], COLUMNS[1:]))


def format_table(results: dict) -> str:
    """The one table of every case (see the module docstring for the columns)."""
    lines = [
        _row([c[0] for c in COLUMNS]) + "  result",
        _row([c[2] for c in COLUMNS]),
    ]

    def num(r, key, fmt=".2f"):
        return f"{r[key]:{fmt}}" if key in r else "-"

    for scenario, cases in results.items():
        p = props(scenario)
        for pert, r in cases.items():
            label = f"{scenario} {pert}"
            if "error" in r:
                lines.append(_row([label] + ["-"] * (len(COLUMNS) - 2) + [f"{r['solve_s']:.1f}"])
                             + f"  FAIL {r['error'][:120]}")  # fmt: skip
                continue
            hand, ground = num(r, "hand_rmse_pct_obj"), num(r, "ground_rmse_pct_bw")
            if p.push and pert not in KNOWN_FRICTION:  # reported, no target (module docstring)
                hand, ground = (f"({v})" if v != "-" else v for v in (hand, ground))
            squeeze = num(r, "squeeze_ratio") if p.holding else "-"
            tau = f"{r['torque_norm_ratio']:.2f}/{torque_target(scenario, pert):g}"
            status = ",".join(sorted(set(r["ipopt"])))
            result = "PASS" if r["passed"] else "FAIL " + ",".join(r["missed"])
            lines.append(
                _row(
                    [
                        label,
                        ground,
                        num(r, "ground_floor_pct_bw"),
                        num(r, "seat_split_pct_bw"),
                        num(r, "seat_oracle_pct_bw"),
                        hand,
                        num(r, "hand_floor_pct_obj"),
                        tau,
                        num(r, "torque_oracle_ratio"),
                        num(r, "root_median_pct_bw", ".3f"),
                        num(r, "adhesion_N"),
                        num(r, "foot_off_pct_bw"),
                        squeeze,
                        "yes" if r["converged"] else "NO",
                        f"{r['solve_s']:.1f}",
                    ]
                )
                + f"  {result}"
                + ("" if r["converged"] else f" ({status})")
            )
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument(
        "scenarios", nargs="?", default=None, help="scenario letters, e.g. abcd (default: all "
        "default scenarios the simulator has)"
    )  # fmt: skip
    parser.add_argument(
        "--perturb", default="all", help="comma-separated, all (the table: "
        f"{','.join(P.PERTURBATIONS)}) or variants ({','.join(P.VARIANTS)})"
    )
    parser.add_argument("--duration", type=float, default=None, help="seconds per scenario")
    parser.add_argument("--out", type=Path, default=None, help="keep the simulations and cases")
    parser.add_argument("--jobs", type=int, default=1, help="parallel processes")
    parser.add_argument(
        "--draw", type=int, default=0, help="another noise draw of every perturbation (0: the "
        "table's)"
    )  # fmt: skip
    parser.add_argument(
        "--sim-seed", type=int, default=0, help="simulate with other amplitudes (±15 %%; 0: "
        "nominal)"
    )  # fmt: skip
    parser.add_argument(
        "--sim-gains", action="append", default=[], metavar="NAME=VALUE", help="simulate "
        "with a controller setting over the defaults (pipelines.simulate.Gains), e.g. "
        "reg_leg_torque=1e-4 (a seated person with relaxed legs); repeatable"
    )  # fmt: skip
    parser.add_argument(
        "--sim-person", action="append", default=[], metavar="NAME=VALUE", help="simulate "
        "another body than the 75 kg male (pipelines.simulate.Person): mass_kg=58, "
        "scale=0.93, gender=female; repeatable"
    )  # fmt: skip
    parser.add_argument(
        "--fps", type=float, default=None, help="record the simulations at this rate, frames/s "
        "(600 / K: 30, 40, 50, 60, 75, 100, 120, ...; default 30)"
    )  # fmt: skip
    args = parser.parse_args(argv)
    try:
        perts = parse_perturbations(args.perturb)
        available_scenarios(args.scenarios)
        from pipelines.simulate import parse_gains, parse_person, steps_per_frame

        parse_gains(args.sim_gains)
        parse_person(args.sim_person)
        if args.fps is not None:
            steps_per_frame(args.fps)
    except ValueError as exc:
        parser.error(str(exc))
    results = run(
        args.scenarios, args.duration, args.out, perturbations=perts, jobs=args.jobs,
        draw=args.draw, sim_seed=args.sim_seed, sim_gains=tuple(args.sim_gains),
        fps_hz=args.fps, sim_person=tuple(args.sim_person),
    )  # fmt: skip
    print(format_table(results))
    ok = all(r["passed"] for cases in results.values() for r in cases.values())
    n = sum(len(c) for c in results.values())
    failed = sum(not r["passed"] for c in results.values() for r in c.values())
    print(f"{n - failed}/{n} cases pass" + ("" if ok else f"; {failed} miss a target"))
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
