"""A labelled dataset at a glance: one self-contained HTML report (``forcelabel report``).

Input: the output folder of ``forcelabel label`` — ``dataset.h5`` (the index, read with
:func:`forcelabel.label_store.open_dataset`; without it, every ``shards/*.h5``) and
``manifest.json`` (per-sequence ``state`` done / failed / skipped, ``reason``, ``error``,
``traceback``, ``quality``; see :mod:`forcelabel.batch.manifest`). Both are optional. The
manifest is read by the run's own reader (:func:`forcelabel.batch.read_manifest`): one it
refuses (unreadable, another format or version, malformed) is reported as a problem and the
report goes on from the store alone; a missing key of an entry is shown as "–". A store file
may be given instead of a folder.

The report shows: the manifest's run fields; counts of sequences and frames by state; every
failure with its reason, error and traceback; the distributions of the root residual force (%
body weight) and of the object residual force (% object weight), per frame over the dataset
and per sequence (median), as histograms embedded as base64 PNG; contact statistics per
object (``info["object"]``); how many sequences have an estimated body mass
(``meta["body_mass"]``, :mod:`forcelabel.body_mass`); a table of every sequence, with how far
the labeller moved the ground, the grasped surfaces and the resting parts' scene to the
capture (a sequence that needed much is worth a look); the worst
sequences (largest median
root residual force) with their :func:`forcelabel.plots.sequence_figure` and a 3-D frame
(:func:`forcelabel.render.render_png`) written to ``REPORT_files/`` next to the report and
linked. The HTML references nothing outside itself except those files.
"""

from __future__ import annotations

import base64
import html
import io
import json
import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from forcelabel.layout import WRENCH_FORCE
from forcelabel.plots import STANDARD_GRAVITY_MPS2, ViewError

__all__ = ["DatasetSummary", "ReportResult", "build_report", "collect"]

CONTACT_FRACTION = 0.01
"""A point is in contact when its force exceeds this fraction of the body (object) weight."""
_G = float(np.linalg.norm(STANDARD_GRAVITY_MPS2))


@dataclass
class SequenceRow:
    """One sequence: what the manifest and the store say about it."""

    name: str
    state: str = "–"
    entry: dict = field(default_factory=dict)
    in_store: bool = False
    store: Path | None = None  # the store file it was read from
    frames: int | None = None
    quality: dict = field(default_factory=dict)
    info: dict = field(default_factory=dict)
    body_mass_kg: float | None = None
    body_mass_source: str | None = None  # meta["body_mass"]["source"] (manifest, else store)
    object_mass_kg: float | None = None
    root_pct: np.ndarray | None = None  # (T,) % body weight
    obj_pct: np.ndarray | None = None  # (T,) % object weight
    contact: dict = field(default_factory=dict)
    calibration: dict = field(default_factory=dict)  # see _calibration

    @property
    def object(self) -> str:
        """``info["object"]`` or "none"."""
        obj = self.info.get("object")
        return "none" if obj in (None, "") else str(obj)

    @property
    def root_median(self) -> float | None:
        """Median root residual force, % body weight (quality, else from the arrays)."""
        value = self.quality.get("root_force_pct_bw_median")
        if value is None and self.root_pct is not None and self.root_pct.size:
            value = float(np.median(self.root_pct))
        return None if value is None else float(value)


@dataclass
class DatasetSummary:
    """What :func:`collect` found in a dataset folder."""

    root: Path
    manifest: dict | None
    problems: list[str]
    rows: dict[str, SequenceRow]
    store_path: Path | None

    def by_state(self) -> dict[str, list[SequenceRow]]:
        """Rows grouped by state, in the order done, failed, skipped, others."""
        out: dict[str, list[SequenceRow]] = {}
        for row in self.rows.values():
            out.setdefault(row.state, []).append(row)
        order = {"done": 0, "failed": 1, "skipped": 2}
        return dict(sorted(out.items(), key=lambda kv: (order.get(kv[0], 3), kv[0])))


