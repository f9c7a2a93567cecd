"""The ``plot``, ``render`` and ``report`` subcommands (issue #7): seeing the labels.

Wiring into :mod:`forcelabel.cli` is one call on its subparsers object::

    from forcelabel.views_cli import add_view_commands
    add_view_commands(sub)          # in build_parser(), after the other subcommands

Each parser sets ``func`` to its handler (:func:`cmd_plot`, :func:`cmd_render`,
:func:`cmd_report`), which returns the exit code: 0 written; 2 bad input (raised as
:class:`forcelabel.plots.ViewError`, a :class:`~forcelabel.errors.ForceLabelError`, which
``cli.main`` prints as one line and maps to 2).
"""

from __future__ import annotations

import argparse
from pathlib import Path

__all__ = ["add_view_commands", "cmd_plot", "cmd_render", "cmd_report"]


def cmd_plot(args) -> int:
    """``forcelabel plot LABELS [--seq NAME] -o FIG.png``."""
    from forcelabel.plots import load_labels, plot_sequence

    labels = load_labels(args.labels, args.seq)
    out = args.output or Path(f"{labels.name}_forces.png")
    plot_sequence(labels, out, dpi=args.dpi)
    print(f"wrote {out} ({labels.name}, {labels.num_frames} frames)")
    return 0


def cmd_render(args) -> int:
    """``forcelabel render LABELS [--seq NAME] [--seq-npz SEQ.npz] -o OUT.(png|glb|html|...)``."""
    from forcelabel.render import Scales, auto_scales, load_render_data, render

    data = load_render_data(
        args.labels,
        seq=args.seq,
        seq_npz=args.seq_npz,
        object_mesh=args.object_mesh,
        ground_z_m=args.ground_z,
    )
    scales = auto_scales(data)
    if args.force_scale or args.torque_scale:
        scales = Scales(
            args.force_scale or scales.force_N_per_m, args.torque_scale or scales.torque_Nm_per_m
        )
    out = render(
        data,
        args.output,
        frame=args.frame,
        scales=scales,
        stride=args.stride,
        elev=args.elev,
        azim=args.azim,
    )
    print(f"wrote {out} ({data.name}; " + "; ".join(scales.legend()) + ")")
    return 0


def cmd_report(args) -> int:
    """``forcelabel report DATASET_DIR -o REPORT.html``."""
    from forcelabel.report import build_report

    result = build_report(args.dataset_dir, args.output, worst=args.worst)
    print(
        f"wrote {result.path} ({result.num_sequences} sequences, {result.num_failed} failed; "
        f"plots in {result.files_dir})"
    )
    return 0


def add_view_commands(subparsers) -> None:
    """Register ``plot``, ``render`` and ``report`` on ``subparsers`` (an
    ``argparse._SubParsersAction``, as returned by ``parser.add_subparsers()``)."""
    plot = subparsers.add_parser(
        "plot",
        help="figure of one labelled sequence: forces, residuals, torques, coefficients",
        description="One figure per sequence: whole-body balance (Σ contact forces against "
        "m (a_com - g) = tau_root_force + Σ contact forces), force per foot, per hand and on the "
        "object, the root residual in % of body weight, joint-torque norms per joint group, "
        "the contact coefficients kappa and mu of A and B per point over time.",
    )
    plot.add_argument("labels", type=Path, help="labels .npz (forcelabel solve) or store .h5")
    plot.add_argument("--seq", default=None, help="sequence of the store (default: the first)")
    plot.add_argument("-o", "--output", type=Path, default=None, help="figure (.png/.pdf/.svg)")
    plot.add_argument("--dpi", type=int, default=100, help="resolution (default 100)")
    plot.set_defaults(func=cmd_plot)

    render = subparsers.add_parser(
        "render",
        help="3-D view: skeleton, object, ground, force arrows (png, glb, html, gif, mp4)",
        description="Red arrows: object -> human; yellow: scene -> human; blue: scene -> "
        "object; orange discs: joint torques (radius ~ torque). A labels .npz holds no motion: "
        "give the input sequence with --seq-npz; an HDF5 store holds it. The store keeps no "
        "object mesh: the object is the convex hull of its contact candidates unless "
        "--object-mesh or --seq-npz gives one. Formats by suffix: .png (one frame), .glb (one "
        "frame), .html (every frame, slider), .gif, .mp4 (needs ffmpeg).",
    )
    render.add_argument("labels", type=Path, help="labels .npz or store .h5")
    render.add_argument("--seq", default=None, help="sequence of the store (default: the first)")
    render.add_argument(
        "--seq-npz", type=Path, default=None, help="the input seq.npz (required for a .npz)"
    )
    render.add_argument("-o", "--output", type=Path, required=True, help="OUT.png|glb|html|gif|mp4")
    render.add_argument(
        "--frame",
        type=int,
        default=None,
        help="frame for png/glb, start of the html slider (default: largest contact force)",
    )
    render.add_argument("--stride", type=int, default=1, help="every Nth frame (gif, mp4)")
    render.add_argument(
        "--force-scale", type=float, default=None, metavar="N_PER_M", help="N per metre of arrow"
    )
    render.add_argument(
        "--torque-scale",
        type=float,
        default=None,
        metavar="NM_PER_M",
        help="N·m per metre of disc radius",
    )
    render.add_argument("--object-mesh", type=Path, default=None, help="object mesh file (m)")
    render.add_argument("--ground-z", type=float, default=None, help="ground height, m")
    render.add_argument("--elev", type=float, default=15.0, help="view elevation, degrees")
    render.add_argument("--azim", type=float, default=-60.0, help="view azimuth, degrees")
    render.set_defaults(func=cmd_render)

    report = subparsers.add_parser(
        "report",
        help="HTML quality report of a labelled dataset (the output of forcelabel label)",
        description="Self-contained HTML: sequences, frames, failures and their errors "
        "(manifest.json), residual distributions, contact statistics per object, the worst "
        "sequences with their figures (written to REPORT_files/ next to the report).",
    )
    report.add_argument("dataset_dir", type=Path, help="OUT of forcelabel label")
    report.add_argument("-o", "--output", type=Path, required=True, help="REPORT.html")
    report.add_argument("--worst", type=int, default=5, help="worst sequences plotted (5)")
    report.set_defaults(func=cmd_report)


def _standalone(argv=None) -> int:  # pragma: no cover - a convenience before cli.py wires it
    from forcelabel.errors import ForceLabelError

    parser = argparse.ArgumentParser(prog="forcelabel")
    add_view_commands(parser.add_subparsers(dest="command", required=True))
    args = parser.parse_args(argv)
    try:
        return args.func(args)
    except (ForceLabelError, ValueError) as err:
        import sys

        print(f"forcelabel: error: {err}", file=sys.stderr)
        return 2


if __name__ == "__main__":  # pragma: no cover
    raise SystemExit(_standalone())
