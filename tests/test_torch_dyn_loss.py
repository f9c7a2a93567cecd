"""The torch ``L_dyn`` (:class:`forcelabel.torch_dyn.DynamicLoss`) against the NumPy one.

On the labelled standing sequences of :func:`tests.test_data.labelled_cases` (real solves,
arms swinging) and the box held 3 mm under a palm of :mod:`tests.test_dyn_loss`: the residual
equals :func:`forcelabel.dyn_loss.dynamic_residual` to 1e-6 relative (float64), the labels'
own residual is zero in the joint rows and the labels' ``residual_root`` in the root rows, and
the gradients are right (``torch.autograd.gradcheck``).
"""

from __future__ import annotations

import numpy as np
import pytest

torch = pytest.importorskip("torch")

from forcelabel.data import pack_q  # noqa: E402
from forcelabel.dyn_loss import dynamic_residual  # noqa: E402
from forcelabel.layout import TAU_JOINTS, TAU_ROOT  # noqa: E402
from forcelabel.torch_dyn import DynamicLoss, matrix_to_quat  # noqa: E402
from tests.test_data import labelled_cases  # noqa: E402

RELATIVE = 1e-6
"""Of body weight (N, and N·m over 1 m): the issue's float64 agreement."""


@pytest.fixture(scope="module")
def cases():
    return {c.name: c for c in labelled_cases()}


def _inputs(case):
    seq, lab = case.body_seq, case.labels.arrays
    Q = pack_q(seq.pose_body, seq.root_orient, seq.root_pos_m)
    return seq, Q, lab


def _offset(case) -> float:
    """The labeller's ground calibration of ``case``, m."""
    return case.labels.meta["ground_offset_m"]


def _t(x, dtype=torch.float64):
    return torch.as_tensor(np.asarray(x), dtype=dtype).unsqueeze(0)


@pytest.mark.parametrize("name", ["sub1_none_001", "sub2_chair_000"])
def test_the_residual_is_the_numpy_one(cases, name):
    seq, Q, lab = _inputs(cases[name])
    reference = dynamic_residual(seq, Q, lab["tau"], lab["A"])
    offset = cases[name].labels.meta["ground_offset_m"]
    loss = DynamicLoss(seq, len(Q), ground_offset_m=offset)
    # the rest calibration as the labels have it (standing_motion's soles pitched down)
    out = loss(_t(Q), _t(lab["tau"]), _t(lab["A"]), scene_offset_m=_t(lab["scene_offset_m"]))
    W = reference.weight_N
    assert loss.weight_N == pytest.approx(W)
    residual = out.residual[0].numpy()
    np.testing.assert_allclose(residual, reference.residual, atol=RELATIVE * W)
    np.testing.assert_allclose(out.lambda_s[0].numpy(), reference.lambda_s, atol=RELATIVE * W)
    # the labels' ground truth: joints balance, the root keeps what no contact explains
    np.testing.assert_allclose(residual[:, TAU_JOINTS], 0.0, atol=RELATIVE * W)
    np.testing.assert_allclose(residual[:, TAU_ROOT], lab["residual_root"], atol=RELATIVE * W)
    assert float(out.l1) == pytest.approx(reference.l1, rel=1e-6, abs=RELATIVE * W)
    assert float(out.mse_bw) == pytest.approx(reference.mse_bw, rel=1e-6, abs=1e-12)


