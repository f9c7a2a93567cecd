"""The ``forcelabel`` command line.

Subcommands: ``solve`` (label one sequence: contact coefficients, forces, torques, and a
quality summary), ``check`` (read and validate a ``seq.npz``, build its body, run kinematics
and inverse dynamics, print a summary) and ``mjcf`` (export the sequence's body to MuJoCo).
Exit codes: 0 success; 1 the labels were written but the solve did not converge (they are
marked so in ``meta``); 2 bad input (the message names the file, the key and the problem).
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
    from forcelabel.dynamics import ROOT_FORCE, ROOT_TORQUE, body_dynamics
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
    joint_torque = np.abs(dyn.tau_id[:, :69]).max()
    obj = seq.obj
    print(f"{seq.source}: '{seq.seq_name}' is a valid seq.npz")
    duration = seq.num_frames / seq.fps_hz
    print(f"  frames        {seq.num_frames} at {seq.fps_hz:g} fps ({duration:.2f} s)")
    print(
        f"  body          {body.total_mass_kg:.1f} kg, inertia from {body.segments.source}, "
        f"gender table {seq.gender}"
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


def cmd_solve(args) -> int:
    from forcelabel.config import Config
    from forcelabel.labeling import label_sequence
    from forcelabel.sequence import read_sequence

    cfg = Config.from_toml(args.config) if args.config else Config()
    if args.contact_model:
        law = cfg.contact_law.to_dict() | {"model": args.contact_model}
        cfg = Config.from_dict(cfg.to_dict() | {"contact_law": law})
    out = args.output or args.seq.with_name(args.seq.stem + "_labels.npz")
    if out.suffix != ".npz":
        raise ValueError(
            f"{out}: only .npz output exists yet (HDF5 arrives with the dataset schema)"
        )
    seq = read_sequence(args.seq)
    labels = label_sequence(seq, cfg, body_model_file=args.body_model)
    labels.save(out)
    q = labels.quality
    print(
        f"{seq.source}: {q['frames']} frames in {q['wall_s']:.1f} s "
        f"({q['frames_per_s']:.0f} frames/s; solver build {labels.meta['solver']['build_s']:.1f} s)"
    )
    print(f"  IPOPT        {', '.join(q['ipopt_status'])}")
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
    return parser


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
