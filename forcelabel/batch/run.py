"""The run (:func:`run_dataset`): plan, dispatch, record each result, join the shards."""

from __future__ import annotations

import contextlib
import os
import time
from collections.abc import Callable, Iterable, Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import TextIO

from forcelabel import __version__
from forcelabel.batch.adapters import _open_adapter, default_data_root, resolve_adapter
from forcelabel.batch.backends import _backend
from forcelabel.batch.child import _close_label_process
from forcelabel.batch.folder import (
    INDEX_NAME,
    LOGS_DIR,
    SHARDS_DIR,
    BatchError,
    _file_stem,
    _locked,
    _now,
    _prepare_out,
    _remove_leftovers,
)
from forcelabel.batch.manifest import _done_matches, _drop_shard, _Manifest
from forcelabel.batch.worker import _json_ready, _label_task, _manifest_quality, _Task
from forcelabel.config import Config
from forcelabel.errors import ForceLabelError, describe_exception

DEFAULT_TIMEOUT_S = 3600.0
"""Per-sequence limit of ``forcelabel label``, s, a worker's first solver build included: a
guard against a hung worker, far above a normal solve. Measured on the sample's box sequences
on a loaded 2-core machine, the default ``force_first`` solve builds in ~0.02 s and labels
~170 frames/s (a 3,000-frame sequence in ~20 s), the window NLP builds in ~2 s and labels
11–18 frames/s (see docs/decisions.md#per-sequence-timeout)."""


@dataclass
class RunReport:
    """What a run did, and the dataset it left (see :meth:`lines` for the printed summary).

    Attributes
    ----------
    out_dir, manifest : the output folder and its manifest.
    dataset : ``OUT/dataset.h5``, or None when no sequence is labelled under this configuration.
    adapter, data_root : what was read.
    backend, jobs : how (``jobs``: concurrent sequences; for Dask, the cluster's threads).
    selected : sequences the adapter yielded (with failed and skipped ones).
    labelled : names labelled in this run. failed : name → error (this run).
    skipped_done : names already done (same inputs, configuration and version).
    skipped_rule : name → reason (the adapter's selection rule).
    frames, wall_s : frames labelled in this run, and the run's wall time (s).
    dataset_sequences, dataset_frames : what ``dataset`` holds.
    quality : over the dataset's sequences: ``n``, ``median`` and ``p95`` of the per-sequence
        median root residual force (% body weight), ``passed`` (count).
    body_mass_sources : over the dataset's sequences, ``{meta["body_mass"] source: count}``
        (:data:`forcelabel.body_mass.MASS_SOURCES`; ``stature`` and ``default`` are estimates).
    stale : sequences of the manifest done under another configuration or version.
    """

    out_dir: Path
    manifest: Path
    dataset: Path | None
    adapter: str
    data_root: str | None
    backend: str
    jobs: int
    selected: int = 0
    labelled: list[str] = field(default_factory=list)
    failed: dict[str, str] = field(default_factory=dict)
    skipped_done: list[str] = field(default_factory=list)
    skipped_rule: dict[str, str] = field(default_factory=dict)
    frames: int = 0
    wall_s: float = 0.0
    dataset_sequences: int = 0
    dataset_frames: int = 0
    quality: dict = field(default_factory=dict)
    stale: int = 0
    body_mass_sources: dict = field(default_factory=dict)

    @property
    def body_mass_estimated(self) -> int:
        """Sequences of the dataset whose body mass was estimated (stature or default)."""
        from forcelabel.body_mass import ESTIMATED_SOURCES

        return sum(self.body_mass_sources.get(s, 0) for s in ESTIMATED_SOURCES)

    @property
    def frames_per_s(self) -> float:
        return self.frames / self.wall_s if self.wall_s > 0 else 0.0

    def lines(self) -> list[str]:
        """The end-of-run summary, one string per line."""
        skipped = len(self.skipped_done) + len(self.skipped_rule)
        where = f" ({self.data_root})" if self.data_root else ""
        out = [
            f"dataset {self.adapter}{where}: {self.selected} sequences",
            f"  labelled   {len(self.labelled)}, failed {len(self.failed)}, skipped {skipped} "
            f"({len(self.skipped_done)} already done, {len(self.skipped_rule)} by the "
            "adapter's selection rule)",
            f"  frames     {self.frames:,} labelled in {self.wall_s:.1f} s: "
            f"{self.frames_per_s:.1f} frames/s ({self.jobs} jobs, {self.backend})",
        ]
        q = self.quality
        if q.get("n"):
            out.append(
                f"  quality    median root residual force per sequence (% body weight) over "
                f"{q['n']} sequences: median {q['median']:.3g}, p95 {q['p95']:.3g}; passing "
                f"{q['passed']}/{q['n']} ({100 * q['passed'] / q['n']:.0f} %)"
            )
        if set(self.body_mass_sources) - {"unknown"}:  # not for labels without meta.body_mass
            counts = ", ".join(f"{s} {n}" for s, n in sorted(self.body_mass_sources.items()))
            out.append(
                f"  body mass  estimated for {self.body_mass_estimated} of "
                f"{sum(self.body_mass_sources.values())} sequences (from the skeleton's stature "
                f"or the default; by source: {counts})"
            )
        for name, error in self.failed.items():
            first = error.splitlines()[0] if error else ""
            out.append(f"  failed     {name}: {first}")
        for name, reason in list(self.skipped_rule.items())[:10]:
            out.append(f"  skipped    {name}: {reason}")
        if len(self.skipped_rule) > 10:
            out.append(f"  skipped    … {len(self.skipped_rule) - 10} more (see the manifest)")
        if self.stale:
            out.append(
                f"  stale      {self.stale} sequences labelled under another configuration or "
                "forcelabel version are not in the dataset (a run without --only/--limit "
                "relabels them)"
            )
        if self.dataset is not None:
            out.append(
                f"  dataset    {self.dataset} ({self.dataset_sequences} sequences, "
                f"{self.dataset_frames:,} frames)"
            )
        else:
            out.append(f"  dataset    none written (no sequence labelled in {self.out_dir})")
        out.append(f"  manifest   {self.manifest}")
        return out


