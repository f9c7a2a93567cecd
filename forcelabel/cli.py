"""The ``forcelabel`` command line.

Subcommands: ``solve`` (label one sequence: contact coefficients, forces, torques, and a
quality summary), ``check`` (read and validate a ``seq.npz``, build its body, run kinematics
and inverse dynamics, print a summary), ``mjcf`` (export the sequence's body to MuJoCo) and
``label`` (a whole dataset into an HDF5 store, resumable: :mod:`forcelabel.batch`; its exit
codes are in its help), and ``plot``, ``render``, ``report`` (the views:
:mod:`forcelabel.views_cli`). Exit codes: 0 success; 1 the labels were written but the solve did not
converge (they are marked so in ``meta``); 2 bad input (the message names the file, the key
and the problem).
"""

from __future__ import annotations

import argparse
import sys
import time
import warnings
from pathlib import Path

import numpy as np

from forcelabel import __version__
from forcelabel.errors import ForceLabelError
from forcelabel.views_cli import add_view_commands

EXIT_NOT_CONVERGED = 1
EXIT_BAD_INPUT = 2


def _add_body_args(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("seq", type=Path, help="the sequence (.npz, see seq_npz.md)")
    parser.add_argument(
        "--body-model",
        type=Path,
        default=None,
        help="SMPL/SMPL-H/SMPL-X model file (.npz/.pkl) for mesh-based segment inertias; "
        "loading it may run code (pickle): pass only files you trust",
    )


def _load(args):
    from forcelabel.body import build_body
    from forcelabel.sequence import read_sequence

    seq = read_sequence(args.seq)
    return seq, build_body(seq, body_model_file=args.body_model)


def cmd_check(args) -> int:
    from forcelabel.dynamics import JOINTS, ROOT_FORCE, ROOT_TORQUE, body_dynamics
    from forcelabel.kinematics import FilterConfig, body_trajectory

    start = time.perf_counter()
    seq, body = _load(args)
    cfg = FilterConfig(args.window, args.poly_order)
    traj = body_trajectory(seq, body.model, cfg)
    dyn = body_dynamics(body, traj)
    elapsed = time.perf_counter() - start
    weight = body.total_mass_kg * float(np.linalg.norm(seq.gravity_mps2))
    root_force = np.linalg.norm(dyn.tau_id[:, ROOT_FORCE], axis=1)
    root_torque = np.linalg.norm(dyn.tau_id[:, ROOT_TORQUE], axis=1)
    joint_torque = np.abs(dyn.tau_id[:, JOINTS]).max()
    obj = seq.obj
    print(f"{seq.source}: '{seq.seq_name}' is a valid seq.npz")
    duration = seq.num_frames / seq.fps_hz
    print(f"  frames        {seq.num_frames} at {seq.fps_hz:g} fps ({duration:.2f} s)")
    mass_source = body.segments.notes.get("mass_source", "file")
    print(
        f"  body          {body.total_mass_kg:.1f} kg (mass from {mass_source}), inertia from "
        f"{body.segments.source}, gender table {seq.gender}"
    )
    print(
        f"  candidates    {len(body.scene_points)} human-scene, "
        f"{len(body.hand_points)} hand-object points"
    )
    obj_text = "none" if obj is None else f"{obj.mass_kg:.2f} kg, {len(obj.faces)} faces"
    print(f"  object        {obj_text}")
    print(f"  filter        {cfg.poly_order}-degree fit over {cfg.window_frames} frames")
    print("  external wrench the motion needs (no contact model yet: all of it is 'root'):")
    print(
        f"    force   median {np.median(root_force) / weight * 100:6.1f} % body weight, "
        f"max {root_force.max() / weight * 100:6.1f} %"
    )
    print(
        f"    torque  median {np.median(root_torque):6.1f} N·m about the pelvis, "
        f"max {root_torque.max():6.1f} N·m"
    )
    print(f"  largest joint torque {joint_torque:.1f} N·m")
    print(f"  time          {elapsed:.2f} s ({seq.num_frames / elapsed:,.0f} frames/s)")
    return 0


def _resting_moves(arrays, sign: float = 1.0) -> dict[str, np.ndarray]:
    """Per resting part that the rest calibration moved by 1 mm or more somewhere (``"left
    foot"``, ``"buttocks"``, ``"right thigh"``), its largest gap per frame (T,) m over its
    points (the labels' ``scene_offset_m``; a pitched sole's points move by different
    amounts): out (``sign`` 1) or in (``sign`` −1, the depth a sunk part was given)."""
    from forcelabel.contact_points import point_part, point_side

    offsets = arrays.get("scene_offset_m")
    moves: dict[str, np.ndarray] = {}
    if offsets is None:
        return moves
    for c, name in enumerate(arrays["names_s"]):
        part, side = point_part(str(name)), point_side(str(name))
        label = {"foot": f"{side} foot", "seat": f"{side} thigh" if side else "buttocks"}.get(part)
        if label is not None:
            moves[label] = np.maximum(moves.get(label, 0.0), sign * offsets[:, c])
    return {label: gap for label, gap in moves.items() if gap.max() >= 1e-3}


def cmd_solve(args) -> int:
    from forcelabel.config import Config
    from forcelabel.labeling import label_sequence
    from forcelabel.sequence import read_sequence

    cfg = Config.from_toml(args.config) if args.config else Config()
    if args.contact_model:
        law = cfg.contact_law.to_dict() | {"model": args.contact_model}
        cfg = Config.from_dict(cfg.to_dict() | {"contact_law": law})
    out = args.output or args.seq.with_name(args.seq.stem + "_labels.npz")
    if out.suffix not in (".npz", ".h5"):
        raise ValueError(f"{out}: the output must be .npz or .h5 (a one-sequence label shard)")
    seq = read_sequence(args.seq)
    labels = label_sequence(seq, cfg, body_model_file=args.body_model)
    if out.suffix == ".h5":
        from forcelabel.label_store import write_shard

        obj = seq.obj
        info = {
            "object_mass_kg": None if obj is None else obj.mass_kg,
            "object_mass_source": None if obj is None else "seq.npz obj_mass",
        }
        write_shard(out, [(seq.seq_name, labels, seq, info)])
    else:
        labels.save(out)
    q = labels.quality
    print(
        f"{seq.source}: {q['frames']} frames in {q['wall_s']:.1f} s "
        f"({q['frames_per_s']:.0f} frames/s; solver build {labels.meta['solver']['build_s']:.1f} s)"
    )
    solver = labels.meta["solver"]
    status = ", ".join(sorted(set(q["ipopt_status"])))
    print(f"  solver       {solver['method']}: {status}")
    if solver.get("law_misfit_N_max") is not None:
        print(f"  law misfit   {solver['law_misfit_N_max']:.1e} N (coefficients → forces)")
    print(
        f"  root force   median {q['root_force_pct_bw_median']:.2f} %, "
        f"p95 {q['root_force_pct_bw_p95']:.2f} % of body weight"
    )
    print(
        f"  root torque  median {q['root_torque_Nm_median']:.2f}, "
        f"p95 {q['root_torque_Nm_p95']:.2f} N·m"
    )
    if q["object_force_pct_weight_median"] is not None:
        obj = q["object_force_pct_weight_median"]
        print(f"  object       median residual {obj:.2f} % of its weight")
    print(
        f"  contact      max normal force {q['max_normal_force_N']:.0f} N, "
        f"{100 * q['contact_frame_share']:.0f} % of frames with contact"
    )
    if q.get("hand_squeeze_ratio_max") is not None:
        print(
            f"  hands        summed normal force max {q['hand_squeeze_N_max']:.0f} N, "
            f"{q['hand_squeeze_ratio_max']:.2f} × the squeeze limit 3 m (g + |a|) + 20 N"
        )
    if labels.meta.get("object_scene_mu") is not None:
        print(
            f"  friction     object on the scene: Coulomb μ {labels.meta['object_scene_mu']:g} "
            f"({labels.meta['object_scene_mu_source']})"
        )
    offset_mm = 1000 * labels.meta["ground_offset_m"]
    if abs(offset_mm) >= 1.0:
        print(f"  ground       moved {offset_mm:+.1f} mm to where the planted points rest")
    planted = labels.meta.get("planted_height_m")
    if planted is not None and abs(1000 * planted - offset_mm) >= 5.0:
        law = cfg.contact_law
        print(f"  ground       the planted points rest {1000 * planted:+.1f} mm from the ground "
              f"plane, beyond the calibration's limits (+{1000 * law.ground_calibration_m:.0f} "
              f"/ −{1000 * max(law.ground_calibration_m, law.sink_calibration_m):.0f} mm, "
              "[contact_law] ground_calibration_m / sink_calibration_m): not moved; if the "
              "capture floats or sinks that much, raise them")  # fmt: skip
    for part, gap_m in _resting_moves(labels.arrays).items():
        share, most_mm = 100 * (gap_m >= 1e-3).mean(), 1000 * gap_m.max()
        print(f"  {part:12s} scene moved out to it (floating or pitched while planted) in "
              f"{share:.0f} % of frames, at most {most_mm:.1f} mm")  # fmt: skip
    for part, gap_m in _resting_moves(labels.arrays, -1.0).items():
        share, most_mm = 100 * (gap_m >= 1e-3).mean(), 1000 * gap_m.max()
        print(f"  {part:12s} scene moved in to it (sunk deep into it) in {share:.0f} % of "
              f"frames, at most {most_mm:.1f} mm")  # fmt: skip
    for side, gap_m in (labels.meta.get("hand_offset_m") or {}).items():
        if 1000 * gap_m >= 1.0:
            print(f"  {side + ' hand':12s} object surface moved {1000 * gap_m:.1f} mm out to it")
    object_mm = 1000 * (labels.meta.get("object_offset_m") or 0.0)
    if object_mm >= 1.0:
        print(f"  {'object':12s} scene moved {object_mm:.1f} mm out to it (floating where it "
              "rests on it)")  # fmt: skip
    verdict = "PASS" if q["passed"] else "FAIL"
    print(f"  quality      {verdict} ({q['pass_rule']})")
    print(f"wrote {out}")
    if not q["converged"]:
        print(
            "forcelabel: warning: the solve did not converge; labels written, marked in meta",
            file=sys.stderr,
        )
        return EXIT_NOT_CONVERGED
    return 0


def cmd_mjcf(args) -> int:
    from forcelabel.mjcf import export_mjcf

    seq, body = _load(args)
    out = args.output or args.seq.with_suffix(".xml")
    export_mjcf(body, out, name=seq.seq_name)
    sites = len(body.scene_points) + len(body.hand_points)
    print(f"wrote {out} ({body.total_mass_kg:.1f} kg, {sites} sites)")
    return 0


EXIT_SOME_FAILED = 1
EXIT_INTERRUPTED = 130


def cmd_label(args) -> int:
    from forcelabel.batch import run_dataset
    from forcelabel.config import Config

    if args.dataset in ("omomo", "trumans") and args.data_root is None:
        raise ValueError(f"--dataset {args.dataset} needs --data-root (the release's folder)")
    if args.jobs is not None and args.jobs < 1:
        raise ValueError(f"--jobs must be >= 1, got {args.jobs}")
    backend = args.backend or ("dask" if args.scheduler else "loky")
    cfg = Config.from_toml(args.config) if args.config else Config()
    try:
        report = run_dataset(
            args.dataset,
            args.out,
            data_root=args.data_root,
            config=cfg,
            jobs=args.jobs,
            backend=backend,
            scheduler=args.scheduler,
            split=args.split,
            only=args.only,
            limit=args.limit,
            masses=args.masses,
            body_masses=args.body_masses,
            timeout_s=args.timeout if args.timeout > 0 else None,
            progress=None if args.quiet else sys.stderr,
        )
    except KeyboardInterrupt:
        print(
            f"forcelabel: interrupted; {args.out / 'manifest.json'} records what is done: "
            "run the same command again to resume",
            file=sys.stderr,
        )
        return EXIT_INTERRUPTED
    for line in report.lines():
        print(line)
    return EXIT_SOME_FAILED if report.failed else 0


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="forcelabel", description="Physically consistent force labels for motion capture."
    )
    parser.add_argument("--version", action="version", version=f"forcelabel {__version__}")
    sub = parser.add_subparsers(dest="command", required=True)
    solve = sub.add_parser("solve", help="label one sequence with forces and report its quality")
    _add_body_args(solve)
    solve.add_argument("-o", "--output", type=Path, default=None, help="output .npz")
    solve.add_argument("--config", type=Path, default=None, help="TOML configuration")
    solve.add_argument("--contact-model", choices=("interphys", "physpt"), default=None)
    solve.set_defaults(func=cmd_solve)
    check = sub.add_parser("check", help="validate a seq.npz and run inverse dynamics on it")
    _add_body_args(check)
    check.add_argument("--window", type=int, default=11, help="filter window, frames (odd)")
    check.add_argument("--poly-order", type=int, default=4, help="filter polynomial degree")
    check.set_defaults(func=cmd_check)
    mjcf = sub.add_parser("mjcf", help="export the sequence's body as MuJoCo MJCF")
    _add_body_args(mjcf)
    mjcf.add_argument("-o", "--output", type=Path, default=None, help="output .xml")
    mjcf.set_defaults(func=cmd_mjcf)
    _add_label_parser(sub)
    add_view_commands(sub)  # plot, render, report
    return parser


