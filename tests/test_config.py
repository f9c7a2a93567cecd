"""The run configuration: TOML loading, unknown keys refused, stable digest."""

from __future__ import annotations

import dataclasses
import json
import pickle
import subprocess
import sys

import pytest

from forcelabel.config import DEFAULT_IPOPT, Config, ContactLawConfig, Options, SolverConfig
from forcelabel.kinematics import FilterConfig

DEFAULT_DIGEST = "2d3e22695bfb4c72fa75f1ddf084afcb8869128eb945911fce452229016c32e5"
"""``Config().digest()``: unchanged by issue #11 (option tables merging, frozen tables),
changed by issue #8's ``hand_calibration_m``, ``w_hand_force`` 3, ``touch_tolerance_m``, the
rest, pitch, sink and object calibrations and the force-first joint-torque weight (defaults
that change labels)."""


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
    # [solver.ipopt] names only what it changes: every other default option stays.
    assert cfg.solver.w_root_force == 10.0 and cfg.solver.ipopt == {**DEFAULT_IPOPT, "max_iter": 50}
    assert cfg.solver.ipopt["mu_init"] == 1e-8 and cfg.solver.ipopt["mumps_pivot_order"] == 5
    assert cfg.solver.smooth_coefficients == ("kappa", "mu")
    assert Config.from_dict(cfg.to_dict()) == cfg
    assert cfg.digest() == Config.from_dict(cfg.to_dict()).digest() != Config().digest()


def test_the_default_digest_is_the_one_every_labelled_dataset_carries():
    """A changed default digest makes every labelled dataset relabel on resume."""
    assert Config().digest() == DEFAULT_DIGEST
    assert Config.from_dict({}).digest() == Config.from_dict(Config().to_dict()).digest()


def test_every_option_table_merges_over_its_defaults(tmp_path):
    path = tmp_path / "cfg.toml"
    path.write_text(
        "[solver.ipopt]\nmax_iter = 50\nmu_init = 1e-6\n"
        "[solver.retry_ipopt]\nmax_iter = 400\n"
        "[solver.qp_options]\nprimal_tol = 1e-9\nnested = {a = [1, 2]}\n"
    )
    s = Config.from_toml(path).solver
    assert list(s.ipopt) == list(DEFAULT_IPOPT)  # the defaults' order, their values replaced
    assert s.ipopt == {**DEFAULT_IPOPT, "max_iter": 50, "mu_init": 1e-6}
    assert s.retry_ipopt == {"mu_init": 1e-4, "max_iter": 400}
    assert s.retry_options == {**DEFAULT_IPOPT, "max_iter": 400, "mu_init": 1e-4}
    assert s.qp_options == {"primal_tol": 1e-9, "nested": {"a": [1, 2]}}
    # Python callers merge the same way, and a full table (to_dict's) merges to itself.
    assert SolverConfig(ipopt={"max_iter": 50}).ipopt["warm_start_init_point"] == "yes"
    assert SolverConfig(ipopt=SolverConfig().to_dict()["ipopt"]).ipopt == DEFAULT_IPOPT
    # to_dict gives plain dicts and lists back (JSON-ready).
    plain = Config.from_toml(path).to_dict()["solver"]
    assert type(plain["ipopt"]) is dict and type(plain["qp_options"]["nested"]) is dict
    assert plain["qp_options"]["nested"]["a"] == [1, 2]
    assert json.loads(json.dumps(plain))["retry_ipopt"] == {"mu_init": 1e-4, "max_iter": 400}


def test_retry_options_equal_to_ipopt_turn_the_retry_off():
    assert SolverConfig().retry_options["mu_init"] == 1e-4
    assert SolverConfig(retry_ipopt={"mu_init": 1e-8}).retry_options is None
    assert SolverConfig(retry_ipopt={}).retry_options is not None  # {} keeps the default retry


