"""OMOMO adapter: the published ``*_diffusion_manip_seq_joints24.p`` files as ``seq.npz`` arrays.

The format is the one of the official code (``shared/spec/datasets/omomo.md``, from
``lijiaman/omomo_release`` ``manip/data/hand_foot_dataset.py``). Under the data root:

- ``train_diffusion_manip_seq_joints24.p`` (subjects sub1–sub15) and
  ``test_diffusion_manip_seq_joints24.p`` (sub16, sub17): each a dict, entry → per-sequence dict;
- ``captured_objects/{obj}_cleaned_simplified.obj``, and for mop and vacuum
  ``{obj}_cleaned_simplified_top.obj`` / ``_bottom.obj``.

**Safety**: the ``.p`` files are pickles, read with ``joblib.load`` as the official code does,
and *loading a pickle runs code*. Only the two files directly under the ``data_root`` passed in
are loaded; nothing is looked up elsewhere or downloaded.

Conversion of one entry (spec §2):

====================  ==========================================================================
``seq.npz`` key       from OMOMO
====================  ==========================================================================
``root_pos``          ``trans − trans2joint`` (§2.1; ``trans`` is SMPL-X's, not the pelvis)
``root_orient``       ``root_orient`` (T, 3) axis-angle
``pose_body``         ``pose_body`` (T, 63): SMPL-X body joints 1..21; joints 22, 23 (OMOMO's
                      "hands", SMPL-X left/right_middle1) get zero rotation, as in OMOMO's own
                      FK (§2.4: they inherit the wrists' rotations)
``rest_offsets``      ``rest_offsets`` (24, 3), SMPL-X's y-up rest frame
``betas``             ``betas`` (1, 16) → (16,)
``gender``            ``gender`` (``male``/``female``)
``obj_rot``           ``obj_rot`` (T, 3, 3) rotation matrices
``obj_trans``         ``obj_trans`` (T, 3, 1) squeezed to (T, 3) ((T, 3) is accepted too)
``obj_scale``         ``obj_scale`` (T,): a template vertex is at ``s·R·v + t`` (§2.3)
``obj_verts/faces``   ``trimesh.load_mesh`` of the template, default processing (§2.3)
``obj_mass``          the catalogue ``omomo_object_masses.toml`` (OMOMO gives no masses, §3),
                      or a user override file
``body_mass``         only from a user's per-subject file (``body_masses=``, keys ``sub<N>`` or a
                      ``seq_name``; :mod:`pipelines.body_masses`); otherwise absent, and the
                      labeller estimates it (:mod:`forcelabel.body_mass`)
``fps``               :data:`OMOMO_FPS_HZ` = 30 (§2.2: implied, not stored)
====================  ==========================================================================

Coordinates: OMOMO's world is already **z-up**, in metres (§2.2: "now foot heights (z is up)",
``evaluation_metrics.py:46``; canonicalisation with ``floor_z=True``), the contract's world, so
nothing is rotated; ``root_orient`` carries the y-up rest frame into it, as the contract says.

Mop and vacuum are two parts, each with its own pose (``obj_*`` for the top,
``obj_bottom_*`` for the bottom). forcelabel models one rigid object, so the pair is used as
one only when it *is* rigid in that sequence: the bottom part's pose relative to the top at
the first frame, carried by the top's pose, must reproduce the bottom part's pose in every
frame within :data:`RIGID_PAIR_TOL_M` (measured at the corners of the bottom mesh's bounding
box, which bound the error over every bottom vertex). Then the bottom mesh, expressed in the
top's template frame, is appended to the top mesh (as OMOMO's ``merge_two_parts`` does) and the
top's pose drives both. Otherwise the sequence is skipped with a message giving the largest
deviation: a mop head or vacuum floor head that pivots on the floor is articulated, and
treating it as rigid would misplace its floor contacts by more than the tolerance.

Problems of one entry (missing key, wrong shape, frame-count mismatch, non-finite values,
non-positive scale, unknown object, unreadable mesh, an articulated pair, a contract
violation) give a :class:`~pipelines.datasets.SequenceItem` with ``error`` set, one line per
problem naming the file, the sequence and the key; a missing or unreadable pickle, objects
folder or mass file raises :class:`~pipelines.datasets.DatasetError` naming the path.
"""