def test_the_rest_calibration_is_given_as_the_labels_scene_offset():
    """A standing capture with the left sole floating 8 mm (:func:`tests.helpers.
    one_foot_floating`): with the labels' ``scene_offset_m`` the residual of the labels is the
    NumPy one (whose stages calibrate the feet from the motion themselves): the joints balance
    and the root keeps ``residual_root``; without it the left foot's ground is where the
    capture put it, 8 mm below, and its springs, stiffened for the calibrated distance, pull
    beyond ``d0``: the residual takes more than its share of the weight."""
    from forcelabel.labeling import label_sequence
    from forcelabel.sequence import validate_sequence
    from tests.helpers import one_foot_floating

    motion, soles, _ = one_foot_floating(20)
    seq = validate_sequence(motion, "tilted")
    labels = label_sequence(seq)
    lab = labels.arrays
    assert lab["scene_offset_m"][:, soles["left"]].min() > 0.005
    Q = pack_q(seq.pose_body, seq.root_orient, seq.root_pos_m)
    reference = dynamic_residual(seq, Q, lab["tau"], lab["A"])
    W = reference.weight_N
    loss = DynamicLoss(seq, len(Q), ground_offset_m=labels.meta["ground_offset_m"])
    out = loss(_t(Q), _t(lab["tau"]), _t(lab["A"]), scene_offset_m=_t(lab["scene_offset_m"]))
    residual = out.residual[0].numpy()
    np.testing.assert_allclose(residual, reference.residual, atol=RELATIVE * W)
    np.testing.assert_allclose(residual[:, TAU_JOINTS], 0.0, atol=RELATIVE * W)
    np.testing.assert_allclose(residual[:, TAU_ROOT], lab["residual_root"], atol=RELATIVE * W)
    bare = loss(_t(Q), _t(lab["tau"]), _t(lab["A"]))
    assert (bare.lambda_s[0, :, soles["left"], 2].numpy().sum(axis=1) < 0).all()  # pulls
    assert np.abs(bare.residual[0].numpy()[:, TAU_ROOT] - lab["residual_root"]).max() > 0.2 * W


def test_a_batch_of_windows_is_each_window(cases):
    """Two windows of one sequence in one batch, with a mask: each equals its own solve."""
    seq, Q, lab = _inputs(cases["sub2_chair_000"])
    T = 40
    loss = DynamicLoss(seq, T, ground_offset_m=_offset(cases["sub2_chair_000"]))
    starts = [0, 70]
    batch = [torch.as_tensor(np.stack([x[s : s + T] for s in starts])) for x in
             (Q, lab["tau"], lab["A"], lab["scene_offset_m"])]  # fmt: skip
    mask = torch.ones(2, T, dtype=torch.bool)
    mask[1, :10] = False
    out = loss(*batch[:3], mask=mask, scene_offset_m=batch[3])
    l1 = 0.0
    for k, s in enumerate(starts):
        ref = dynamic_residual(seq, Q[s : s + T], lab["tau"][s : s + T], lab["A"][s : s + T],
                               mask=mask[k].numpy())  # fmt: skip
        atol = RELATIVE * ref.weight_N
        np.testing.assert_allclose(out.residual[k].numpy(), ref.residual, atol=atol)
        l1 += ref.l1
    assert float(out.l1) == pytest.approx(l1 / 2, rel=1e-6)


def test_the_hand_forces_of_a_box_under_the_palm(cases):
    """The box of :func:`tests.test_dyn_loss.test_object_forces_enter_through_the_hand_jacobians`
    (its top face 3 mm under the right palm, κ on that point only): the torch residual,
    object filter, signed-distance grid and law included, is the NumPy one."""
    from forcelabel.config import Config
    from forcelabel.labeling import prepare_stages
    from tests.test_dyn_loss import _box_under_palm

    template, Q, tau, A, B = _box_under_palm(cases["sub1_box_000"])
    reference = dynamic_residual(template, Q, tau, A, B)
    hands = prepare_stages(template, Config(), None).hand_offset_m  # the labeller's calibration
    loss = DynamicLoss(template, len(Q), hand_offset_m=hands)
    rest = _t(cases["sub1_box_000"].labels.arrays["scene_offset_m"])  # the same body motion
    out = loss(_t(Q), _t(tau), _t(A), _t(B), _t(template.obj.rot), _t(template.obj.trans_m),
               scene_offset_m=rest)  # fmt: skip
    W = reference.weight_N
    assert np.abs(reference.lambda_o).max() > 10.0  # the palm does push
    np.testing.assert_allclose(out.lambda_o[0].numpy(), reference.lambda_o, atol=RELATIVE * W)
    np.testing.assert_allclose(out.residual[0].numpy(), reference.residual, atol=RELATIVE * W)


