"""The static scene: ground plane, scene mesh and/or voxel grid, queried as one surface.

Frame: world W (z up), metres. Per query point the scene answers with its **nearest** surface
(smallest ``|signed distance|``; ties go to the surface listed first). A scene can be moved up
or down as a whole (:meth:`Scene.shifted`): the ground calibration of
:func:`forcelabel.labeling.prepare_stages` moves the floor *and* the furniture by the
capture's height error.
"""

from __future__ import annotations

from collections.abc import Sequence as SequenceABC
from typing import TYPE_CHECKING, Protocol

import numpy as np

from forcelabel.geometry.ground import GroundPlane
from forcelabel.geometry.mesh import TriangleMesh
from forcelabel.geometry.surface import SurfaceQuery

if TYPE_CHECKING:
    from forcelabel.sequence import Sequence


class Surface(Protocol):
    """Anything that answers nearest-point queries in world W (GroundPlane, TriangleMesh, …)."""

    def query(self, points_W: np.ndarray) -> SurfaceQuery: ...


class Translated:
    """A static surface moved rigidly by ``offset_m`` (3,) m, world W: its answer for ``p`` is
    the original's for ``p − offset`` with the nearest point moved back by ``offset`` (normal,
    distance and motion unchanged); exact, and no rebuild of a mesh's BVH or a grid's field."""

    def __init__(self, surface: Surface, offset_m: np.ndarray):
        offset = np.asarray(offset_m, dtype=np.float64)
        if offset.shape != (3,) or not np.all(np.isfinite(offset)):
            raise ValueError(f"offset_m must be a finite (3,) vector, got {offset_m!r}")
        if isinstance(surface, Translated):  # one wrapper, the offsets added
            surface, offset = surface.surface, surface.offset_m + offset
        self.surface = surface
        self.offset_m = offset

    def __repr__(self) -> str:
        return f"Translated({self.surface!r}, offset_m={self.offset_m.tolist()})"

    def query(self, points_W: np.ndarray) -> SurfaceQuery:
        q = self.surface.query(np.asarray(points_W, dtype=np.float64) - self.offset_m)
        return SurfaceQuery(q.x_W + self.offset_m, q.n_W, q.signed_distance_m, q.v_W, q.a_W)


class Scene:
    """Several static surfaces in world W answered as one.

    Parameters
    ----------
    surfaces : sequence of surfaces with ``query(points_W (*S, 3)) -> SurfaceQuery (*S)``, in
        world W; order breaks ties. May be empty (a sequence with no ground and no scene): then
        :meth:`query` raises, and ``len(scene) == 0`` tells the caller to skip scene contact.
    """

    def __init__(self, surfaces: SequenceABC[Surface]):
        self.surfaces = tuple(surfaces)
        for s in self.surfaces:
            if not callable(getattr(s, "query", None)):
                raise TypeError(f"{s!r} has no query(points_W) method")

    def __len__(self) -> int:
        return len(self.surfaces)

    def __repr__(self) -> str:
        return f"Scene({list(self.surfaces)!r})"

    @classmethod
    def from_sequence(cls, seq: Sequence, ground_offset_m: float = 0.0) -> Scene:
        """The scene of a :class:`forcelabel.sequence.Sequence` (its ``StaticScene``).

        In this order: the ground plane at ``ground_z_m`` (none when ``ground_z_m`` is
        ``None``), the scene mesh ``verts_m``/``faces`` (shared through
        :meth:`TriangleMesh.cached`), the voxel grid ``occupancy``/``origin_m``/``voxel_size_m``;
        all of it moved up by ``ground_offset_m`` (m, :meth:`shifted`).

        Beyond the grid (:class:`~forcelabel.geometry.voxels.VoxelGrid`'s ``outside``) its
        boundary cells are extruded (``"nearest"``: a room scan whose floor and walls
        continue), except for a grid with no free cell: that can only be a solid block
        voxelised tight (a piece of furniture) with free space around it (``"free"``).
        Extruded, it would make the whole world solid, with no surface anywhere.
        """
        st = seq.scene
        surfaces: list[Surface] = []
        if st.ground_z_m is not None:
            surfaces.append(GroundPlane(st.ground_z_m))
        if st.verts_m is not None and st.faces is not None:
            surfaces.append(TriangleMesh.cached(st.verts_m, st.faces))
        if st.occupancy is not None:
            from forcelabel.geometry.voxels import VoxelGrid

            occ = np.asarray(st.occupancy) != 0
            outside = "free" if occ.all() else "nearest"
            surfaces.append(VoxelGrid(occ, st.origin_m, st.voxel_size_m, outside=outside))
        return cls(surfaces).shifted(ground_offset_m)

    def shifted(self, dz_m: float) -> Scene:
        """The whole scene moved up by ``dz_m`` (m, world z; < 0 down): a ground plane at
        ``z_m + dz_m``, every other surface :class:`Translated`. ``dz_m == 0``: ``self``.

        What the ground calibration applies: a capture whose feet float (or sink) by ``dz``
        above the floor has the same height error everywhere, so a seat, a table or a step
        must move with the floor (moving the plane alone left a seat 8 mm under the buttocks
        of a capture lifted by 8 mm, beyond the contact law's reach).
        """
        dz = float(dz_m)
        if dz == 0.0:
            return self
        up = np.array([0.0, 0.0, dz])
        moved = [
            GroundPlane(s.z_m + dz) if isinstance(s, GroundPlane) else Translated(s, up)
            for s in self.surfaces
        ]
        return Scene(moved)

    def nearest_surface(self, points_W: np.ndarray) -> np.ndarray:
        """Index into :attr:`surfaces` of the surface that answers each point (*S, 3) m, W
        (the :meth:`query` rule: smallest ``|signed distance|``, first listed on ties); (*S,)
        int. One surface: all zeros, without a query."""
        p = np.asarray(points_W, dtype=np.float64)
        if not self.surfaces:
            raise ValueError("the scene has no surface (no ground plane, mesh or voxel grid)")
        if len(self.surfaces) == 1:
            return np.zeros(p.shape[:-1], dtype=np.int64)
        gap = np.stack([np.abs(s.query(p).signed_distance_m) for s in self.surfaces])
        return np.argmin(gap, axis=0)

    def query(self, points_W: np.ndarray) -> SurfaceQuery:
        """The nearest surface's answer for each point.

        Parameters
        ----------
        points_W : (*S, 3) m, world.

        Returns
        -------
        SurfaceQuery with leading shape ``S``, each point from the surface with the smallest
        ``|signed_distance_m|`` (first listed on ties).
        """
        if not self.surfaces:
            raise ValueError("the scene has no surface (no ground plane, mesh or voxel grid)")
        answers = [s.query(points_W) for s in self.surfaces]
        if len(answers) == 1:
            return answers[0]
        gap = np.stack([np.abs(q.signed_distance_m) for q in answers])  # (K, *S)
        return SurfaceQuery.select(answers, np.argmin(gap, axis=0))