@dataclass
class ReportResult:
    """The report written: its path, the folder of its plots, counts, the worst names."""

    path: Path
    files_dir: Path
    num_sequences: int
    num_failed: int
    worst: list[str]


# --------------------------------------------------------------------------------------------
# Reading
# --------------------------------------------------------------------------------------------


def _read_manifest(root: Path) -> tuple[dict | None, list[str]]:
    """The folder's manifest through the run's reader (:func:`forcelabel.batch.read_manifest`),
    or None if absent; and the problem met (unreadable, not a manifest of this version,
    malformed), which the report shows instead of the manifest's fields."""
    from forcelabel.batch import MANIFEST_NAME, BatchError, read_manifest

    if not (root / MANIFEST_NAME).exists():
        return None, []
    try:
        return read_manifest(root), []
    except BatchError as exc:
        return None, [str(exc)]


def _stores(root: Path, manifest: dict | None) -> list[Path]:
    if root.is_file():
        return [root]
    index = root / str((manifest or {}).get("index") or "dataset.h5")
    if index.exists():
        return [index]
    return sorted((root / "shards").glob("*.h5"))


def _contact_stats(arrays: dict, weight_N: float, obj_weight_N: float | None) -> dict:
    """Per-sequence contact figures (shares of frames, forces N)."""
    T = arrays["lambda_s"].shape[0]
    out: dict[str, Any] = {"frames": T}
    normal = arrays.get("normal_force_s")
    if normal is not None and normal.size:
        out["scene_contact_share"] = float(
            np.mean((normal > CONTACT_FRACTION * weight_N).any(axis=1))
        )
    lam_o = arrays["lambda_o"]
    if lam_o.size:
        from forcelabel.plots import hand_groups

        per_point = np.linalg.norm(lam_o, axis=2)
        in_contact = (per_point > CONTACT_FRACTION * weight_N).any(axis=1)
        groups = hand_groups(arrays.get("names_o", [])) or {"hands": np.arange(lam_o.shape[1])}
        per_hand = np.stack(
            [np.linalg.norm(lam_o[:, idx].sum(axis=1), axis=1) for idx in groups.values()], 1
        )  # (T, hands) N: ‖Σ λ_o‖ of each hand
        out["hand_contact_share"] = float(np.mean(in_contact))
        out["hand_force_mean_N"] = float(per_hand[in_contact].mean()) if in_contact.any() else 0.0
        out["hand_force_p95_N"] = float(np.percentile(per_hand, 95))
        out["hand_point_force_max_N"] = float(per_point.max())
    scene = arrays.get("obj_scene_force")
    if scene is not None and obj_weight_N:
        supported = np.linalg.norm(scene, axis=1) > CONTACT_FRACTION * obj_weight_N
        out["object_on_scene_share"] = float(np.mean(supported))
    return out


def _calibration(meta: dict, arrays: dict) -> dict:
    """How far the labeller moved the geometry to the capture (m): the ground
    (``meta["ground_offset_m"]``), each hand's grasped surface (``meta["hand_offset_m"]``), the
    object's scene surface (``meta["object_offset_m"]``) and the rest calibration
    (``scene_offset_m``: the share of frames where some resting point was moved out 1 mm or
    more, and the most any was; the same for the moves in to a part sunk into the scene)."""
    out: dict[str, Any] = {"ground_m": meta.get("ground_offset_m")}
    out["hands_m"] = {k: v for k, v in (meta.get("hand_offset_m") or {}).items() if v}
    out["object_m"] = meta.get("object_offset_m") or 0.0
    rest = arrays.get("scene_offset_m")
    if rest is not None and rest.size:
        for key, moved in (("rest", rest), ("sink", -rest)):
            out[f"{key}_share"] = float(np.mean((moved >= 1e-3).any(axis=1)))
            out[f"{key}_max_m"] = float(max(moved.max(), 0.0))
    return out