from __future__ import annotations

import functools
import os
import re
from collections.abc import Iterable, Iterator, Mapping
from pathlib import Path

import numpy as np

from forcelabel.errors import SequenceError, describe_exception
from forcelabel.sequence import validate_sequence
from pipelines.body_masses import BodyMasses
from pipelines.datasets import DatasetError, SequenceItem, missing_items
from pipelines.object_masses import MassEntry, read_mass_file

__all__ = [
    "CATALOGUE_PATH",
    "OBJECT_NAMES",
    "OMOMO_FPS_HZ",
    "RIGID_PAIR_TOL_M",
    "SPLIT_FILES",
    "iter_sequences",
    "load_masses",
]

OMOMO_FPS_HZ = 30.0
"""OMOMO's frame rate, 1/s: not stored in the files; 30 fps from the official code's
``fps=30`` arguments and 30 fps video export (spec §2.2)."""

SPLIT_FILES = {
    "train": "train_diffusion_manip_seq_joints24.p",
    "test": "test_diffusion_manip_seq_joints24.p",
}
"""The per-sequence pickle of each split, under the data root (sub1–15 train, sub16–17 test)."""

OBJECTS_DIR = "captured_objects"
"""Folder of the object template meshes, under the data root."""

OBJECT_NAMES = (
    "largetable", "smalltable", "woodchair", "whitechair", "plasticbox", "largebox",
    "smallbox", "trashcan", "monitor", "floorlamp", "clothesstand", "tripod", "suitcase",
    "mop", "vacuum",
)  # fmt: skip
"""OMOMO's 15 objects (spec §3), the names in ``seq_name`` (``sub3_largebox_003``)."""

TWO_PART_OBJECTS = ("mop", "vacuum")
"""Objects captured as a top and a bottom part, each with its own pose (spec §2.3)."""

RIGID_PAIR_TOL_M = 0.01
"""Largest motion, m, of a two-part object's bottom relative to its top for the pair to be
treated as one rigid object: the order of marker-based mocap error; beyond it the part
visibly pivots."""

CATALOGUE_PATH = Path(__file__).with_name("omomo_object_masses.toml")
"""The built-in object mass catalogue (estimates, one justification per entry)."""

REQUIRED_KEYS = (
    "seq_name", "betas", "gender", "trans", "root_orient", "pose_body", "rest_offsets",
    "trans2joint", "obj_trans", "obj_rot", "obj_scale",
)  # fmt: skip
"""Keys of an entry the conversion reads (two-part objects also the ``obj_bottom_*`` keys)."""

BOTTOM_KEYS = ("obj_bottom_trans", "obj_bottom_rot", "obj_bottom_scale")


# --------------------------------------------------------------------------------------------
# Object masses
# --------------------------------------------------------------------------------------------


def load_masses(override: str | os.PathLike | None = None) -> dict[str, MassEntry]:
    """The object masses: the catalogue, with the entries of ``override`` replacing its own.

    Parameters
    ----------
    override : a TOML file in the catalogue's format (``[name] mass_kg = …``), or None.

    Returns
    -------
    ``{object name: MassEntry}`` for every name of :data:`OBJECT_NAMES`.

    Raises
    ------
    DatasetError
        A file is missing, not TOML, or has an unknown object name, an unknown field or a mass
        that is not a finite number > 0; the message names the file.
    """
    masses = read_mass_file(CATALOGUE_PATH, "catalogue", OBJECT_NAMES)
    missing = [n for n in OBJECT_NAMES if n not in masses]
    if missing:
        raise DatasetError(f"{CATALOGUE_PATH}: no entry for {missing}")
    if override is not None:
        masses.update(read_mass_file(override, f"override:{override}", OBJECT_NAMES))
    return masses


