"""The body mass through the TRUMANS adapter: a 70 kg simulation, labelled without a mass.

``python -m pipelines.body_mass_check DIR [--scenarios c d h] [--body-masses FILE]`` (dev
extra: MuJoCo) simulates :mod:`pipelines.simulate`'s body with a total mass of
:data:`BODY_KG` (the nominal skeleton, de Leva segments) in each scenario, writes the runs as
a TRUMANS ``Data_release`` in the published layout (float32 per-frame arrays, SMPL-X joints
in the 24-joint selection, a pickled ``Object_pose`` dict per segment, OBJ meshes, an empty
occupancy grid, y up: the layout of ``tests/test_trumans.py``) with the simulator's forces
beside it, then reads it back through :func:`pipelines.trumans.iter_sequences` and labels
every segment. TRUMANS gives no body mass, so the labeller estimates one
(:mod:`forcelabel.body_mass`) unless ``--body-masses`` gives it. Printed per segment: the
mass used and its source, and the labels' vertical ground force against the truth's (mean
over frames), in %: an error in the mass shows there one for one.
"""

from __future__ import annotations

import argparse
import json
import warnings
from pathlib import Path

import numpy as np
from scipy.spatial.transform import Rotation

from forcelabel.skeleton import PARENTS

BODY_KG = 70.0
"""Mass of the simulated body, kg."""
PELVIS_SHIFT = np.array([0.001144, -0.366919, 0.012666])
"""Zero-beta SMPL-X rest pelvis, m: ``transl = pelvis − J_0`` (trumans.md §1.4)."""
GRID = (-3.0, 0.0, -4.0, 3.0, 2.0, 4.0, 6, 2, 8)
"""An empty grid of 1 m voxels (y up): the ground plane is the only scene."""
SCENE = "00000000-d4cc-46e4-b5ea-65e01954dbfa"


def _world_joints(seq: dict) -> np.ndarray:
    """(T, 24, 3) m, world: the contract's forward kinematics of a simulator ``seq.npz``."""
    T = len(seq["root_pos"])
    pose = seq["pose_body"].reshape(T, 23, 3)
    rot = [Rotation.from_rotvec(seq["root_orient"]).as_matrix()] + [None] * 23
    pos = [seq["root_pos"]] + [None] * 23
    for j in range(1, 24):
        p = PARENTS[j]
        rot[j] = rot[p] @ Rotation.from_rotvec(pose[:, j - 1]).as_matrix()
        pos[j] = pos[p] + np.einsum("tij,j->ti", rot[p], seq["rest_offsets"][j])
    return np.stack(pos, axis=1)