def _percentile(values: list[float], q: float) -> float:
    import numpy as np

    return float(np.percentile(np.asarray(values, dtype=float), q))


def _body_mass_counts(entries: Iterable[dict]) -> dict[str, int]:
    """``{source: sequences}`` over manifest entries (``"unknown"``: no record)."""
    counts: dict[str, int] = {}
    for e in entries:
        record = e.get("body_mass")
        source = str(record.get("source")) if isinstance(record, dict) else "unknown"
        counts[source] = counts.get(source, 0) + 1
    return counts


def _build_dataset(out_dir: Path, manifest: _Manifest, digest: str, report: RunReport) -> None:
    from forcelabel.label_store import build_index

    index = out_dir / INDEX_NAME
    entries = [
        (name, e)
        for name, e in sorted(manifest.sequences.items())
        if _done_matches(e, digest, out_dir)
    ]
    report.stale = sum(
        1
        for e in manifest.sequences.values()
        if e.get("state") == "done" and not _done_matches(e, digest, out_dir)
    )
    if not entries:
        with contextlib.suppress(FileNotFoundError):
            index.unlink()
        manifest.data["index"] = None
        return
    build_index(out_dir, [out_dir / e["shard"] for _, e in entries], INDEX_NAME)
    manifest.data["index"] = INDEX_NAME
    report.dataset = index
    report.dataset_sequences = len(entries)
    report.dataset_frames = sum(int(e.get("frames", 0)) for _, e in entries)
    medians = [
        float(e["quality"]["root_force_pct_bw_median"])
        for _, e in entries
        if isinstance(e.get("quality"), dict) and "root_force_pct_bw_median" in e["quality"]
    ]
    passed = sum(1 for _, e in entries if (e.get("quality") or {}).get("passed"))
    report.body_mass_sources = _body_mass_counts(e for _, e in entries)
    if medians:
        report.quality = {
            "n": len(medians),
            "median": _percentile(medians, 50),
            "p95": _percentile(medians, 95),
            "passed": passed,
        }


