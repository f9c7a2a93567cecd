"""End-to-end labelling throughput: read, geometry, dynamics, solve, write.

Ours: ``forcelabel solve``'s path (``read_sequence`` → ``label_sequence`` → ``Labels.save``)
on a 300-frame sequence, reported with the one-off solver build excluded (what every further
sequence of the same shape costs) and included. Baseline, measured in the same run: the
straightforward formulation — all 75 Euler–Lagrange rows as residuals, all ``τ`` as
variables, the contact law substituted, constants embedded, one NLP for the whole sequence —
on the first ``BASELINE_FRAMES`` frames (it does not scale to 300 in a benchmark's time).

Two sequences: a synthetic person standing (18 scene points), and — the issue's case — a
simulated 4 kg box lift (``pipelines.simulate`` scenario c, MuJoCo, dev extra): ground plus a
hand-held object, 18 scene + 12 hand + 8 object-hull points. Each is labelled twice: the first
time includes the solver build and the process's first imports, the second is what every
further sequence of the same shape costs. The box lift's baseline is the straightforward NLP
of the same sequence with every point and the object's equations.
"""

from __future__ import annotations

import tempfile
import time
from pathlib import Path

import casadi as ca
import numpy as np

from forcelabel.config import Config
from forcelabel.labeling import label_sequence
from forcelabel.sequence import read_sequence
from pipelines.synthetic import standing_motion, write_npz

TARGET_FPS = 100.0
BASELINE_FRAMES = 10


def _straightforward_fps(seq, cfg: Config, num_frames: int) -> float:
    """Build and solve the naive NLP on the first ``num_frames`` frames; frames per second.

    Same inputs as the labeller (its own stage preparation), every contact group, and with an
    object its Newton–Euler residual coupled by the third law; but all 75 rows as residuals,
    all ``τ`` as variables, the law substituted per point, constants embedded, one NLP.
    """
    from forcelabel.contact_law import contact_force_function
    from forcelabel.labeling import prepare_stages

    start = time.perf_counter()
    st = prepare_stages(seq, cfg, None)
    groups = [st.scene_in] + ([st.hand_in, st.obj_scene_in] if st.hand_in is not None else [])
    prior = np.array([2e4, 2e2, 1e3, 0.5])
    root_weight = np.concatenate([np.full(69, 1e-4), np.ones(6)])
    opti = ca.Opti()
    cost = 0
    for t in range(num_frames):
        tau = opti.variable(75)
        residual = st.dyn.tau_id[t] - tau
        obj_force, obj_torque = 0, 0
        for inputs in groups:
            law = contact_force_function(cfg.contact_law, inputs.group)
            coeff = opti.variable(4, len(inputs.names))
            opti.subject_to(opti.bounded(1e-6, coeff, 50))
            cost = cost + 1e-4 * ca.sumsqr(coeff - 1)
            for c in range(len(inputs.names)):
                f, _ = law(
                    coeff[:, c] * prior,
                    inputs.p_rel_m[t, c],
                    inputs.normal[t, c],
                    inputs.v_rel_mps[t, c],
                    inputs.friction_source[t, c],
                )
                if inputs.jacobian is not None:  # on the human
                    residual = residual - ca.mtimes(inputs.jacobian[t, c].T, f)
                if inputs.group != "scene":  # on the object: −f from a hand, f from the scene
                    on_obj = -f if inputs.group == "hand" else f
                    at = inputs.nearest_W if inputs.group == "hand" else inputs.points_W
                    lever = at[t, c] - st.obj_dyn.origin_W[t]
                    obj_force = obj_force + on_obj
                    obj_torque = obj_torque + ca.cross(ca.DM(lever), on_obj)
        cost = cost + ca.sumsqr(
            np.sqrt(root_weight) * (residual + tau * (root_weight < 1)) / st.weight_N
        )
        if st.obj_dyn is not None:
            wrench = st.obj_dyn.wrench_W[t]
            cost = cost + ca.sumsqr(
                ca.vertcat(wrench[0:3] - obj_torque, wrench[3:6] - obj_force) / st.obj_weight_N
            )
    opti.minimize(cost)
    opti.solver("ipopt", {"print_time": False}, {"print_level": 0, "sb": "yes", "max_iter": 200})
    opti.solve()
    return num_frames / (time.perf_counter() - start)


def _box_lift(cfg: Config, quick: bool) -> list[dict]:
    try:
        from pipelines.simulate import simulate
    except ImportError:  # mujoco (dev extra) missing
        return []
    num_frames = 90 if quick else 300
    with tempfile.TemporaryDirectory() as tmp:
        sim = simulate("c", num_frames / 30.0, out_dir=Path(tmp))
        walls = []
        for _ in range(2):  # cold (build, first imports), then warm
            start = time.perf_counter()
            seq = read_sequence(sim["paths"]["seq"])
            labels = label_sequence(seq, cfg)
            labels.save(Path(tmp) / "labels.npz")
            walls.append(time.perf_counter() - start)
    T = seq.num_frames
    points = sum(len(labels.arrays[k]) for k in ("names_s", "names_o", "names_obj_s"))
    baseline = _straightforward_fps(seq, cfg, 5 if quick else BASELINE_FRAMES)
    fps = T / walls[1]
    return [
        {
            "name": f"label box lift {T} frames, {points} points, built",
            "value": fps,
            "unit": "frames/s/core",
            "baseline": f"straightforward NLP with the object ({BASELINE_FRAMES} frames)",
            "baseline_value": baseline,
            "ratio_vs_baseline": fps / baseline,
            "target": f">= {TARGET_FPS:.0f} frames/s/core",
            "met": fps >= TARGET_FPS,
        },
        {
            "name": f"label box lift {T} frames incl. solver build",
            "value": T / walls[0],
            "unit": "frames/s/core",
        },
    ]


def run(quick: bool = False) -> list[dict]:
    num_frames = 90 if quick else 300
    cfg = Config()
    with tempfile.TemporaryDirectory() as tmp:
        path = write_npz(
            Path(tmp) / "standing_seq.npz", standing_motion(num_frames, arm_amplitude_rad=0.6)
        )
        out = Path(tmp) / "labels.npz"
        cold_start = time.perf_counter()
        labels = label_sequence(read_sequence(path), cfg)
        labels.save(out)
        cold = time.perf_counter() - cold_start
        warm_start = time.perf_counter()
        labels = label_sequence(read_sequence(path), cfg)  # the built solver is reused
        labels.save(out)
        warm = time.perf_counter() - warm_start
        seq = read_sequence(path)
    baseline = _straightforward_fps(seq, cfg, 5 if quick else BASELINE_FRAMES)
    fps = num_frames / warm
    return [
        {
            "name": f"label standing {num_frames} frames, 18 points, built",
            "value": fps,
            "unit": "frames/s/core",
            "baseline": f"straightforward NLP ({BASELINE_FRAMES} frames)",
            "baseline_value": baseline,
            "ratio_vs_baseline": fps / baseline,
            "target": f">= {TARGET_FPS:.0f} frames/s/core",
            "met": fps >= TARGET_FPS,
        },
        {
            "name": f"label standing {num_frames} frames incl. build",
            "value": num_frames / cold,
            "unit": "frames/s/core",
        },
        *_box_lift(cfg, quick),
    ]