# --------------------------------------------------------------------------------------------
# Object meshes
# --------------------------------------------------------------------------------------------


class _Meshes:
    """Template meshes of ``captured_objects/``, each loaded once: ``(verts, faces)`` or a
    problem string."""

    def __init__(self, folder: Path):
        self.folder = folder
        self.cache: dict[str, tuple[np.ndarray, np.ndarray] | str] = {}

    def get(self, filename: str) -> tuple[np.ndarray, np.ndarray] | str:
        if filename not in self.cache:
            self.cache[filename] = self._load(self.folder / filename)
        return self.cache[filename]

    @staticmethod
    def _load(path: Path) -> tuple[np.ndarray, np.ndarray] | str:
        import trimesh

        if not path.is_file():
            return f"mesh file {path} does not exist"
        try:
            mesh = trimesh.load_mesh(path)  # default processing, as the official code
        except Exception as exc:  # any parser failure of a third-party format reader
            return f"mesh file {path} cannot be read: {describe_exception(exc)}"
        verts = np.asarray(getattr(mesh, "vertices", np.zeros((0, 3))), dtype=np.float64)
        faces = np.asarray(getattr(mesh, "faces", np.zeros((0, 3))), dtype=np.int64)
        if verts.ndim != 2 or len(verts) == 0 or faces.ndim != 2 or len(faces) == 0:
            return f"mesh file {path} holds no triangles"
        if not np.isfinite(verts).all():
            return f"mesh file {path} has non-finite vertex coordinates"
        return verts, faces


def _mesh_files(obj: str) -> tuple[str, ...]:
    if obj in TWO_PART_OBJECTS:
        return (f"{obj}_cleaned_simplified_top.obj", f"{obj}_cleaned_simplified_bottom.obj")
    return (f"{obj}_cleaned_simplified.obj",)


def _bbox_corners(verts: np.ndarray) -> np.ndarray:
    """(8, 3) corners of the axis-aligned bounding box of ``verts`` (V, 3)."""
    lo, hi = verts.min(axis=0), verts.max(axis=0)
    return np.array([[(lo, hi)[i][0], (lo, hi)[j][1], (lo, hi)[k][2]]
                     for i in (0, 1) for j in (0, 1) for k in (0, 1)])  # fmt: skip


def merge_rigid_pair(top, bottom, top_pose, bottom_pose):
    """One rigid object from a two-part object whose bottom moves with its top.

    Parameters
    ----------
    top, bottom : ``(verts (V, 3) m, faces (F, 3))`` template meshes.
    top_pose, bottom_pose : ``(rot (T, 3, 3), trans (T, 3) m, scale (T,))`` world poses: a
        template vertex ``v`` is at ``scale[t] · rot[t] @ v + trans[t]``.

    Returns
    -------
    verts (Vt + Vb, 3), faces (Ft + Fb, 3) : the merged mesh in the top's template frame (the
        top's pose places it); bottom faces offset by Vt.
    deviation_m : the largest distance, over frames and the bottom's bounding-box corners,
        between where the bottom part is and where the merged rigid object puts it.
    """
    (Rt, tt, st), (Rb, tb, sb) = top_pose, bottom_pose
    # bottom template -> top template frame, from frame 0: v' = A v + b
    A = (sb[0] / st[0]) * Rt[0].T @ Rb[0]
    b = Rt[0].T @ (tb[0] - tt[0]) / st[0]
    corners = _bbox_corners(bottom[0])
    actual = sb[:, None, None] * np.einsum("tij,cj->tci", Rb, corners) + tb[:, None, :]
    rigid = st[:, None, None] * np.einsum("tij,cj->tci", Rt, corners @ A.T + b) + tt[:, None, :]
    deviation = float(np.linalg.norm(actual - rigid, axis=-1).max())
    verts = np.concatenate([top[0], bottom[0] @ A.T + b])
    faces = np.concatenate([top[1], bottom[1] + len(top[0])])
    return verts, faces, deviation


# --------------------------------------------------------------------------------------------
# One entry
# --------------------------------------------------------------------------------------------


