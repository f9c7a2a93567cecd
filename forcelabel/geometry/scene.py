"""The static scene: ground plane, scene mesh and/or voxel grid, queried as one surface.

Frame: world W (z up), metres. Per query point the scene answers with its **nearest** surface
(smallest ``|signed distance|``; ties go to the surface listed first).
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

        In this order: the ground plane at ``ground_z_m`` (none when it is ``None``), the scene
        mesh ``verts_m``/``faces`` (shared through :meth:`TriangleMesh.cached`), the voxel grid
        ``occupancy``/``origin_m``/``voxel_size_m``.

        ``ground_offset_m`` (m, up > 0; the ground calibration of
        :func:`forcelabel.labeling.prepare_stages`) moves the **whole** static scene up by that
        much: the plane, every mesh vertex and the grid's origin. The offset is an error of the
        capture's height, not of the floor, so the furniture moves with the floor (a seat
        stays under the buttocks of a capture that floats or sinks by a few mm).

        Beyond the grid (:class:`VoxelGrid`'s ``outside``) its boundary cells are extruded
        (``"nearest"``: a room scan whose floor and walls continue), except for a grid with no
        free cell: that can only be a solid block voxelised tight (a piece of furniture), with
        free space around it (``"free"``); extruded, it would make the whole world solid, with
        no surface anywhere.
        """
        st = seq.scene
        dz = float(ground_offset_m)
        up = np.array([0.0, 0.0, dz])
        surfaces: list[Surface] = []
        if st.ground_z_m is not None:
            surfaces.append(GroundPlane(st.ground_z_m + dz))
        if st.verts_m is not None and st.faces is not None:
            verts = np.asarray(st.verts_m, dtype=np.float64)
            surfaces.append(TriangleMesh.cached(verts + up if dz else verts, st.faces))
        if st.occupancy is not None:
            from forcelabel.geometry.voxels import VoxelGrid

            occ = np.asarray(st.occupancy) != 0
            outside = "free" if occ.all() else "nearest"
            origin = np.asarray(st.origin_m, dtype=np.float64) + up
            surfaces.append(VoxelGrid(occ, origin, st.voxel_size_m, outside=outside))
        return cls(surfaces)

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