def test_a_box_sliding_with_a_known_friction_turns_the_feet_s_friction(cases):
    """A 10 kg box sliding along the floor at 5 cm/s beside a standing person, with the
    floor's friction given (``obj_scene_friction`` 0.3): the push it needs turns the feet's
    static friction in the labeller (:func:`forcelabel.contact_geometry.sliding_push_N`), and
    the torch residual, the object's motion, its floor points and that push included, is the
    NumPy one. Without the friction the residual differs (the push matters here)."""
    from forcelabel.sequence import validate_sequence
    from tests.helpers import box_mesh

    seq, Q, lab = _inputs(cases["sub1_none_001"])
    T, half = len(Q), 0.15
    t = np.arange(T) / seq.fps_hz
    verts, faces = box_mesh(half)
    box = dict(
        obj_verts=verts, obj_faces=faces, obj_rot=np.tile(np.eye(3), (T, 1, 1)),
        obj_trans=np.c_[0.6 + 0.05 * t, np.zeros(T), np.full(T, half)],
        obj_scale=np.ones(T), obj_mass=np.array(10.0),
    )  # fmt: skip
    motion = {
        "fps": np.array(seq.fps_hz), "root_pos": seq.root_pos_m, "root_orient": seq.root_orient,
        "pose_body": seq.pose_body, "rest_offsets": seq.rest_offsets_m,
        "body_mass": np.array(seq.body_mass_kg),
    }  # fmt: skip
    A = lab["A"].copy()
    A[..., 2] = 500.0  # static friction at every scene point (ρ, N/m)
    B = np.zeros((T, 12, 4))
    offset = _offset(cases["sub1_none_001"])
    residuals = {}
    for mu in (0.3, None):
        extra = {} if mu is None else {"obj_scene_friction": np.array(mu)}
        template = validate_sequence(motion | box | extra, "box_sliding")
        reference = dynamic_residual(template, Q, lab["tau"], A, B)
        loss = DynamicLoss(template, T, ground_offset_m=offset)
        out = loss(_t(Q), _t(lab["tau"]), _t(A), _t(B), _t(box["obj_rot"]), _t(box["obj_trans"]),
                   scene_offset_m=_t(lab["scene_offset_m"]))  # fmt: skip
        W = reference.weight_N
        np.testing.assert_allclose(out.residual[0].numpy(), reference.residual, atol=RELATIVE * W)
        residuals[mu] = reference.residual
    assert np.abs(residuals[0.3] - residuals[None]).max() > 1e-3 * W


def test_gradients(cases):
    """``gradcheck`` of the residual's L1 and mean square with respect to Q, τ and A on a
    12-frame window (float64, fast mode: random directions against finite differences)."""
    seq, Q, lab = _inputs(cases["sub1_none_001"])
    T = 12
    loss = DynamicLoss(seq, T, ground_offset_m=_offset(cases["sub1_none_001"]))
    rng = np.random.default_rng(5)
    # away from the labels' own residual, which is 0 in the joint rows: |r| has a kink there
    Q = Q[20 : 20 + T] + rng.normal(0.0, 0.01, (T, 75))
    tau = lab["tau"][20 : 20 + T] + rng.normal(0.0, 5.0, (T, 75))
    A = lab["A"][20 : 20 + T] * rng.uniform(0.5, 1.5, lab["A"][20 : 20 + T].shape) + 1.0
    inputs = [_t(x).requires_grad_() for x in (Q, tau, A)]

    def losses(Q, tau, A):
        out = loss(Q, tau, A)
        return out.l1 / loss.weight_N, out.mse_bw

    assert torch.autograd.gradcheck(losses, inputs, fast_mode=True, atol=1e-6, rtol=1e-4)