def run_dataset(
    dataset: str | Callable,
    out_dir: str | os.PathLike,
    *,
    data_root: str | os.PathLike | None = None,
    config: Config | None = None,
    jobs: int | None = None,
    backend: str = "loky",
    scheduler: str | None = None,
    split: str | None = None,
    only: Iterable[str] | None = None,
    limit: int | None = None,
    masses: str | os.PathLike | None = None,
    body_masses: str | os.PathLike | None = None,
    timeout_s: float | None = DEFAULT_TIMEOUT_S,
    adapter_options: dict | None = None,
    progress: TextIO | None = None,
    label_fn: Callable | None = None,
) -> RunReport:
    """Label every sequence of a dataset into ``out_dir`` (resumable; see the module docstring).

    Parameters
    ----------
    dataset : ``"omomo"``, ``"trumans"``, ``"sample"``, ``"module:function"``, ``"module"``
        (its ``iter_sequences``) or an ``iter_sequences`` callable.
    out_dir : the output folder (created; on a Dask cluster, a path every worker sees).
    data_root : the dataset's folder (the adapter's first argument; the sample needs none).
    config : the labelling configuration (default ``Config()``).
    jobs : sequences labelled at once (loky: worker processes, default 1; Dask without
        ``scheduler``: LocalCluster workers; with one: not used, every worker thread labels).
    backend : ``"loky"`` or ``"dask"``. scheduler : a Dask scheduler address.
    split, only, limit, masses : passed to the adapter (None: not passed).
    body_masses : a per-subject body mass file, passed to the adapter as ``body_masses``
        (None: not passed; :mod:`pipelines.body_masses`).
    timeout_s : per-sequence limit, s, counted in the worker from the request to the label
        process (a worker's first solver build included); None or ≤ 0: none.
    adapter_options : more keywords for the adapter.
    progress : stream for the progress bar and notes (None: silent).
    label_fn : ``fn(seq, cfg) -> Labels`` instead of
        :func:`~forcelabel.labeling.label_sequence` (tests; importable by name).

    Returns
    -------
    RunReport

    Raises
    ------
    BatchError
        The output folder cannot be created, written or locked, the manifest cannot be read
        or written, the adapter cannot be imported or yields a name twice, or the backend is
        not available. ``DatasetError`` (the adapter's) and ``LabelStoreError`` (the index)
        pass through.
    """
    from forcelabel.progress import Progress

    started = time.perf_counter()
    cfg = Config() if config is None else config
    digest = cfg.digest()
    if label_fn is None:
        from forcelabel.labeling import label_sequence as label_fn
    adapter_name, adapter = resolve_adapter(dataset)
    root = None if data_root is None else str(Path(data_root).resolve())
    if root is None:  # for the record: the folder the adapter reads (the bundled sample)
        root = default_data_root(adapter)
    options = {"split": split, "limit": limit, "masses": masses, **(adapter_options or {})}
    if body_masses is not None:
        options["body_masses"] = body_masses
    if only is not None:
        options["only"] = [only] if isinstance(only, str) else list(only)
    out = Path(out_dir)
    _prepare_out(out)
    bar = None

    def note(text: str) -> None:
        if bar is not None:
            bar.message(text)
        elif progress is not None:
            progress.write(text + "\n")
            progress.flush()

    with _locked(out):
        _remove_leftovers(out)
        manifest = _Manifest(out, adapter_name, root)
        report = RunReport(out, manifest.path, None, adapter_name, root, backend, jobs or 1)
        run = {
            "started": _now(),
            "finished": None,
            "config_digest": digest,
            "forcelabel_version": __version__,
            "options": _json_ready(
                {k: v for k, v in options.items() if v is not None}
                | {"backend": backend, "jobs": jobs, "scheduler": scheduler, "timeout_s": timeout_s}
            ),
        }
        manifest.data["runs"].append(run)
        manifest.data["config_digest"] = digest
        manifest.data["forcelabel_version"] = __version__

        # ---- plan: one pass over the adapter, arrays hashed and dropped ----
        todo: dict[str, int] = {}
        seen: dict[str, str] = {}
        rule: list = []
        items = _open_adapter(adapter, data_root, options, rule)

        def record_rule_skips(upto: int) -> int:
            for name, reason in rule[upto:]:
                name = str(name)
                _drop_shard(out, manifest.sequences.get(name))
                manifest.sequences[name] = {"state": "skipped", "reason": str(reason)}
                manifest.sequences[name]["finished"] = _now()
                report.skipped_rule[name] = str(reason)
            return len(rule)

        consumed = 0
        for item in items:
            consumed = record_rule_skips(consumed)
            report.selected += 1
            if item.name in seen:
                raise BatchError(
                    f"dataset {adapter_name}: sequence name {item.name!r} occurs twice "
                    f"({seen[item.name]} and {item.source}); names must be unique"
                )
            seen[item.name] = item.source
            previous = manifest.sequences.get(item.name)
            if item.error is not None or item.arrays is None:
                _drop_shard(out, previous)
                error = item.error or f"{item.source}: the adapter gave no arrays"
                manifest.sequences[item.name] = {
                    "state": "failed",
                    "reason": "bad_data",
                    "error": error,
                    "source": item.source,
                    "config_digest": digest,
                    "finished": _now(),
                }
                report.failed[item.name] = error
                continue
            if _done_matches(previous, digest, out) and (
                previous.get("input_sha256") == item.input_hash()
            ):
                report.skipped_done.append(item.name)
                continue
            root_pos = item.arrays.get("root_pos")
            todo[item.name] = int(getattr(root_pos, "shape", (0,))[0] or 0)
        record_rule_skips(consumed)
        report.selected += len(report.skipped_rule)
        del items
        manifest.save()

        # ---- label: tasks stream from a second pass, results come back in any order ----
        if todo:
            context = _backend(backend, jobs, scheduler, len(todo), note)
        else:  # nothing to label: no workers to start
            context = contextlib.nullcontext(({}, report.jobs))
        with context as (parallel_kw, n_jobs):
            report.jobs = n_jobs
            note(
                f"{adapter_name}: {report.selected} sequences: {len(todo)} to label "
                f"({sum(todo.values()):,} frames), {len(report.skipped_done)} already done, "
                f"{len(report.failed)} failed to read, {len(report.skipped_rule)} skipped by "
                f"the selection rule; {n_jobs} jobs ({backend}) -> {out}"
            )
            if progress is not None:
                bar = Progress(len(todo), sum(todo.values()), progress)

            def finish(stopped: BaseException | None) -> None:
                if bar is not None:
                    bar.close()
                _close_label_process()
                report.wall_s = time.perf_counter() - started
                _build_dataset(out, manifest, digest, report)
                run["finished"] = _now()
                if stopped is not None:
                    run["stopped"] = f"{type(stopped).__name__}: {stopped}"
                run["counts"] = {
                    "selected": report.selected,
                    "labelled": len(report.labelled),
                    "failed": len(report.failed),
                    "skipped_done": len(report.skipped_done),
                    "skipped_rule": len(report.skipped_rule),
                    "frames": report.frames,
                    "wall_s": report.wall_s,
                }
                manifest.save()

            try:
                _label_all(
                    out, cfg, adapter, data_root, options, todo, timeout_s, label_fn,
                    parallel_kw, manifest, report, bar,
                )  # fmt: skip
            except BaseException as exc:
                # Leave the dataset and the manifest as complete as possible; the first error
                # is the one to report (a full disk fails the index too).
                with contextlib.suppress(Exception):
                    finish(exc)
                if isinstance(exc, Exception) and not isinstance(exc, ForceLabelError):
                    raise BatchError(
                        f"the run stopped: {describe_exception(exc)}; {manifest.path} records "
                        "every sequence finished so far: run the same command again to resume"
                    ) from exc
                raise
            finish(None)
    return report