def _add_label_parser(sub) -> None:
    from forcelabel.batch import DEFAULT_TIMEOUT_S

    label = sub.add_parser(
        "label",
        help="label a whole dataset into an HDF5 store (parallel, resumable)",
        description="Label every sequence of a dataset: one shard per sequence under "
        "OUT/shards, OUT/dataset.h5 joining them, OUT/manifest.json recording each sequence's "
        "state (a rerun skips what is done with the same inputs and configuration). Exit "
        "codes: 0 every sequence done; 1 some failed (see the manifest); 2 cannot run.",
    )
    label.add_argument(
        "--dataset",
        required=True,
        help="omomo, trumans, sample, or a custom adapter: 'module:function' or 'module' "
        "(its iter_sequences), importable from here",
    )
    label.add_argument("--data-root", type=Path, default=None, help="the dataset's folder")
    label.add_argument("--out", type=Path, required=True, help="output folder")
    label.add_argument(
        "--jobs",
        type=int,
        default=None,
        help="sequences labelled at once (loky: processes, default 1; dask without "
        "--scheduler: LocalCluster workers; with it: every worker thread, --jobs unused)",
    )
    label.add_argument(
        "--backend",
        choices=("loky", "dask"),
        default=None,
        help="default loky (dask with --scheduler)",
    )
    label.add_argument(
        "--scheduler", default=None, help="address of a running Dask scheduler (tcp://host:port)"
    )
    label.add_argument("--config", type=Path, default=None, help="TOML configuration")
    label.add_argument("--split", default=None, help="the adapter's split (train, test, ...)")
    label.add_argument("--only", nargs="+", metavar="NAME", default=None, help="these sequences")
    label.add_argument("--limit", type=int, default=None, help="at most N sequences")
    label.add_argument("--masses", type=Path, default=None, help="object mass override (TOML)")
    label.add_argument(
        "--body-masses",
        type=Path,
        default=None,
        metavar="FILE",
        help="per-subject body masses, kg (TOML; keys: OMOMO sub<N> or seq_name, TRUMANS a "
        "segment name or prefix); without: estimated from the skeleton's stature",
    )
    label.add_argument(
        "--timeout",
        type=float,
        default=DEFAULT_TIMEOUT_S,
        metavar="S",
        help=f"per-sequence time limit, s, first solver build included (default "
        f"{DEFAULT_TIMEOUT_S:g}; 0: none)",
    )
    label.add_argument("--quiet", action="store_true", help="no progress bar")
    label.set_defaults(func=cmd_label)


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    with warnings.catch_warnings():
        warnings.simplefilter("always")
        warnings.showwarning = _show_warning
        try:
            return args.func(args)
        except (ForceLabelError, ValueError) as err:
            print(f"forcelabel: error: {err}", file=sys.stderr)
            return EXIT_BAD_INPUT


def _show_warning(message, category, filename, lineno, file=None, line=None):
    print(f"forcelabel: warning: {message}", file=sys.stderr)


if __name__ == "__main__":
    raise SystemExit(main())