def test_float32_agrees(cases):
    seq, Q, lab = _inputs(cases["sub1_none_001"])
    offset = cases["sub1_none_001"].labels.meta["ground_offset_m"]
    loss = DynamicLoss(seq, len(Q), ground_offset_m=offset)
    ref = loss(_t(Q), _t(lab["tau"]), _t(lab["A"])).residual
    single = loss.to(torch.float32)(*(_t(x, torch.float32) for x in (Q, lab["tau"], lab["A"])))
    assert single.residual.dtype == torch.float32
    np.testing.assert_allclose(single.residual.double().numpy(), ref.numpy(),
                               atol=1e-4 * loss.weight_N)  # fmt: skip


def test_matrix_to_quat_round_trips():
    from scipy.spatial.transform import Rotation

    R = Rotation.random(200, random_state=3)
    special = Rotation.from_rotvec([[np.pi, 0, 0], [0, np.pi, 0], [0, 0, 0], [0, 0, np.pi - 1e-9]])
    R = Rotation.concatenate([R, special])
    q = matrix_to_quat(torch.as_tensor(R.as_matrix())).numpy()
    want = R.as_quat()
    want *= np.where(want[:, 3:] < 0, -1.0, 1.0)
    sign = np.sign(np.sum(q * want, axis=1, keepdims=True))  # w = 0: either sign
    np.testing.assert_allclose(q * sign, want, atol=1e-9)


def test_a_sliding_box_floating_over_the_floor_uses_the_labellers_object_calibration(cases):
    """The sliding box of :func:`test_a_box_sliding_with_a_known_friction_turns_the_feet_s_friction`
    registered 6 mm over the floor: the labeller moves the box's floor out to it
    (``object_offset_m``, :func:`forcelabel.contact_geometry.object_rest_gap_m`), so it still
    slides there and its push turns the feet's friction. Given that calibration the torch
    residual is the NumPy one; without it, the box hovers and the residual differs."""
    from forcelabel.config import Config
    from forcelabel.labeling import prepare_stages
    from forcelabel.sequence import validate_sequence
    from tests.helpers import box_mesh

    seq, Q, lab = _inputs(cases["sub1_none_001"])
    T, half, lift = len(Q), 0.15, 0.006
    t = np.arange(T) / seq.fps_hz
    verts, faces = box_mesh(half)
    arrays = dict(
        obj_verts=verts, obj_faces=faces, obj_rot=np.tile(np.eye(3), (T, 1, 1)),
        obj_trans=np.c_[0.6 + 0.05 * t, np.zeros(T), np.full(T, half + lift)],
        obj_scale=np.ones(T), obj_mass=np.array(10.0), obj_scene_friction=np.array(0.3),
        fps=np.array(seq.fps_hz), root_pos=seq.root_pos_m, root_orient=seq.root_orient,
        pose_body=seq.pose_body, rest_offsets=seq.rest_offsets_m,
        body_mass=np.array(seq.body_mass_kg),
    )  # fmt: skip
    template = validate_sequence(arrays, "box_sliding_floating")
    offset = prepare_stages(template, Config(), None).object_offset_m
    assert offset == pytest.approx(lift, abs=2e-4)
    A = lab["A"].copy()
    A[..., 2] = 500.0  # static friction at every scene point (ρ, N/m)
    B = np.zeros((T, 12, 4))
    reference = dynamic_residual(template, Q, lab["tau"], A, B)
    W = reference.weight_N
    rest = _t(lab["scene_offset_m"])
    inputs = (_t(Q), _t(lab["tau"]), _t(A), _t(B), _t(arrays["obj_rot"]), _t(arrays["obj_trans"]))
    residuals = {}
    for given in (offset, 0.0):
        loss = DynamicLoss(template, T, ground_offset_m=_offset(cases["sub1_none_001"]),
                           object_offset_m=given)  # fmt: skip
        residuals[given] = loss(*inputs, scene_offset_m=rest).residual[0].numpy()
    np.testing.assert_allclose(residuals[offset], reference.residual, atol=RELATIVE * W)
    assert np.abs(residuals[0.0] - reference.residual).max() > 1e-3 * W
