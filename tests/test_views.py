"""Seeing the labels (#7): ``plot``, ``render`` and ``report``, headless.

Fixtures: one real labelled standing sequence (the first solve builds a solver, ~1 s, shared
by the module), a labels ``.npz`` of it, a store of two sequences (that one and a box
sequence whose object arrays are synthetic but geometrically consistent), a fake
``manifest.json``, and labels with forces we set (zero scene forces, …) to check what the
images show, pixel by pixel.
"""

from __future__ import annotations

import argparse
import doctest
import json
import re
import shutil
import subprocess

import numpy as np
import pytest

from forcelabel import plots
from forcelabel.label_store import LabelStoreError, build_index, write_shard
from forcelabel.labeling import Labels, label_sequence
from forcelabel.plots import ViewError, force_summary, load_labels
from forcelabel.render import (
    MIN_FORCE_N,
    MIN_TORQUE_NM,
    RGB,
    busiest_frame,
    forward_kinematics,
    glb_scene,
    load_render_data,
    render,
    render_png,
)
from forcelabel.sequence import validate_sequence
from forcelabel.skeleton import JOINT_NAMES
from forcelabel.views_cli import add_view_commands
from pipelines.synthetic import standing_motion, write_npz
from tests.helpers import box_mesh, yaw_rotations

T = 40
BOX_HALF_M = 0.15
SCENE_FORCE_POINTS = (0, 3, 9)  # scene points given a force in the controlled labels
HAND_FORCE_POINTS = (0, 6)  # hand points given a force
TORQUE_JOINTS = (4, 16, 17, 20)  # joints (1..23) given a torque
PIXELS_PRESENT = 30
"""An arrow colour counts as drawn with at least this many pixels of it (arrows are ≥ 2.5 px
wide and several cm long: hundreds of pixels)."""


# ---- fixtures ------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def labelled():
    """A real labelled sequence: the nominal body standing, arms swinging, 40 frames."""
    arrays = standing_motion(T, arm_amplitude_rad=0.3)
    seq = validate_sequence(arrays, "stand")
    return arrays, seq, label_sequence(seq)


def _box_sequence(labelled):
    """The standing body with a box lifted in front of it; labels whose object arrays are
    synthetic: hand forces, the box's 8 corners as its scene-contact candidates."""
    arrays, _, labels = labelled
    arrays = dict(arrays)
    verts, faces = box_mesh(BOX_HALF_M)
    yaw = np.linspace(0.0, 0.5, T)
    rot = yaw_rotations(yaw)
    trans = np.c_[np.full(T, 0.45), np.zeros(T), np.linspace(0.15, 0.4, T)]
    arrays.update(
        obj_verts=verts, obj_faces=faces, obj_rot=rot, obj_trans=trans, obj_mass=np.array(2.5)
    )
    seq = validate_sequence(arrays, "box_lift")
    corners = np.einsum("tij,vj->tvi", rot, verts) + trans[:, None]
    rng = np.random.default_rng(0)
    a = dict(labels.arrays)
    lam_o = np.zeros_like(a["lambda_o"])
    lam_o[:, 0] = (0.0, -30.0, 12.0)  # left palm
    lam_o[:, 6] = (0.0, 30.0, 12.0)  # right palm
    a.update(
        lambda_o=lam_o,
        B=rng.uniform(1.0, 1e4, size=a["B"].shape),
        obj_scene_force=np.zeros((T, 3)),
        A_obj=rng.uniform(size=(T, 8, 4)),
        lambda_obj_s=np.zeros((T, 8, 3)),
        points_obj_s=corners,
        names_obj_s=np.array([f"object{i}" for i in range(8)]),
        residual_obj=rng.normal(scale=0.01, size=(T, 6)),
    )
    meta = dict(labels.meta, object={"mass_kg": 2.5}, seq_name="box_lift")
    return seq, Labels(a, labels.quality, meta), corners