def _calibration_text(c: dict) -> str | None:
    """One line of :func:`_calibration`'s figures that are 1 mm or more, mm."""
    parts = []
    if c.get("ground_m") is not None and abs(c["ground_m"]) >= 1e-3:
        parts.append(f"ground {1000 * c['ground_m']:+.1f}")
    for side, gap in sorted((c.get("hands_m") or {}).items()):
        if gap >= 1e-3:
            parts.append(f"{side} hand {1000 * gap:.1f}")
    if c.get("object_m", 0.0) >= 1e-3:
        parts.append(f"object {1000 * c['object_m']:.1f}")
    for key in ("rest", "sink"):
        if c.get(f"{key}_max_m", 0.0) >= 1e-3:
            most, share = 1000 * c[f"{key}_max_m"], 100 * c[f"{key}_share"]
            parts.append(f"{key} ≤ {most:.1f} in {share:.0f} %")
    return "; ".join(parts) if parts else ("–" if not c else "none")


def collect(dataset_dir: str | Path) -> DatasetSummary:
    """Read a dataset folder's manifest and store into one :class:`SequenceRow` per name."""
    from forcelabel.label_store import LabelStoreError, open_dataset

    root = Path(dataset_dir)
    if not root.exists():
        raise ViewError(f"{root}: no such folder")
    manifest, problems = (None, []) if root.is_file() else _read_manifest(root)
    rows: dict[str, SequenceRow] = {}
    for name, entry in ((manifest or {}).get("sequences") or {}).items():
        rows[name] = SequenceRow(
            name=name,
            state=str(entry.get("state", "–")),
            entry=entry,
            frames=entry.get("frames"),
            quality=entry.get("quality") if isinstance(entry.get("quality"), dict) else {},
        )
        if isinstance(entry.get("body_mass"), dict):
            rows[name].body_mass_source = entry["body_mass"].get("source")
    stores = _stores(root, manifest)
    if not stores and manifest is None:
        raise ViewError(f"{root}: neither manifest.json nor dataset.h5 nor shards/*.h5 found")
    keys = ("residual_root", "residual_obj", "lambda_s", "lambda_o", "normal_force_s", "names_o",
            "scene_offset_m")  # fmt: skip
    store_path = stores[0] if len(stores) == 1 else None
    for path in stores:
        try:
            ds = open_dataset(path)
        except LabelStoreError as exc:
            problems.append(str(exc))
            continue
        with ds:
            for name in ds.names:
                row = rows.setdefault(name, SequenceRow(name=name, state="done"))
                try:
                    attrs = ds.attrs(name)
                    have = set(ds.keys(name))
                    arrays = ds.read(name, [k for k in (*keys, "obj_scene_force") if k in have])
                except LabelStoreError as exc:
                    problems.append(str(exc))
                    continue
                row.in_store = True
                row.store = path
                row.frames = int(attrs.get("num_frames", arrays["lambda_s"].shape[0]))
                row.quality = attrs.get("quality") or row.quality
                row.info = attrs.get("info") or {}
                meta = attrs.get("meta") or {}
                body = meta.get("body") or {}
                row.body_mass_kg = body.get("total_mass_kg")
                if isinstance(meta.get("body_mass"), dict):
                    row.body_mass_source = meta["body_mass"].get("source", row.body_mass_source)
                    if row.body_mass_kg is None:
                        row.body_mass_kg = meta["body_mass"].get("kg")
                row.calibration = _calibration(meta, arrays)
                obj = meta.get("object") or {}
                row.object_mass_kg = obj.get("mass_kg", row.info.get("object_mass_kg"))
                if row.body_mass_kg:
                    weight = row.body_mass_kg * _G
                    root_force = arrays["residual_root"][:, WRENCH_FORCE]
                    row.root_pct = 100 * np.linalg.norm(root_force, axis=1) / weight
                    w_o = row.object_mass_kg * _G if row.object_mass_kg else None
                    if w_o:
                        obj_force = arrays["residual_obj"][:, WRENCH_FORCE]
                        row.obj_pct = 100 * np.linalg.norm(obj_force, axis=1) / w_o
                    row.contact = _contact_stats(arrays, weight, w_o)
    return DatasetSummary(root, manifest, problems, rows, store_path)