def _label_all(
    out: Path,
    cfg: Config,
    adapter: Callable,
    data_root,
    options: dict,
    todo: dict[str, int],
    timeout_s: float | None,
    label_fn: Callable,
    parallel_kw: dict,
    manifest: _Manifest,
    report: RunReport,
    bar,
) -> None:
    """Dispatch the ``todo`` sequences and record each result as it comes back."""
    import joblib

    if not todo:
        return
    digest = cfg.digest()
    dispatched: set[str] = set()
    meta: dict[str, dict] = {}

    def tasks() -> Iterator:
        for item in _open_adapter(adapter, data_root, options, None):
            if item.name not in todo or item.name in dispatched or item.arrays is None:
                continue
            dispatched.add(item.name)
            stem = _file_stem(item.name)
            shard = out / SHARDS_DIR / f"{stem}.h5"
            log = out / LOGS_DIR / f"{stem}.log"
            meta[item.name] = {"source": item.source, "shard": f"{SHARDS_DIR}/{stem}.h5"}
            meta[item.name]["log"] = f"{LOGS_DIR}/{stem}.log"
            task = _Task(
                item.name, item.arrays, item.source, dict(item.info), item.input_hash(), cfg,
                str(shard.resolve()), str(log.resolve()), timeout_s, label_fn,
            )  # fmt: skip
            yield joblib.delayed(_label_task)(task)

    parallel = joblib.Parallel(
        return_as="generator_unordered", batch_size=1, pre_dispatch="2*n_jobs", **parallel_kw
    )
    for result in parallel(tasks()):
        name = result["name"]
        info = meta.pop(name, {})
        previous = manifest.sequences.get(name)
        entry = {
            "state": result["state"],
            "input_sha256": result["input_sha256"],
            "config_digest": digest,
            "forcelabel_version": __version__,
            "source": info.get("source"),
            "log": info.get("log"),
            "worker": result.get("worker"),
            "wall_s": result.get("wall_s"),
            "finished": _now(),
        }
        if result["state"] == "done":
            entry.update(
                shard=info["shard"],
                frames=result["frames"],
                quality=_manifest_quality(result["quality"]),
                warnings=result.get("warnings", []),
            )
            if result.get("body_mass") is not None:
                entry["body_mass"] = result["body_mass"]
            report.labelled.append(name)
            report.frames += result["frames"]
        else:
            if previous and previous.get("shard") != info.get("shard"):
                _drop_shard(out, previous)
            _drop_shard(out, {"shard": info.get("shard")})  # stale labels of other inputs
            entry.update(reason=result["reason"], error=result["error"])
            if result.get("traceback"):
                entry["traceback"] = result["traceback"]
            report.failed[name] = result["error"]
        manifest.sequences[name] = entry
        manifest.save()
        if bar is not None:
            bar.update(name, result["state"], todo.get(name, 0))