@pytest.fixture(scope="module")
def files(labelled, tmp_path_factory):
    """labels.npz, seq.npz, and a dataset folder (store of 2 sequences + manifest)."""
    arrays, seq, labels = labelled
    root = tmp_path_factory.mktemp("views")
    labels.save(root / "labels.npz")
    write_npz(root / "seq.npz", arrays)
    box_seq, box_labels, corners = _box_sequence(labelled)
    out = root / "dataset"
    (out / "shards").mkdir(parents=True)
    shards = [
        write_shard(
            out / "shards" / "stand_a.h5",
            [("stand_a", labels, seq, {"subject": "s01", "object": None})],
        ),
        write_shard(
            out / "shards" / "box_b.h5",
            [("box_b", box_labels, box_seq, {"subject": "s02", "object": "box"})],
        ),
    ]
    build_index(out, shards)
    manifest = {
        "format": "forcelabel.batch_manifest",
        "format_version": 1,
        "dataset": "test",
        "sequences": {
            "stand_a": {"state": "done", "frames": T, "quality": labels.quality},
            "box_b": {"state": "done", "frames": T, "quality": box_labels.quality},
            "broken_c": {
                "state": "failed",
                "reason": "bad_data",
                "error": "seq.npz: key 'fps': not positive <b>",
                "traceback": "Traceback (most recent call last):\n  ...\nSequenceError",
            },
            "aug_d": {"state": "skipped", "reason": "augmented copy"},
        },
    }
    (out / "manifest.json").write_text(json.dumps(manifest))
    return {"root": root, "npz": root / "labels.npz", "seq": root / "seq.npz", "dir": out}


def _controlled(labelled, path, *, scene: bool, hands: bool, torques: bool):
    """Labels .npz with the real layout but forces we set: ``scene`` puts 200 N (up) on
    :data:`SCENE_FORCE_POINTS`, ``hands`` 80 N on :data:`HAND_FORCE_POINTS`, ``torques`` 40
    N·m on :data:`TORQUE_JOINTS`; everything else exactly zero."""
    _, _, labels = labelled
    a = {k: np.array(v) for k, v in labels.arrays.items()}
    a["lambda_s"] = np.zeros_like(a["lambda_s"])
    a["lambda_o"] = np.zeros_like(a["lambda_o"])
    a["tau"] = np.zeros_like(a["tau"])
    if scene:
        a["lambda_s"][:, list(SCENE_FORCE_POINTS), 2] = 200.0
    if hands:
        a["lambda_o"][:, list(HAND_FORCE_POINTS)] = (60.0, 0.0, 53.0)
        # the controlled hand points sit at the hands, not at the origin
        a["points_o"] = np.repeat(a["H"][:, None, :3], a["points_o"].shape[1], axis=1)
    if torques:
        for j in TORQUE_JOINTS:
            a["tau"][:, 3 * (j - 1) : 3 * j] = (0.0, 40.0, 0.0)
    Labels(a, labels.quality, labels.meta).save(path)
    return path


def _pixels(png) -> dict[str, int]:
    """Pixel counts of the render's colours (RGB classes wide enough for anti-aliasing, narrow
    enough that no blend of the others falls in)."""
    import matplotlib.image

    img = (matplotlib.image.imread(png)[..., :3] * 255).astype(int)
    r, g, b = img[..., 0], img[..., 1], img[..., 2]
    return {
        "red": int(((r > 190) & (g < 70) & (b < 70)).sum()),
        "yellow": int(((r > 220) & (g > 190) & (b < 60)).sum()),
        "orange": int(((r > 220) & (g > 110) & (g < 165) & (b < 40)).sum()),
        "non_background": int((img.min(axis=2) < 245).sum()),
        "total": int(r.size),
    }


def _parser():
    parser = argparse.ArgumentParser(prog="forcelabel")
    add_view_commands(parser.add_subparsers(dest="command", required=True))
    return parser


def _run(*argv) -> int:
    args = _parser().parse_args([str(a) for a in argv])
    return args.func(args)


# ---- plot ----------------------------------------------------------------------------------


def test_doctests():
    assert doctest.testmod(plots).failed == 0


def test_balance_is_m_times_com_acceleration_minus_g(labelled):
    """The documented identity: tau's root force row + Σ contact forces = m (a_com − g)."""
    from forcelabel.body import build_body
    from forcelabel.dynamics import body_dynamics
    from forcelabel.kinematics import body_trajectory

    _, seq, labels = labelled
    body = build_body(seq)
    dyn = body_dynamics(body, body_trajectory(seq, body.model))
    s = force_summary(plots.SequenceLabels("stand", labels.arrays, labels.meta))
    want = body.total_mass_kg * (dyn.acom_W - seq.gravity_mps2)
    # both sides are sums of O(700 N) terms: 1e-9 of the weight leaves ~20 bits of margin
    np.testing.assert_allclose(s["m_acom_minus_g_N"], want, rtol=0, atol=1e-9 * s["weight_N"])
    assert s["weight_N"] == pytest.approx(body.total_mass_kg * 9.81)
    np.testing.assert_allclose(
        s["root_force_pct_bw"],
        100 * np.linalg.norm(labels.arrays["tau"][:, 72:75], axis=1) / s["weight_N"],
    )