def _text(value) -> str | None:
    """A str from a str, bytes or one-element string array; None otherwise."""
    if isinstance(value, bytes):
        return value.decode("utf-8", "replace")
    if isinstance(value, str):
        return value
    arr = np.asarray(value)
    if arr.size == 1 and arr.dtype.kind in "US":
        item = arr.reshape(()).item()
        return item.decode("utf-8", "replace") if isinstance(item, bytes) else str(item)
    return None


class _Entry:
    """Reads the arrays of one entry, collecting ``(key, what is wrong)`` problems."""

    def __init__(self, record: Mapping):
        self.record = record
        self.problems: list[tuple[str, str]] = []
        self.frames: int | None = None

    def add(self, key: str, what: str) -> None:
        self.problems.append((key, what))

    def array(self, key: str, *shapes: tuple) -> np.ndarray | None:
        """The float64 array ``key`` in one of ``shapes`` (``"T"`` = the frame count, fixed by
        ``trans``), reshaped to the first; None (and a problem) when it is not."""
        if key not in self.record:
            self.add(key, "missing")
            return None
        try:
            arr = np.asarray(self.record[key], dtype=np.float64)
        except (TypeError, ValueError):
            self.add(key, f"not a numeric array (got {type(self.record[key]).__name__})")
            return None
        T = self.frames
        want = [tuple(T if d == "T" else d for d in s) for s in shapes]
        if not any(self._fits(arr.shape, w) for w in want):
            expected = " or ".join(_fmt(s) for s in shapes)
            time_axis = "T" in shapes[0]
            if time_axis and T is not None and arr.ndim >= 1 and arr.shape[0] != T:
                self.add(key, f"has {arr.shape[0]} frames, but trans has {T}")
            else:
                got = tuple(int(n) for n in arr.shape)
                self.add(key, f"wrong shape {got}, expected {expected}")
            return None
        if not np.isfinite(arr).all():
            bad = ~np.isfinite(arr)
            where = np.unravel_index(int(np.argmax(bad)), arr.shape)
            at = f"frame {int(where[0])}" if "T" in shapes[0] else f"index {tuple(map(int, where))}"
            self.add(key, f"not finite: {int(bad.sum())} NaN/inf value(s), first at {at}")
            return None
        first = want[0]
        if None in first:  # "T" while trans itself is being read
            return arr
        return arr.reshape(first)

    @staticmethod
    def _fits(shape: tuple, want: tuple) -> bool:
        return len(shape) == len(want) and all(w is None or w == s for s, w in zip(shape, want))


def _fmt(shape: tuple) -> str:
    return "(" + ", ".join(str(d) for d in shape) + ("," if len(shape) == 1 else "") + ")"


def _positive_scale(entry: _Entry, key: str, scale: np.ndarray | None) -> np.ndarray | None:
    if scale is None:
        return None
    bad = ~(scale > 0)
    if bad.any():
        entry.add(
            key,
            f"not positive: {int(bad.sum())} frame(s) with scale <= 0, first frame "
            f"{int(np.argmax(bad))} (value {float(scale[np.argmax(bad)])!r})",
        )
        return None
    return scale


_BODY_MASS_KEY = re.compile(r"sub\d+(_[^_]+_\d+)?")


def _body_mass_key_problem(key: str) -> str | None:
    """Why ``key`` cannot be a key of an OMOMO body mass file (None: it can)."""
    if _BODY_MASS_KEY.fullmatch(key):
        return None
    return "not an OMOMO subject ('sub<N>') or sequence name ('sub<N>_<object>_<NNN>')"


