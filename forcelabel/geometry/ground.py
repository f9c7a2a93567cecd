"""The ground plane ``z = z0`` (world frame W, z up), a static surface."""

from __future__ import annotations

import math

import numpy as np

from forcelabel.geometry.surface import SurfaceQuery


class GroundPlane:
    """The horizontal plane ``z = z_m`` in world axes; the solid is the half-space below it.

    Parameters
    ----------
    z_m : float, m, height of the plane in world.
    """

    def __init__(self, z_m: float = 0.0):
        if not math.isfinite(z_m):
            raise ValueError(f"z_m must be finite, got {z_m}")
        self.z_m = float(z_m)

    def __repr__(self) -> str:
        return f"GroundPlane(z_m={self.z_m})"

    def query(self, points_W: np.ndarray) -> SurfaceQuery:
        """Nearest plane point, normal and signed distance of each point.

        Parameters
        ----------
        points_W : (*S, 3) m, world.

        Returns
        -------
        SurfaceQuery with leading shape ``S``: ``x_W`` the vertical projection onto the plane,
        ``n_W = +z``, ``signed_distance_m = z − z_m`` (positive above), zero motion.
        """
        p = np.asarray(points_W, dtype=np.float64)
        if p.ndim < 1 or p.shape[-1] != 3:
            raise ValueError(f"points_W must be (..., 3), got {p.shape}")
        x = p.copy()
        x[..., 2] = self.z_m
        n = np.zeros_like(p)
        n[..., 2] = 1.0
        return SurfaceQuery.static(x, n, p[..., 2] - self.z_m)
