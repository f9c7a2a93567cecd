"""The run configuration: TOML loading, unknown keys refused, stable digest."""

from __future__ import annotations

import pytest

from forcelabel.config import Config
from forcelabel.kinematics import FilterConfig


def test_toml_round_trip_and_defaults(tmp_path):
    path = tmp_path / "cfg.toml"
    path.write_text(
        '[filter]\nwindow_frames = 9\n[contact_law]\nmodel = "physpt"\n'
        "[solver]\nw_root_force = 10.0\nsmooth_coefficients = [\"kappa\", \"mu\"]\n"
        "[solver.ipopt]\nmax_iter = 50\n"
    )
    cfg = Config.from_toml(path)
    assert cfg.filter.window_frames == 9 and cfg.filter.poly_order == FilterConfig().poly_order
    assert cfg.contact_law.model == "physpt"
    assert cfg.solver.w_root_force == 10.0 and cfg.solver.ipopt == {"max_iter": 50}
    assert cfg.solver.smooth_coefficients == ("kappa", "mu")
    assert Config.from_dict(cfg.to_dict()) == cfg
    assert cfg.digest() == Config.from_dict(cfg.to_dict()).digest() != Config().digest()


@pytest.mark.parametrize(
    "text, word",
    [
        ("[filtre]\nwindow_frames = 9\n", "unknown section"),
        ("[solver]\nw_root = 1.0\n", "unknown key"),
        ("[filter]\nwindow_frames = 8\n", "odd"),
        ("[contact_law\n", "not valid TOML"),
        ('[solver]\nsmooth_coefficients = ["kapa"]\n', "smooth_coefficients"),
        ("[solver]\nfirst_start = 0.0\n", "first_start"),
        ('[contact_law]\nscene_friction_source = "foot"\n', "scene_friction_source"),
    ],
)
def test_bad_config_is_a_clear_error(tmp_path, text, word):
    path = tmp_path / "bad.toml"
    path.write_text(text)
    with pytest.raises(ValueError, match=word) as err:
        Config.from_toml(path)
    assert "bad.toml" in str(err.value)


def test_the_force_first_solve_refuses_an_nlp_only_prior_target():
    from forcelabel.config import SolverConfig

    with pytest.raises(ValueError, match="prior_target"):
        SolverConfig(prior_target=(1.0, 0.0, 0.0, 0.0))
    assert SolverConfig(method="nlp", prior_target=(1.0, 0.0, 0.0, 0.0)).prior_target[0] == 1.0
