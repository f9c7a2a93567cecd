"""The pair figures of :mod:`pipelines.seat_identifiability` on captures and truths whose
distances are known by construction."""

import numpy as np
import pytest

from pipelines.seat_identifiability import capture_distance, truth_distance
from pipelines.validate import NUM_BODY_JOINTS, TRIM_FRAMES

T = 20
RNG = np.random.default_rng(3)


def _seq():
    return {"root_pos": RNG.normal(size=(T, 3)), "pose_body": 0.3 * RNG.normal(size=(T, 69))}


def test_capture_distance_of_a_shifted_root_and_one_turned_joint():
    a = _seq()
    b = {k: v.copy() for k, v in a.items()}
    b["root_pos"][:, 0] += 0.002  # 2 mm
    # joint 3 turned by a further 0.01 rad about z, in its parent's frame
    from scipy.spatial.transform import Rotation

    turned = Rotation.from_rotvec([0, 0, 0.01]) * Rotation.from_rotvec(a["pose_body"][:, 9:12])
    b["pose_body"][:, 9:12] = turned.as_rotvec()
    d = capture_distance(a, b)
    assert d["root_mm"] == pytest.approx(2.0, rel=1e-9)
    assert d["worst_joint_rad"] == pytest.approx(0.01, rel=1e-6)
    assert d["joint_rad"] == pytest.approx(0.01 / np.sqrt(23), rel=1e-6)


def _truth(seat_force, tau):
    return {"body_mass": 70.0, "gravity": np.array([0, 0, -9.81]), "seat_force": seat_force,
            "joint_torque": tau}  # fmt: skip


@pytest.mark.parametrize(("scale", "reachable"), [(1.5, True), (3.0, False)])
def test_truth_distance_bounds_any_one_labelling(scale, reachable):
    weight = 70.0 * 9.81
    seat = RNG.normal(size=(T, 3)) * 100
    tau = RNG.normal(size=(T, 3 * NUM_BODY_JOINTS)) * 10
    shift = np.array([0.0, 0.06, 0.08]) * weight  # 10 % BW
    d = truth_distance(_truth(seat, tau), _truth(seat + shift, scale * tau), 0.3)
    assert d["seat_pct_bw"] == pytest.approx(10.0, rel=1e-9)
    assert d["split_bound_pct_bw"] == pytest.approx(5.0, rel=1e-9)
    norms = np.linalg.norm(tau[TRIM_FRAMES:-TRIM_FRAMES].reshape(-1, NUM_BODY_JOINTS, 3), axis=-1)
    rms = np.sqrt(np.mean(norms**2))
    assert d["tau_Nm"] == pytest.approx((scale - 1) * rms, rel=1e-9)
    # reachable iff 0.3 (1 + scale) ≥ scale − 1: true at 1.5 (0.75 ≥ 0.5), false at 3 (1.2 < 2)
    assert d["tau_reachable"] is reachable