def _convert(
    record: Mapping,
    split: str,
    meshes: _Meshes,
    masses: dict[str, MassEntry],
    body_masses: BodyMasses | None = None,
) -> tuple[dict | None, dict, list[tuple[str, str]]]:
    """``(arrays or None, info, problems)`` of one entry (see the module docstring)."""
    entry = _Entry(record)
    info: dict = {"split": split}

    # ---- name, subject, object, mass ---------------------------------------------------------
    name = _text(record.get("seq_name")) if "seq_name" in record else None
    obj = None
    if "seq_name" not in record:
        entry.add("seq_name", "missing")
    elif name is None:
        entry.add("seq_name", f"not a string (got {type(record['seq_name']).__name__})")
    else:
        parts = name.split("_")
        if len(parts) < 2 or not parts[1]:
            entry.add("seq_name", f"{name!r} is not OMOMO's sub<N>_<object>_<NNN>")
        else:
            info["subject"], obj = parts[0], parts[1]
            info["object"] = obj
            if obj not in masses:
                entry.add(
                    "seq_name",
                    f"unknown object {obj!r} (from {name!r}); OMOMO's objects are "
                    + ", ".join(OBJECT_NAMES),
                )
                obj = None
            else:
                info["obj_mass_kg"] = masses[obj].mass_kg
                info["obj_mass_source"] = masses[obj].source

    # ---- human -------------------------------------------------------------------------------
    trans = entry.array("trans", ("T", 3))
    if trans is not None:
        entry.frames = int(trans.shape[0])
    T = entry.frames
    root_orient = entry.array("root_orient", ("T", 3))
    pose_body = entry.array("pose_body", ("T", 63), ("T", 21, 3))
    rest_offsets = entry.array("rest_offsets", (24, 3))
    trans2joint = entry.array("trans2joint", (3,), (1, 3))
    betas = None
    if "betas" not in record:
        entry.add("betas", "missing")
    else:
        raw = np.asarray(record["betas"])
        if raw.size < 1 or raw.size > 16 or (raw.ndim == 2 and raw.shape[0] != 1) or raw.ndim > 2:
            entry.add("betas", f"wrong shape {raw.shape}, expected (1, 16) (1 to 16 values)")
        else:
            betas = entry.array("betas", raw.shape)
            betas = None if betas is None else betas.reshape(-1)
    gender = None
    if "gender" not in record:
        entry.add("gender", "missing")
    else:
        gender = _text(record["gender"])
        gender = gender.strip().lower() if gender is not None else None
        if gender not in ("male", "female", "neutral"):
            entry.add("gender", f"{record['gender']!r} is not 'male', 'female' or 'neutral'")
            gender = None

    # ---- object ------------------------------------------------------------------------------
    obj_trans = entry.array("obj_trans", ("T", 3, 1), ("T", 3))
    obj_rot = entry.array("obj_rot", ("T", 3, 3))
    obj_scale = _positive_scale(entry, "obj_scale", entry.array("obj_scale", ("T",)))
    bottom = None
    if obj in TWO_PART_OBJECTS:
        bottom = (
            entry.array("obj_bottom_rot", ("T", 3, 3)),
            entry.array("obj_bottom_trans", ("T", 3, 1), ("T", 3)),
            _positive_scale(entry, "obj_bottom_scale", entry.array("obj_bottom_scale", ("T",))),
        )
    mesh = None
    if obj is not None:
        files = _mesh_files(obj)
        info["object_mesh"] = [f"{OBJECTS_DIR}/{f}" for f in files]
        loaded = [meshes.get(f) for f in files]
        for f, m in zip(files, loaded):
            if isinstance(m, str):
                entry.add(f"{OBJECTS_DIR}/{f}", m)
        if not any(isinstance(m, str) for m in loaded):
            mesh = loaded

    if entry.problems:
        return None, info, entry.problems

    # ---- assemble ----------------------------------------------------------------------------
    obj_trans = obj_trans.reshape(T, 3)
    if bottom is not None:
        top_pose = (obj_rot, obj_trans, obj_scale)
        bottom_pose = (bottom[0], bottom[1].reshape(T, 3), bottom[2])
        verts, faces, deviation = merge_rigid_pair(mesh[0], mesh[1], top_pose, bottom_pose)
        info["object_parts"] = "top+bottom, rigid"
        info["rigid_pair_deviation_m"] = deviation
        if deviation > RIGID_PAIR_TOL_M:
            entry.add(
                "obj_bottom_rot/obj_bottom_trans",
                f"the {obj}'s bottom part moves relative to its top by up to {deviation:.3f} m "
                f"within the sequence (rigid only within {RIGID_PAIR_TOL_M} m): an "
                "articulated object, not supported, skipped",
            )
            return None, info, entry.problems
    else:
        verts, faces = mesh[0]
    info.update(
        frames=T,
        fps_hz=OMOMO_FPS_HZ,
        trans2joint_m=[float(x) for x in trans2joint.reshape(3)],
    )
    arrays = {
        "fps": np.array(OMOMO_FPS_HZ),
        "seq_name": np.array(name),
        "root_pos": trans - trans2joint.reshape(1, 3),
        "root_orient": root_orient,
        "pose_body": pose_body.reshape(T, 63),
        "rest_offsets": rest_offsets,
        "betas": betas,
        "gender": np.array(gender),
        "obj_verts": verts,
        "obj_faces": faces,
        "obj_rot": obj_rot,
        "obj_trans": obj_trans,
        "obj_scale": obj_scale,
        "obj_mass": np.array(masses[obj].mass_kg),
    }
    if masses[obj].scene_friction is not None:  # the mass file's known floor friction
        arrays["obj_scene_friction"] = np.array(masses[obj].scene_friction)
    body = None if body_masses is None else body_masses.first([name, info["subject"]])
    if body is not None:
        arrays["body_mass"] = np.array(body.mass_kg)
        info.update(body_masses.info(body))
    return arrays, info, []