def test_point_groups_split_the_default_points(labelled):
    _, _, labels = labelled
    groups = plots.scene_point_groups(labels.arrays["names_s"])
    assert [len(groups[k]) for k in ("left foot", "right foot")] == [5, 5]
    names = labels.arrays["names_s"]
    assert all("left" in names[i] for i in groups["left foot"])
    assert not any(f in names[i] for i in groups["other scene points"] for f in ("heel", "toe"))
    hands = plots.hand_groups(labels.arrays["names_o"])
    assert [len(hands[k]) for k in ("left hand", "right hand")] == [6, 6]
    s = force_summary(plots.SequenceLabels("stand", labels.arrays, labels.meta))
    total = sum(s["scene_groups"].values())
    np.testing.assert_allclose(total, s["ground_N"], atol=1e-9)


def test_plot_npz_and_store(files, tmp_path):
    import matplotlib.image

    assert _run("plot", files["npz"], "-o", tmp_path / "a.png") == 0
    assert (
        _run("plot", files["dir"] / "dataset.h5", "--seq", "box_b", "-o", tmp_path / "b.png") == 0
    )
    assert _run("plot", files["dir"] / "dataset.h5", "-o", tmp_path / "c.png") == 0  # the first
    for name in ("a", "b", "c"):
        img = matplotlib.image.imread(tmp_path / f"{name}.png")
        assert img.shape[:2] == (1700, 1400)
        assert (img[..., :3].min(axis=2) < 0.9).mean() > 0.05  # drawn on, not blank


def test_load_labels_errors(files, tmp_path):
    with pytest.raises(ViewError, match="no such file"):
        load_labels(tmp_path / "missing.npz")
    np.savez(tmp_path / "bad.npz", lambda_s=np.zeros((3, 2, 3)))
    with pytest.raises(ViewError, match="'tau'"):
        load_labels(tmp_path / "bad.npz")
    with pytest.raises(LabelStoreError, match="no sequence 'nope'"):
        load_labels(files["dir"] / "dataset.h5", "nope")
    lab = load_labels(files["dir"] / "dataset.h5", "box_b")
    assert lab.has_object and lab.object_mass_kg == 2.5 and lab.info["object"] == "box"
    assert lab.body_mass_kg == pytest.approx(75.0)


# ---- render: kinematics and inputs ---------------------------------------------------------


def test_forward_kinematics_equals_pinocchio():
    import pinocchio as pin

    from forcelabel.body import build_body, pin_joint_id
    from forcelabel.kinematics import body_configurations
    from tests.helpers import make_sequence

    seq = make_sequence(5, seed=3)
    p, R = forward_kinematics(seq.root_pos_m, seq.root_orient, seq.pose_body, seq.rest_offsets_m)
    model = build_body(seq).model
    q = body_configurations(seq)
    for t in range(seq.num_frames):
        data = model.createData()
        pin.forwardKinematics(model, data, q[t])
        for j in range(24):
            placement = data.oMi[pin_joint_id(j)]
            # 1e-12 m: a chain of 8 rotations of O(1) m offsets, float64 rounding
            np.testing.assert_allclose(p[t, j], placement.translation, atol=1e-12)
            np.testing.assert_allclose(R[t, j], placement.rotation, atol=1e-12)


def test_render_inputs(files):
    with pytest.raises(ViewError, match="--seq-npz"):
        load_render_data(files["npz"])
    data = load_render_data(files["npz"], seq_npz=files["seq"])
    labels = load_labels(files["npz"])
    # the labels' H (hand joints from the solver's smoothed trajectory) vs our kinematics
    np.testing.assert_allclose(data.joints_W[:, 22], labels.arrays["H"][:, :3], atol=1e-3)
    store = load_render_data(files["dir"] / "dataset.h5", "stand_a")
    np.testing.assert_allclose(store.joints_W, data.joints_W, atol=1e-12)
    assert store.obj is None and store.ground_z_m == 0.0


