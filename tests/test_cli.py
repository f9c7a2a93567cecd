"""The ``forcelabel`` command: exit codes and messages a person sees."""

from __future__ import annotations

import numpy as np
import pytest

from forcelabel.cli import EXIT_BAD_INPUT, main
from pipelines.synthetic import random_smooth_motion, write_npz


def test_check_summarises_a_valid_sequence(tmp_path, capsys):
    path = write_npz(tmp_path / "walk_seq.npz", random_smooth_motion(40))
    assert main(["check", str(path)]) == 0
    out = capsys.readouterr().out
    assert "is a valid seq.npz" in out and "40 at 30 fps" in out and "% body weight" in out


def test_check_refuses_a_bad_sequence_with_exit_2(tmp_path, capsys):
    arrays = random_smooth_motion(40)
    arrays["root_orient"][3, 1] = np.nan
    path = write_npz(tmp_path / "broken_seq.npz", arrays)
    assert main(["check", str(path)]) == EXIT_BAD_INPUT
    err = capsys.readouterr().err
    assert "broken_seq.npz" in err and "'root_orient'" in err and "NaN" in err


def test_mjcf_export_loads_in_mujoco(tmp_path):
    mujoco = pytest.importorskip("mujoco")
    path = write_npz(tmp_path / "seq.npz", random_smooth_motion(10))
    out = tmp_path / "body.xml"
    assert main(["mjcf", str(path), "-o", str(out)]) == 0
    model = mujoco.MjModel.from_xml_path(str(out))
    assert (model.nq, model.nv, model.nsite) == (99, 75, 30)
    assert model.body_mass.sum() == pytest.approx(75.0, rel=1e-12)


def test_ruff_house_rules():
    """No print in the library, no np.empty, imports sorted (pyproject's ruff config)."""
    import shutil
    import subprocess
    import sys
    from pathlib import Path

    ruff = shutil.which("ruff", path=str(Path(sys.executable).parent)) or shutil.which("ruff")
    if ruff is None:
        pytest.skip("ruff is not installed")
    root = Path(__file__).resolve().parent.parent
    result = subprocess.run(
        [ruff, "check", "forcelabel", "pipelines", "tests", "benchmarks"],
        cwd=root,
        capture_output=True,
        text=True,
    )
    assert result.returncode == 0, result.stdout + result.stderr