# --------------------------------------------------------------------------------------------
# Figures
# --------------------------------------------------------------------------------------------


def _png_base64(fig) -> str:
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=90)
    return base64.b64encode(buf.getvalue()).decode("ascii")


def _hist(ax, values: np.ndarray, title: str, xlabel: str, threshold: float | None) -> None:
    values = values[np.isfinite(values)]
    ax.set_title(title, fontsize=10)
    ax.set_xlabel(xlabel)
    ax.set_ylabel("count")
    if values.size == 0:
        ax.text(0.5, 0.5, "no data", ha="center", va="center", transform=ax.transAxes)
        return
    positive = values[values > 0]
    if positive.size and positive.max() / max(positive.min(), 1e-12) > 100:
        lo = max(positive.min(), positive.max() * 1e-6)
        bins = np.geomspace(lo, positive.max() * 1.0001, 40)
        ax.hist(np.clip(values, lo, None), bins=bins, color="#7b3294", alpha=0.85)
        ax.set_xscale("log")
    else:
        ax.hist(values, bins=40, color="#7b3294", alpha=0.85)
    med = float(np.median(values))
    ax.axvline(med, color="#000", lw=1, ls="--", label=f"median {med:.3g}")
    if threshold is not None:
        ax.axvline(
            threshold, color="#d62728", lw=1, ls=":", label=f"{threshold:g} % (rule: median ≤)"
        )
    ax.legend(fontsize=8)