def write_fixture(out: Path, scenarios=("c", "d", "h"), duration_s: float | None = None) -> dict:
    """Simulate ``scenarios`` (each ``duration_s`` long, None: the scenario's default) with the
    :data:`BODY_KG` body and write them as a TRUMANS release in ``out`` (truth in
    ``out/truth/<segment>.npz``). Returns the object masses."""
    import pipelines.simulate as sim
    from pipelines.sample import write_obj
    from pipelines.trumans import Y_UP_TO_Z_UP as M

    person = sim.Person(mass_kg=BODY_KG)
    runs = [sim.run_scenario(scenario, duration_s, person=person) for scenario in scenarios]
    out = Path(out)
    for sub in ("truth", "Scene", "Object_all/Object_pose", "Object_all/Object_mesh"):
        (out / sub).mkdir(parents=True, exist_ok=True)
    cols: dict[str, list] = {k: [] for k in ("pose", "orient", "transl", "joints", "seg", "fid")}
    masses = {}
    for k, (scenario, run) in enumerate(zip(scenarios, runs)):
        seq = run.seq
        seg = f"2023-03-{k + 1:02d}@10-00-00"
        T = len(seq["root_pos"])
        joints = _world_joints(seq) @ M  # rows: p_yup = Mᵀ p_zup
        smplx = np.zeros((T, 55, 3))
        smplx[:, :22] = joints[:, :22]
        smplx[:, 25], smplx[:, 40] = joints[:, 22], joints[:, 23]
        root = M.T @ Rotation.from_rotvec(seq["root_orient"]).as_matrix()
        cols["orient"].append(Rotation.from_matrix(root).as_rotvec())
        cols["pose"].append(seq["pose_body"][:, :63])
        cols["transl"].append(joints[:, 0] - PELVIS_SHIFT)
        cols["joints"].append(smplx)
        cols["seg"] += [seg] * T
        cols["fid"].append(np.arange(T))
        name = f"box_{scenario}"
        track = {
            "rotation": Rotation.from_matrix(M.T @ seq["obj_rot"]).as_euler("xyz"),
            "location": seq["obj_trans"] @ M,
        }
        track = {key: value.astype(np.float32) for key, value in track.items()}
        np.save(out / "Object_all/Object_pose" / f"{seg}.npy", {name: track}, allow_pickle=True)
        write_obj(
            out / "Object_all/Object_mesh" / f"{name}.obj", seq["obj_verts"], seq["obj_faces"]
        )
        masses[name] = float(seq["obj_mass"])
        np.savez(out / "truth" / f"{seg}.npz", **run.truth)
    for key, file in (
        ("pose", "human_pose"),
        ("orient", "human_orient"),
        ("transl", "human_transl"),
    ):
        np.save(out / f"{file}.npy", np.concatenate(cols[key]).astype(np.float32))
    np.save(out / "human_joints.npy", np.concatenate(cols["joints"]).astype(np.float32))
    np.save(out / "seg_name.npy", np.array(cols["seg"]))
    frame_id = np.concatenate(cols["fid"]).astype(np.int64)
    np.save(out / "frame_id.npy", frame_id)
    np.save(out / "scene_flag.npy", np.zeros_like(frame_id))
    np.save(out / "scene_list.npy", np.array([SCENE]))
    np.save(out / "Scene" / f"{SCENE}.npy", np.zeros(tuple(GRID[6:]), dtype=bool))
    (out / "fixture.json").write_text(json.dumps({"object_masses": masses, "body_kg": BODY_KG}))
    return masses


def measure(fixture: Path, body_masses: Path | None = None) -> list[dict]:
    """Label every segment of a :func:`write_fixture` release; per segment the body mass used
    (kg, ``meta["body_mass"]["source"]``) and the ground force error, % of the truth's."""
    from forcelabel.labeling import label_sequence
    from forcelabel.sequence import validate_sequence
    from pipelines import trumans

    fixture = Path(fixture)
    masses = json.loads((fixture / "fixture.json").read_text())["object_masses"]
    rows = []
    items = trumans.iter_sequences(fixture, scene_grid=GRID, masses=masses, body_masses=body_masses)
    for item in items:
        if item.error:
            raise RuntimeError(item.error)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            labels = label_sequence(validate_sequence(item.arrays, item.source))
        truth = np.load(fixture / "truth" / f"{item.name}.npz")
        fz = labels.arrays["lambda_s"][..., 2].sum(axis=1)
        record = labels.meta["body_mass"]
        rows.append(
            {
                "segment": item.name,
                "scenario": str(truth["scenario"]),
                "body_kg": record["kg"],
                "source": item.info.get("body_mass_source", record["source"]),
                "truth_kg": float(truth["body_mass"]),
                "ground_force_error_pct": 100
                * (fz.mean() / truth["ground_force"][:, 2].mean() - 1),
            }
        )
    return rows


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("dir", type=Path, help="fixture folder (written when it has none)")
    parser.add_argument("--scenarios", nargs="+", default=["c", "d", "h"])
    parser.add_argument("--body-masses", type=Path, default=None)
    args = parser.parse_args(argv)
    if not (args.dir / "fixture.json").is_file():
        write_fixture(args.dir, args.scenarios)
    for r in measure(args.dir, args.body_masses):
        print(
            f"{r['segment']} ({r['scenario']}): body {r['body_kg']:.2f} kg ({r['source']}), "
            f"simulated {r['truth_kg']:.1f} kg: ground force {r['ground_force_error_pct']:+.2f} %"
        )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
