"""``forcelabel label --backend dask``: the same run on a real ``distributed`` cluster.

A scheduler and two single-threaded worker processes on this machine stand in for a cluster;
the result must equal the local (loky) run's exactly. Skipped when ``distributed`` is not
installed (the ``dask`` extra; the ``dev`` extra includes it).
"""

from __future__ import annotations

import pytest

pytest.importorskip("distributed")

from distributed import LocalCluster  # noqa: E402

from forcelabel.batch import read_manifest, run_dataset  # noqa: E402
from forcelabel.config import Config  # noqa: E402
from tests.test_batch import (  # noqa: E402
    FAST_CONFIG,
    assert_same_dataset,
    fake_label,
    fake_sequences,
)


@pytest.mark.slow
def test_dask_cluster_run_equals_local_run(tmp_path):
    cfg = Config.from_dict(FAST_CONFIG)
    options = {"n": 3, "extra": ["seq_bad"], "bad": ["seq_bad"]}
    local = run_dataset(
        fake_sequences, tmp_path / "loky", config=cfg, jobs=2, adapter_options=options
    )
    assert sorted(local.labelled) == ["seq_00", "seq_01", "seq_02"]
    with LocalCluster(
        n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None
    ) as cluster:
        remote = run_dataset(
            fake_sequences,
            tmp_path / "dask",
            config=cfg,
            backend="dask",
            scheduler=cluster.scheduler_address,
            adapter_options=options,
        )
    assert remote.backend == "dask" and remote.jobs == 2
    assert sorted(remote.labelled) == sorted(local.labelled)
    assert remote.failed.keys() == {"seq_bad"}
    workers = {
        e["worker"] for e in read_manifest(tmp_path / "dask")["sequences"].values() if "worker" in e
    }
    assert len(workers) >= 1
    assert_same_dataset(local.dataset, remote.dataset)


@pytest.mark.slow
def test_dask_without_scheduler_starts_a_local_cluster(tmp_path):
    report = run_dataset(
        fake_sequences,
        tmp_path / "out",
        backend="dask",
        jobs=2,
        label_fn=fake_label,
        adapter_options={"n": 3},
    )
    assert sorted(report.labelled) == ["seq_00", "seq_01", "seq_02"]
    assert report.jobs == 2 and report.dataset is not None