def test_configurations_are_immutable_and_hashable_by_value():
    cfg = Config()
    with pytest.raises(TypeError):
        cfg.solver.ipopt["max_iter"] = 1  # a read-only mapping
    with pytest.raises(AttributeError):
        cfg.solver.ipopt.update  # noqa: B018  (no mutators)
    with pytest.raises(dataclasses.FrozenInstanceError):
        cfg.solver.w_prior = 1.0
    with pytest.raises(AttributeError):
        cfg.solver.ipopt._items = {}
    same = Config.from_dict(json.loads(json.dumps(cfg.to_dict())))
    assert same == cfg and hash(same) == hash(cfg) and same is not cfg
    assert {cfg: 1}[same] == 1
    other = Config.from_dict({"solver": {"ipopt": {"max_iter": 201}}})
    assert other != cfg and {cfg: 1}.get(other) is None
    assert pickle.loads(pickle.dumps(other)) == other  # workers receive it whole
    assert hash(pickle.loads(pickle.dumps(other))) == hash(other)
    assert Options({"b": 1, "a": (1, 2)}) == {"a": [1, 2], "b": 1}  # arrays: tuples or lists
    assert Options({"b": 1, "a": 2}) == {"a": 2, "b": 1} == Options({"a": 2, "b": 1})
    assert hash(Options({"b": 1, "a": 2})) == hash(Options({"a": 2, "b": 1}))


def test_the_qp_solver_cache_is_keyed_on_the_options_themselves():
    from forcelabel.solve import force_stage

    first = force_stage._qp_solver(8, 2, "daqp", Options({}))
    before = force_stage._qp_solver.cache_info()
    again = force_stage._qp_solver(8, 2, "daqp", SolverConfig().qp_options)
    assert again is first and force_stage._qp_solver.cache_info().hits == before.hits + 1


def test_every_config_class_lives_in_config_and_imports_no_circle():
    """config imports neither the contact law nor the kinematics (nor Pinocchio): the section
    classes are its own, re-exported where most code imports them from."""
    code = (
        "import sys, forcelabel.config as c; "
        "mods = sorted(m for m in sys.modules if m.startswith('forcelabel.')); "
        "assert mods == ['forcelabel.config', 'forcelabel.errors', 'forcelabel.filter_window', "
        "'forcelabel.layout'], "
        "mods; assert 'pinocchio' not in sys.modules; "
        "import forcelabel.contact_law as law, forcelabel.kinematics as kin; "
        "assert law.ContactLawConfig is c.ContactLawConfig and law.COEFFICIENTS is c.COEFFICIENTS; "
        "assert kin.FilterConfig is c.FilterConfig"
    )
    subprocess.run([sys.executable, "-c", code], check=True)
    for section in (FilterConfig, ContactLawConfig, SolverConfig):
        assert section.__module__ == "forcelabel.config"
        assert section.from_dict(section().to_dict()) == section()
    with pytest.raises(ValueError, match=r"\[filter\]: unknown key"):
        FilterConfig.from_dict({"window": 11})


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
        ("[solver]\nipopt = 3\n", r"\[solver\]: ipopt must be a table"),
        ("[solver.ipopt]\nprint_level = 1979-05-27\n", r"\[solver.ipopt.print_level\]"),
        ("[solver.qp_options]\nx = {y = 1979-05-27}\n", r"\[solver.qp_options.x.y\]"),
        ("[solver]\nw_root_force = [1.0]\n", r"\[solver\]: w_root_force must be a number"),
        ("[contact_law]\nd0_m = {a = 1}\n", "d0_m"),
        ("[solver]\ntouch_tolerance_m = 0.005\n", "must be below .contact_law. d0_m"),
        ("[solver]\ntouch_tolerance_m = -0.001\n", "touch_tolerance_m must be >= 0"),
    ],
)
def test_bad_config_is_a_clear_error(tmp_path, text, word):
    path = tmp_path / "bad.toml"
    path.write_text(text)
    with pytest.raises(ValueError, match=word) as err:
        Config.from_toml(path)
    assert "bad.toml" in str(err.value)


def test_the_force_first_solve_refuses_an_nlp_only_prior_target():
    with pytest.raises(ValueError, match="prior_target"):
        SolverConfig(prior_target=(1.0, 0.0, 0.0, 0.0))
    assert SolverConfig(method="nlp", prior_target=(1.0, 0.0, 0.0, 0.0)).prior_target[0] == 1.0