# --------------------------------------------------------------------------------------------
# The dataset
# --------------------------------------------------------------------------------------------


def _load_pickle(path: Path) -> Mapping:
    """The file's dict of per-sequence dicts, loaded once per process while the file is
    unchanged: ``forcelabel label`` iterates a dataset twice (plan, then label), and OMOMO's
    training pickle is several GB. Records are only read, never changed."""
    stat = path.stat()
    return _load_pickle_cached(str(path.resolve()), stat.st_mtime_ns, stat.st_size)


@functools.lru_cache(maxsize=2)  # the train and the test file
def _load_pickle_cached(path_str: str, mtime_ns: int, size: int) -> Mapping:
    import joblib

    path = Path(path_str)
    try:
        data = joblib.load(path)
    except Exception as exc:  # unpickling can raise anything the stream's code raises
        raise DatasetError(
            f"{path}: cannot be loaded with joblib: {describe_exception(exc)}"
        ) from exc
    if not isinstance(data, Mapping):
        raise DatasetError(
            f"{path}: expected a dict of per-sequence dicts, got {type(data).__name__}"
        )
    return data


def _entry_key(index):
    return int(index) if isinstance(index, (int, np.integer)) else str(index)


def iter_sequences(
    data_root: str | os.PathLike,
    *,
    split: str | None = None,
    only: Iterable[str] | str | None = None,
    limit: int | None = None,
    masses: str | os.PathLike | None = None,
    body_masses: str | os.PathLike | None = None,
) -> Iterator[SequenceItem]:
    """The sequences of an OMOMO release, converted to ``seq.npz`` arrays, one at a time.

    Parameters
    ----------
    data_root : folder holding ``train_/test_diffusion_manip_seq_joints24.p`` and
        ``captured_objects/`` (OMOMO's ``data/``). Only these files are read.
    split : ``"train"`` (sub1–15), ``"test"`` (sub16–17) or None (both, train first).
    only : sequence names (``seq_name``) to keep; a name found in none of the files read
        yields an error item at the end.
    limit : stop after this many items (error items count).
    masses : a TOML file overriding catalogue masses (see :func:`load_masses`).
    body_masses : a TOML file of body masses by subject (``sub3``) or sequence name, kg
        (:mod:`pipelines.body_masses`); sequences it lists get ``body_mass``.

    Returns
    -------
    An iterator of :class:`~pipelines.datasets.SequenceItem`, in file order: ``arrays`` pass
    :func:`forcelabel.sequence.validate_sequence`; ``source`` is ``"<file>:<entry>"``;
    ``info`` has file, entry, subject, split, object, frames, fps_hz, obj_mass_kg,
    obj_mass_source (``"catalogue"`` / ``"override:<file>"``), object_mesh, trans2joint_m,
    for mop/vacuum rigid_pair_deviation_m, and with a ``body_masses`` entry body_mass_kg,
    body_mass_source, body_mass_file, body_mass_entry, body_mass_note.

    Raises
    ------
    DatasetError
        At the call: ``data_root``, a needed pickle or ``captured_objects/`` is missing, or a
        mass file (object or body) is bad.
        While iterating: a pickle cannot be loaded or is not a dict.
    ValueError
        ``split`` is not one of the above, or ``limit`` is negative.
    """
    if split not in (None, "train", "test"):
        raise ValueError(f"split must be 'train', 'test' or None, got {split!r}")
    if limit is not None and (isinstance(limit, bool) or int(limit) != limit or limit < 0):
        raise ValueError(f"limit must be an integer >= 0, got {limit!r}")
    root = Path(data_root)
    if not root.is_dir():
        raise DatasetError(f"{root}: OMOMO data root is not a folder")
    splits = ("train", "test") if split is None else (split,)
    paths = {s: root / SPLIT_FILES[s] for s in splits}
    for path in paths.values():
        if not path.is_file():
            raise DatasetError(f"{path}: OMOMO sequence file not found")
    objects = root / OBJECTS_DIR
    if not objects.is_dir():
        raise DatasetError(f"{objects}: OMOMO object mesh folder not found")
    mass_table = load_masses(masses)
    body_table = None if body_masses is None else BodyMasses(body_masses, _body_mass_key_problem)
    wanted = None
    if only is not None:
        wanted = list(dict.fromkeys([only] if isinstance(only, str) else only))
    return _iterate(paths, _Meshes(objects), mass_table, wanted, limit, body_table)