def test_store_object_is_the_hull_of_its_candidates(files, labelled):
    data = load_render_data(files["dir"] / "dataset.h5", "box_b")
    _, _, corners = _box_sequence(labelled)
    assert data.obj.kind == "hull" and len(data.obj.verts_O) == 8
    for t in (0, T // 2, T - 1):
        got = np.sort(data.obj.verts_W(t).round(9), axis=0)
        np.testing.assert_allclose(got, np.sort(corners[t].round(9), axis=0), atol=1e-9)
    mesh = load_render_data(files["dir"] / "dataset.h5", "box_b", object_mesh=None)
    assert mesh.obj.kind == "hull"


# ---- render: what the images show ----------------------------------------------------------


@pytest.mark.parametrize(
    "scene, hands, torques",
    [(False, True, True), (True, False, False), (False, False, False)],
    ids=["hands+torques", "scene-only", "no-forces"],
)
def test_png_shows_the_forces_it_should(labelled, files, tmp_path, scene, hands, torques):
    npz = _controlled(labelled, tmp_path / "c.npz", scene=scene, hands=hands, torques=torques)
    data = load_render_data(npz, seq_npz=files["seq"])
    for legend in (False, True):  # the legend lists only the kinds drawn
        px = _pixels(render_png(data, tmp_path / f"view_{legend}.png", T // 2, legend=legend))
        assert px["non_background"] > 0.02 * px["total"]  # skeleton, ground, axes
        assert (px["red"] >= PIXELS_PRESENT) == hands, px
        assert (px["yellow"] >= PIXELS_PRESENT) == scene, px
        assert (px["orange"] >= PIXELS_PRESENT) == torques, px
        if not hands:
            assert px["red"] == 0, px
        if not scene:
            assert px["yellow"] == 0, px


def test_png_default_frame_is_the_busiest(labelled, files, tmp_path):
    npz = _controlled(labelled, tmp_path / "c.npz", scene=True, hands=False, torques=False)
    with np.load(npz) as z:
        a = {k: z[k] for k in z.files}
    a["lambda_s"][7, 0, 2] = 900.0
    np.savez(npz, **a)
    data = load_render_data(npz, seq_npz=files["seq"])
    assert busiest_frame(data) == 7


def test_glb_has_one_node_per_drawn_thing(labelled, files, tmp_path):
    import trimesh

    npz = _controlled(labelled, tmp_path / "c.npz", scene=False, hands=True, torques=True)
    data = load_render_data(npz, seq_npz=files["seq"])
    out = render(data, tmp_path / "view.glb", frame=3)
    loaded = trimesh.load(out)
    nodes = set(loaded.graph.nodes_geometry)
    names_o = load_labels(npz).arrays["names_o"]
    expected = (
        {"ground", "legend/force"}
        | {f"bone/{n}" for n in JOINT_NAMES[1:]}
        | {f"object_force/{names_o[i]}" for i in HAND_FORCE_POINTS}
        | {f"joint_torque/{JOINT_NAMES[j]}" for j in TORQUE_JOINTS}
    )
    assert nodes == expected
    assert len(nodes) == 2 + 23 + len(HAND_FORCE_POINTS) + len(TORQUE_JOINTS)
    arrow = loaded.geometry[f"object_force/{names_o[0]}"]
    assert tuple(arrow.visual.main_color[:3]) == RGB["object"]
    meta = loaded.metadata["forcelabel"]
    assert meta["frame"] == 3 and meta["force_N_per_m"] > 0
    # arrow length is force / scale: its extent along the force ≈ 80 N / scale
    length = np.ptp(arrow.vertices @ np.array([60.0, 0, 53.0]) / 80.0)
    assert length == pytest.approx(80.0 / meta["force_N_per_m"], rel=0.05)

    # a store sequence: the object node is there, scene forces (real labels) too
    scene = glb_scene(load_render_data(files["dir"] / "dataset.h5", "box_b"), 0)
    store_nodes = set(scene.graph.nodes_geometry)
    assert "object" in store_nodes
    assert any(n.startswith("object_force/") for n in store_nodes)
    lam_s = load_labels(files["dir"] / "dataset.h5", "box_b").arrays["lambda_s"][0]
    n_scene = int((np.linalg.norm(lam_s, axis=1) >= MIN_FORCE_N).sum())
    assert sum(n.startswith("scene_force/") for n in store_nodes) == n_scene
    assert not any(n.startswith("object_scene_force/") for n in store_nodes)  # all zero


def _html_payload(text: str) -> dict:
    m = re.search(
        r'<script id="forcelabel-data" type="application/json">(.*?)</script>', text, re.S
    )
    return json.loads(m.group(1))


def test_html_is_self_contained_with_data_and_slider(labelled, files, tmp_path):
    npz = _controlled(labelled, tmp_path / "c.npz", scene=False, hands=True, torques=True)
    data = load_render_data(npz, seq_npz=files["seq"])
    out = render(data, tmp_path / "view.html", frame=5)
    text = out.read_text()
    assert "<canvas" in text and 'type="range"' in text and f'max="{T - 1}"' in text
    assert 'value="5"' in text
    assert not re.search(r"https?://|src=\"(?!data:)|<link|@import", text)
    payload = _html_payload(text)
    assert payload["T"] == T and len(payload["joints"]) == T and len(payload["joints"][0]) == 72
    np.testing.assert_allclose(
        np.array(payload["joints"][5]).reshape(24, 3), data.joints_W[5], atol=1e-4
    )
    kinds = {g["kind"]: g for g in payload["groups"]}
    np.testing.assert_allclose(
        np.array(kinds["object"]["forces"][5]).reshape(-1, 3), data.hand_forces_N[5], atol=0.01
    )
    assert not np.any(kinds["scene"]["forces"])


_NODE_STUB = r"""
const fs = require("fs");
const html = fs.readFileSync(process.argv[2], "utf8");
const data = html.match(
  /<script id="forcelabel-data" type="application\/json">([\s\S]*?)<\/script>/)[1];
const code = html.match(/<script>\n([\s\S]*?)<\/script>/)[1];
const strokes = {}, fills = {}, listeners = {};
const ctx = {clearRect() {}, beginPath() {}, moveTo() {}, lineTo() {}, closePath() {},
  stroke() { strokes[this.strokeStyle] = (strokes[this.strokeStyle] || 0) + 1; },
  fill() { fills[this.fillStyle] = (fills[this.fillStyle] || 0) + 1; }};
const el = id => ({id, value: "0", textContent: id === "forcelabel-data" ? data : "",
  width: 800, height: 700, innerHTML: "", getContext: () => ctx,
  addEventListener(ev, f) { listeners[id + ":" + ev] = f; }});
const elements = {};
const document = {getElementById: id => (elements[id] = elements[id] || el(id))};
const window = {addEventListener() {}};
new Function("document", "window", code)(document, window);
for (const k in strokes) delete strokes[k];
for (const k in fills) delete fills[k];
elements.frame.value = process.argv[3];
listeners["frame:input"]();
console.log(JSON.stringify({strokes, fills, label: elements.label.textContent}));
"""


@pytest.mark.skipif(shutil.which("node") is None, reason="node is not installed")
def test_html_script_runs_and_draws_the_right_colours(labelled, files, tmp_path):
    npz = _controlled(labelled, tmp_path / "c.npz", scene=False, hands=True, torques=True)
    out = render(load_render_data(npz, seq_npz=files["seq"]), tmp_path / "view.html")
    stub = tmp_path / "stub.js"
    stub.write_text(_NODE_STUB)
    res = subprocess.run(
        ["node", str(stub), str(out), "7"], capture_output=True, text=True, timeout=60
    )
    assert res.returncode == 0, res.stderr
    drawn = json.loads(res.stdout)
    hexes = {k: "#" + "".join(f"{c:02x}" for c in v) for k, v in RGB.items()}
    assert drawn["strokes"][hexes["object"]] >= len(HAND_FORCE_POINTS)  # red arrows
    assert hexes["scene"] not in drawn["strokes"]  # no yellow: scene forces all zero
    assert drawn["fills"][hexes["joint"]] == len(TORQUE_JOINTS)  # orange discs
    assert drawn["strokes"][hexes["skeleton"]] == 23
    assert drawn["label"].startswith(f"frame 7 / {T - 1}")


def test_animations(labelled, files, tmp_path):
    from PIL import Image

    data = load_render_data(files["npz"], seq_npz=files["seq"])
    gif = render(data, tmp_path / "view.gif", stride=20)
    with Image.open(gif) as im:
        assert im.n_frames == 2
    if shutil.which("ffmpeg") is None:
        with pytest.raises(ViewError, match="ffmpeg"):
            render(data, tmp_path / "view.mp4")
    else:
        assert render(data, tmp_path / "view.mp4", stride=20).stat().st_size > 0
    with pytest.raises(ViewError, match="unknown format"):
        render(data, tmp_path / "view.obj")
    with pytest.raises(ViewError, match="out of range"):
        render(data, tmp_path / "view.png", frame=T)
    assert MIN_TORQUE_NM > 0


def test_render_cli(files, tmp_path):
    out = tmp_path / "v.png"
    assert _run("render", files["npz"], "--seq-npz", files["seq"], "-o", out) == 0
    assert out.stat().st_size > 10_000
    assert (
        _run("render", files["dir"] / "dataset.h5", "--seq", "box_b", "-o", tmp_path / "b.glb") == 0
    )
    assert (
        _run(
            "render", files["dir"] / "dataset.h5", "-o", tmp_path / "s.html", "--force-scale", "500"
        )
        == 0
    )
    assert _html_payload((tmp_path / "s.html").read_text())["force_scale"] == 500.0


# ---- report --------------------------------------------------------------------------------


def test_report(files, tmp_path):
    out = tmp_path / "rep" / "REPORT.html"
    assert _run("report", files["dir"], "-o", out, "--worst", "2") == 0
    text = out.read_text()
    for needle in ("stand_a", "box_b", "broken_c", "aug_d", "bad_data", "augmented copy"):
        assert needle in text, needle
    assert "key &#x27;fps&#x27;: not positive &lt;b&gt;" in text  # the error, escaped
    assert "Traceback" in text
    assert text.count("data:image/png;base64,") == 1  # the histograms, embedded
    assert not re.search(r"https?://|<link|@import|<script", text)
    links = re.findall(r'href="([^"]+)"', text)
    assert len(links) == 4  # 2 worst sequences × (figure, 3-D view)
    for link in links:
        assert link.startswith("REPORT_files/") and (out.parent / link).stat().st_size > 1000
    table = text[text.index("Contacts per object") :]
    assert "<td>box</td>" in table and "<td>none</td>" in table
    # the geometry moved to the capture: standing_motion's soles are pitched (balls up to
    # 4 mm above the heels), which the rest calibration takes out in every frame
    from forcelabel.report import collect

    rest = collect(files["dir"]).rows["stand_a"].calibration
    stored = np.load(files["npz"])["scene_offset_m"]
    assert rest["rest_max_m"] == pytest.approx(stored.max()) and 1e-3 < stored.max() < 6e-3
    assert rest["rest_share"] == 1.0 and rest["hands_m"] == {} and rest["object_m"] == 0.0
    assert f"rest ≤ {1000 * rest['rest_max_m']:.1f} in 100 %" in text
    assert "geometry moved to the capture" in text


def test_report_tolerates_odd_or_missing_manifests(files, tmp_path):
    from forcelabel.report import build_report

    odd = tmp_path / "odd"
    shutil.copytree(files["dir"], odd)
    # One manifest reader (the run's): a layout it refuses is named, the store still reported.
    (odd / "manifest.json").write_text(
        json.dumps({"sequences": [{"name": "x1", "status": "weird"}, {"name": "box_b"}]})
    )
    res = build_report(odd, tmp_path / "odd.html", worst=1, render=False)
    text = (tmp_path / "odd.html").read_text()
    assert "not a forcelabel manifest" in text and str(odd / "manifest.json") in text
    assert "<td>x1</td>" not in text and res.num_sequences == 2 and res.worst
    good = json.loads((files["dir"] / "manifest.json").read_text())
    good["sequences"]["box_b"] = "done"  # an entry that is not an object
    (odd / "manifest.json").write_text(json.dumps(good))
    build_report(odd, tmp_path / "entry.html", worst=0)
    assert "key &#x27;sequences.box_b&#x27;: not an entry" in (tmp_path / "entry.html").read_text()
    (odd / "manifest.json").write_text("{not json")
    build_report(odd, tmp_path / "broken.html", worst=0)
    assert "cannot read the manifest" in (tmp_path / "broken.html").read_text()
    (odd / "manifest.json").unlink()
    (odd / "dataset.h5").unlink()  # falls back to the shards
    res = build_report(odd, tmp_path / "shards.html", worst=0)
    assert res.num_sequences == 2 and res.num_failed == 0
    (tmp_path / "empty").mkdir()
    with pytest.raises(ViewError, match="neither manifest.json"):
        build_report(tmp_path / "empty", tmp_path / "e.html")


def test_commands_register_on_a_subparsers_object():
    parser = _parser()
    for cmd, func in (("plot", "cmd_plot"), ("render", "cmd_render"), ("report", "cmd_report")):
        argv = [cmd, "x", "-o", "y.png"] if cmd != "plot" else [cmd, "x"]
        assert parser.parse_args(argv).func.__name__ == func