def residual_histograms(summary: DatasetSummary) -> str | None:
    """Base64 PNG of four histograms (root and object residual, per frame and per sequence)."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    rows = [r for r in summary.rows.values() if r.in_store]
    if not rows:
        return None
    root_frames = np.concatenate([r.root_pct for r in rows if r.root_pct is not None] or [[]])
    root_seq = np.array([r.root_median for r in rows if r.root_median is not None])
    obj = [r.obj_pct for r in rows if r.obj_pct is not None]
    obj_frames = np.concatenate(obj or [[]])
    obj_seq = np.array([float(np.median(o)) for o in obj if o.size])
    fig = Figure(figsize=(12, 7), layout="constrained")
    FigureCanvasAgg(fig)
    axes = fig.subplots(2, 2)
    _hist(axes[0, 0], root_frames, "Root residual force, every frame", "% body weight", 1.0)
    _hist(axes[0, 1], root_seq, "Root residual force, median per sequence", "% body weight", 1.0)
    _hist(axes[1, 0], obj_frames, "Object residual force, every frame", "% object weight", None)
    _hist(
        axes[1, 1], obj_seq, "Object residual force, median per sequence", "% object weight", None
    )
    return _png_base64(fig)


# --------------------------------------------------------------------------------------------
# HTML
# --------------------------------------------------------------------------------------------


def _e(value: Any) -> str:
    return html.escape("–" if value is None else str(value))


def _num(value: Any, fmt: str = ".3g") -> str:
    if value is None:
        return "–"
    if isinstance(value, bool):
        return "yes" if value else "no"
    try:
        return format(float(value), fmt)
    except (TypeError, ValueError):
        return _e(value)


def _table(header: list[str], rows: list[list[str]], cls: str = "") -> str:
    head = "".join(f"<th>{h}</th>" for h in header)
    body = "".join("<tr>" + "".join(f"<td>{c}</td>" for c in row) + "</tr>" for row in rows)
    return f'<table class="{cls}"><thead><tr>{head}</tr></thead><tbody>{body}</tbody></table>'


def _safe(name: str) -> str:
    return re.sub(r"[^A-Za-z0-9._-]+", "_", name) or "sequence"


def _object_table(summary: DatasetSummary) -> str:
    groups: dict[str, list[SequenceRow]] = {}
    for row in summary.rows.values():
        if row.in_store:
            groups.setdefault(row.object, []).append(row)
    if not groups:
        return "<p>No labelled sequences in the store.</p>"

    def mean(rows, key, weight_by_frames=True):
        vals = [(r.contact.get(key), r.frames or 0) for r in rows if r.contact.get(key) is not None]
        if not vals:
            return None
        v, w = np.array(vals, dtype=float).T
        return float(np.average(v, weights=w if weight_by_frames and w.sum() > 0 else None))

    out = []
    for obj, rows in sorted(groups.items()):
        masses = [r.object_mass_kg for r in rows if r.object_mass_kg]
        obj_res = np.concatenate([r.obj_pct for r in rows if r.obj_pct is not None] or [[]])
        passed = [bool(r.quality.get("passed")) for r in rows if "passed" in r.quality]
        out.append(
            [
                _e(obj),
                str(len(rows)),
                str(sum(r.frames or 0 for r in rows)),
                _num(np.mean(masses) if masses else None),
                _num(mean(rows, "scene_contact_share"), ".0%"),
                _num(mean(rows, "hand_contact_share"), ".0%"),
                _num(mean(rows, "hand_force_mean_N"), ".0f"),
                _num(
                    max((r.contact.get("hand_force_p95_N", 0) for r in rows), default=None), ".0f"
                ),
                _num(mean(rows, "object_on_scene_share"), ".0%"),
                _num(np.median(obj_res) if obj_res.size else None),
                _num(np.mean(passed) if passed else None, ".0%"),
            ]
        )
    header = [
        "object",
        "sequences",
        "frames",
        "mass (kg)",
        "frames with scene contact",
        "frames with hand contact",
        "mean force per hand in hand contact (N)",
        "max p95 force per hand (N)",
        "frames object on scene",
        "median object residual (% obj. wt)",
        "passing",
    ]
    note = (
        f"<p class=note>Contact: a point's force (scene: its normal force) above "
        f"{CONTACT_FRACTION:.0%} of body weight (object on scene: of object weight); "
        "force per hand: ‖Σ λ_o‖ over the hand's points (object → human); shares and means "
        "weighted by frames.</p>"
    )
    return _table(header, out) + note


def _failures(summary: DatasetSummary) -> str:
    failed = [r for r in summary.rows.values() if r.state == "failed"]
    if not failed:
        return "<p>No failures.</p>"
    rows = []
    for r in sorted(failed, key=lambda r: r.name):
        e = r.entry
        extra = {k: v for k, v in e.items() if k not in ("state", "reason", "error", "traceback")}
        details = ""
        if e.get("traceback"):
            details += f"<details><summary>traceback</summary><pre>{_e(e['traceback'])}</pre>"
            details += "</details>"
        if extra:
            text = json.dumps(extra, indent=1, default=str)
            details += f"<details><summary>entry</summary><pre>{_e(text)}</pre></details>"
        rows.append([_e(r.name), _e(e.get("reason")), f"<pre>{_e(e.get('error'))}</pre>" + details])
    return _table(["sequence", "reason", "error"], rows, "fail")


def _all_sequences(summary: DatasetSummary) -> str:
    rows = []
    for r in sorted(summary.rows.values(), key=lambda r: r.name):
        q = r.quality
        state = r.state + ("" if r.in_store or r.state != "done" else " (not in the store)")
        cls = "bad" if r.state == "failed" or q.get("passed") is False else ""
        rows.append(
            [
                f'<span class="{cls}">{_e(r.name)}</span>',
                _e(state),
                _e(r.entry.get("reason") if r.state != "done" else None),
                _e(r.info.get("subject")),
                _e(r.object if r.info or r.in_store else None),
                _num(r.frames, ".0f"),
                _e(
                    None
                    if r.body_mass_kg is None
                    else f"{r.body_mass_kg:.1f} ({r.body_mass_source or '–'})"
                ),
                _num(r.root_median),
                _num(q.get("root_force_pct_bw_p95")),
                _num(q.get("object_force_pct_weight_median")),
                _e(_calibration_text(r.calibration) if r.in_store else None),
                _num(q.get("converged")),
                _num(q.get("passed")),
                _num(q.get("wall_s"), ".0f"),
            ]
        )
    header = [
        "sequence",
        "state",
        "reason",
        "subject",
        "object",
        "frames",
        "body mass (kg, source)",
        "root residual median (% BW)",
        "p95 (% BW)",
        "object residual median (% obj. wt)",
        "geometry moved to the capture (mm; rest, sink: frames)",
        "converged",
        "passed",
        "wall (s)",
    ]
    return _table(header, rows)


def _worst(summary: DatasetSummary, files_dir: Path, html_dir: Path, n: int, render: bool):
    """Plots of the ``n`` stored sequences with the largest median root residual."""
    from forcelabel.plots import load_labels, plot_sequence

    ranked = sorted(
        (r for r in summary.rows.values() if r.in_store and r.root_median is not None),
        key=lambda r: -r.root_median,
    )[: max(0, n)]
    if not ranked:
        return "<p>No labelled sequences to plot.</p>", []
    files_dir.mkdir(parents=True, exist_ok=True)
    parts = []
    for r in ranked:
        store = r.store
        labels = load_labels(store, r.name)
        fig_path = plot_sequence(labels, files_dir / f"{_safe(r.name)}.png", dpi=80)
        rel = fig_path.relative_to(html_dir).as_posix()
        links = f'<a href="{_e(rel)}"><img src="{_e(rel)}" width="560" alt="forces"></a>'
        if render:
            from forcelabel.render import load_render_data, render_png

            try:
                view = render_png(
                    load_render_data(store, r.name), files_dir / f"{_safe(r.name)}_3d.png"
                )
                vrel = view.relative_to(html_dir).as_posix()
                links += f' <a href="{_e(vrel)}"><img src="{_e(vrel)}" width="400" alt="3-D"></a>'
            except ViewError as exc:
                links += f"<p>no 3-D view: {_e(exc)}</p>"
        q = r.quality
        parts.append(
            f"<h3>{_e(r.name)}</h3><p>median root residual {_num(r.root_median)} % BW, p95 "
            f"{_num(q.get('root_force_pct_bw_p95'))} % BW; converged {_num(q.get('converged'))},"
            f" passed {_num(q.get('passed'))}; object {_e(r.object)}</p>{links}"
        )
    return "\n".join(parts), [r.name for r in ranked]


_CSS = """
body{font-family:sans-serif;margin:20px;color:#222;max-width:1400px}
table{border-collapse:collapse;margin:8px 0;font-size:13px}
th,td{border:1px solid #ccc;padding:3px 6px;text-align:left;vertical-align:top}
th{background:#f0f0f0}
pre{white-space:pre-wrap;margin:0;font-size:12px;max-width:900px}
.bad{color:#b00}
.note{font-size:12px;color:#666}
.fail td{background:#fff6f6}
"""


def _body_mass_summary(rows: list[SequenceRow]) -> str:
    """A paragraph: how many stored sequences have an estimated body mass, by source."""
    from forcelabel.body_mass import ESTIMATED_SOURCES

    sources = [r.body_mass_source or "unknown" for r in rows]
    if not sources:
        return ""
    counts = {s: sources.count(s) for s in sorted(set(sources))}
    estimated = sum(counts.get(s, 0) for s in ESTIMATED_SOURCES)
    by_source = ", ".join(f"{_e(s)} {n}" for s, n in counts.items())
    cls = ' class="bad"' if estimated else ""
    return (
        f"<p{cls}>Body mass estimated (from the skeleton's stature, or the default mass) for "
        f"{estimated} of {len(sources)} labelled sequences; by source: {by_source}. An "
        "estimated mass scales every force; give known masses with "
        "<code>forcelabel label --body-masses FILE</code>.</p>"
    )


def build_report(
    dataset_dir: str | Path, out: str | Path, worst: int = 5, render: bool = True
) -> ReportResult:
    """Write the HTML report of a dataset folder (see the module docstring).

    Parameters
    ----------
    dataset_dir : the output folder of ``forcelabel label`` (or a store ``.h5``).
    out : the report (``.html``); its figures go to ``<out stem>_files/`` beside it.
    worst : how many of the worst sequences get plots.
    render : also a 3-D frame of each worst sequence (:func:`forcelabel.render.render_png`).
    """
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    files_dir = out.parent / f"{out.stem}_files"
    summary = collect(dataset_dir)
    by_state = summary.by_state()
    frames = {
        s: sum(r.frames or 0 for r in rows if isinstance(r.frames, (int, float)))
        for s, rows in by_state.items()
    }
    counts = [[_e(s), str(len(rows)), str(frames[s])] for s, rows in by_state.items()]
    counts.append(["<b>all</b>", str(len(summary.rows)), str(sum(frames.values()))])
    stored = [r for r in summary.rows.values() if r.in_store]
    medians = np.array([r.root_median for r in stored if r.root_median is not None])
    passed = [bool(r.quality.get("passed")) for r in stored if "passed" in r.quality]
    quality = (
        f"<p>Over {len(medians)} labelled sequences, the per-sequence median root residual "
        f"force is {np.median(medians):.3g} % body weight (median) and "
        f"{np.percentile(medians, 95):.3g} % (p95); "
        f"{np.mean(passed):.0%} pass the quality rule.</p>"
        if medians.size and passed
        else ""
    )
    quality += _body_mass_summary(stored)
    meta_rows = []
    if summary.manifest is not None:
        for k, v in summary.manifest.items():
            if k == "sequences":
                continue
            if k == "runs" and isinstance(v, list):
                text = f"{len(v)} run(s); last: " + json.dumps(v[-1] if v else {}, default=str)
            elif isinstance(v, (dict, list)):
                text = json.dumps(v, default=str)
            else:
                text = str(v)
            meta_rows.append([_e(k), f"<pre>{_e(text)}</pre>"])
    hist = residual_histograms(summary)
    hist_html = (
        f'<img alt="residual histograms" src="data:image/png;base64,{hist}">'
        if hist
        else "<p>No labelled sequences in the store.</p>"
    )
    worst_html, worst_names = _worst(summary, files_dir, out.parent, worst, render)
    problems = "".join(f"<li>{_e(p)}</li>" for p in summary.problems)
    title = f"forcelabel report: {summary.root.name or summary.root}"
    page = f"""<!DOCTYPE html>
<html lang="en"><head><meta charset="utf-8"><title>{_e(title)}</title>
<style>{_CSS}</style></head><body>
<h1>{_e(title)}</h1>
<p>Folder <code>{_e(summary.root)}</code>; manifest: {"yes" if summary.manifest else "none"};
store: <code>{_e(summary.store_path or "shards")}</code>.</p>
{f"<ul class=bad>{problems}</ul>" if problems else ""}
<h2>Sequences</h2>
{_table(["state", "sequences", "frames"], counts)}
{quality}
{_table(["manifest field", "value"], meta_rows) if meta_rows else ""}
<h2>Failures</h2>
{_failures(summary)}
<h2>Residuals</h2>
<p class=note>Root residual: the root force no contact explains, ‖tau[:, 72:75]‖, in % of body
weight (m · 9.81 m/s²); the quality rule asks for a median ≤ 1 %. Object residual: the object's
Newton–Euler force residual, ‖residual_obj[:, 3:6]‖, in % of its weight.</p>
{hist_html}
<h2>Contacts per object</h2>
{_object_table(summary)}
<h2>Worst sequences</h2>
<p class=note>Ranked by the median root residual force; figures in
<code>{_e(files_dir.name)}/</code>.</p>
{worst_html}
<h2>All sequences</h2>
{_all_sequences(summary)}
</body></html>
"""
    out.write_text(page, encoding="utf-8")
    failed = len(by_state.get("failed", []))
    return ReportResult(out, files_dir, len(summary.rows), failed, worst_names)