def _iterate(paths, meshes, masses, wanted, limit, body_masses=None) -> Iterator[SequenceItem]:
    count = 0
    seen: dict[str, str] = {}
    keep = None if wanted is None else set(wanted)
    for split, path in paths.items():
        if limit is not None and count >= limit:
            return
        data = _load_pickle(path)
        for index, record in data.items():
            if limit is not None and count >= limit:
                return
            source = f"{path}:{index}"
            name = _text(record.get("seq_name")) if isinstance(record, Mapping) else None
            if keep is not None and name not in keep:
                continue
            item_name = name if name is not None else f"{path.name}:{index}"
            base = {"file": str(path), "entry": _entry_key(index)}
            if not isinstance(record, Mapping):
                yield SequenceItem(
                    item_name, None, source, {**base, "split": split},
                    f"{path}: entry {index!r}: not a dict (got {type(record).__name__})",
                )  # fmt: skip
                count += 1
                continue
            where = f"{path}: sequence {name!r} (entry {index!r})"
            if name is not None and name in seen:
                yield SequenceItem(
                    f"{name}@{path.name}:{index}", None, source, {**base, "split": split},
                    f"{where}: key 'seq_name': duplicate, first at {seen[name]}",
                )  # fmt: skip
                count += 1
                continue
            if name is not None:
                seen[name] = source
            arrays, info, problems = _convert(record, split, meshes, masses, body_masses)
            info = {**base, **info}
            if not problems:
                try:
                    validate_sequence(arrays, source)
                except SequenceError as exc:
                    problems = exc.problems
            if problems:
                error = "\n".join(f"{where}: key {k!r}: {what}" for k, what in problems)
                yield SequenceItem(item_name, None, source, info, error)
            else:
                yield SequenceItem(item_name, arrays, source, info)
            count += 1
        del data
    if wanted is not None:
        read = ", ".join(str(p) for p in paths.values())
        yield from missing_items(
            wanted, seen, count, limit, read, lambda name: f"{name!r}: no such seq_name in {read}"
        )
