"""A rigid (uniformly scaled) triangle mesh moving through the world, e.g. an OMOMO object.

Frames: W world, O object. The object's vertex ``v_O`` sits at frame ``t`` at
``p_W = scale[t] · R_WO[t] @ v_O + trans[t]`` (OMOMO's convention: ``obj_rot``, ``obj_trans``,
``obj_scale``). Units: metres, seconds, radians.
"""

from __future__ import annotations

import numpy as np

from forcelabel.geometry.mesh import TriangleMesh
from forcelabel.geometry.surface import SurfaceQuery


class MovingRigidMesh:
    """An object mesh (in O) and its per-frame pose and motion (in W).

    Parameters
    ----------
    mesh : TriangleMesh, the object's mesh in its own frame O (unscaled), m.
    rot : (T, 3, 3) rotation matrices ``R_WO`` (object axes to world).
    trans_m : (T, 3) m, world position of the object frame's origin.
    scale : (T,) uniform scale (dimensionless, > 0). A time-varying scale is allowed for the pose,
        but its rate ``ṡ`` is **ignored** in the velocities (OMOMO's scale is constant per
        sequence).
    v_W : (T, 3) m/s, world velocity of the object frame's origin (``d trans / dt``).
    w_W : (T, 3) rad/s, angular velocity of the object, world axes.
    a_W : (T, 3) m/s², world acceleration of the origin.
    dw_W : (T, 3) rad/s², angular acceleration, world axes.

    Notes
    -----
    The mesh's normal blend ``normal_blend_m`` acts in O, so in W it is ``scale ×`` that.
    """

    def __init__(
        self,
        mesh: TriangleMesh,
        rot: np.ndarray,
        trans_m: np.ndarray,
        scale: np.ndarray,
        v_W: np.ndarray,
        w_W: np.ndarray,
        a_W: np.ndarray,
        dw_W: np.ndarray,
    ):
        rot = np.asarray(rot, dtype=np.float64)
        if rot.ndim != 3 or rot.shape[1:] != (3, 3):
            raise ValueError(f"rot must be (T, 3, 3), got {rot.shape}")
        T = rot.shape[0]
        scale = np.asarray(scale, dtype=np.float64)
        if scale.shape != (T,):
            raise ValueError(f"scale must be ({T},), got {scale.shape}")
        if not (np.isfinite(scale).all() and (scale > 0).all()):
            raise ValueError("scale must be finite and positive")
        arrays = {}
        for name, arr in (
            ("trans_m", trans_m),
            ("v_W", v_W),
            ("w_W", w_W),
            ("a_W", a_W),
            ("dw_W", dw_W),
        ):
            arr = np.asarray(arr, dtype=np.float64)
            if arr.shape != (T, 3):
                raise ValueError(f"{name} must be ({T}, 3), got {arr.shape}")
            arrays[name] = arr
        for name, arr in [("rot", rot), *arrays.items()]:
            if not np.isfinite(arr).all():
                raise ValueError(f"{name} has non-finite entries")
        self.mesh = mesh
        self.rot = rot
        self.scale = scale
        self.trans_m = arrays["trans_m"]
        self.v_W = arrays["v_W"]
        self.w_W = arrays["w_W"]
        self.a_W = arrays["a_W"]
        self.dw_W = arrays["dw_W"]

    @property
    def num_frames(self) -> int:
        return self.rot.shape[0]

    def query(self, points_W: np.ndarray) -> SurfaceQuery:
        """Nearest object surface point of each point at its frame, with normal and motion.

        Parameters
        ----------
        points_W : (T, *C, 3) m, world; axis 0 is the frame (e.g. ``(T, C, 3)`` candidates).

        Returns
        -------
        SurfaceQuery with leading shape ``(T, *C)``: ``x_W``, ``n_W`` (rotated from O),
        ``signed_distance_m`` (``scale ×`` the one in O), and the velocity / acceleration of the
        object's material point at ``x_W``: ``v + ω × r`` and ``a + ω̇ × r + ω × (ω × r)``,
        ``r = x_W − trans``.

        All ``T·C`` points go to the mesh in one call (one BVH for all frames).
        """
        p = np.asarray(points_W, dtype=np.float64)
        T = self.num_frames
        if p.ndim < 2 or p.shape[0] != T or p.shape[-1] != 3:
            raise ValueError(f"points_W must be ({T}, ..., 3), got {p.shape}")
        shape = p.shape[:-1]
        p = p.reshape(T, -1, 3)  # (T, C, 3)
        R, t, s = self.rot, self.trans_m[:, None, :], self.scale[:, None, None]
        p_O = np.einsum("tji,tcj->tci", R, p - t) / s  # R^T (p − t) / s
        hit = self.mesh.nearest(p_O)
        n_O = self.mesh.normals(p_O, hit)
        r_W = s * np.einsum("tij,tcj->tci", R, hit.x)  # x_W − trans
        x_W = r_W + t
        n_W = np.einsum("tij,tcj->tci", R, n_O)
        d = self.scale[:, None] * hit.signed_distance_m
        w = np.broadcast_to(self.w_W[:, None, :], r_W.shape)
        dw = np.broadcast_to(self.dw_W[:, None, :], r_W.shape)
        v = self.v_W[:, None, :] + np.cross(w, r_W)
        a = self.a_W[:, None, :] + np.cross(dw, r_W) + np.cross(w, np.cross(w, r_W))
        return SurfaceQuery(
            x_W.reshape(*shape, 3),
            n_W.reshape(*shape, 3),
            d.reshape(shape),
            v.reshape(*shape, 3),
            a.reshape(*shape, 3),
        )
