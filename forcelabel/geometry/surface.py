"""The answer every surface gives for a set of query points.

Frames: all quantities in world axes (W), metres and seconds. Shapes: a query of points with
leading shape ``S`` (e.g. ``(T, C)`` frames × candidates) returns arrays with the same ``S``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class SurfaceQuery:
    """Nearest surface point of each query point, with its normal and motion.

    Attributes
    ----------
    x_W : (*S, 3) m, nearest surface point, world.
    n_W : (*S, 3) outward unit normal at ``x_W`` (continuous across edges/vertices as far as
        the surface allows; see each surface's docstring).
    signed_distance_m : (*S,) m, positive outside, negative inside.
    v_W : (*S, 3) m/s, velocity of the surface's material point at ``x_W`` (0 for static).
    a_W : (*S, 3) m/s², acceleration of that material point (0 for static).
    """

    x_W: np.ndarray
    n_W: np.ndarray
    signed_distance_m: np.ndarray
    v_W: np.ndarray
    a_W: np.ndarray

    @classmethod
    def static(
        cls, x_W: np.ndarray, n_W: np.ndarray, signed_distance_m: np.ndarray
    ) -> SurfaceQuery:
        """A query answer of a static surface (material point at rest)."""
        zeros = np.zeros_like(x_W)
        return cls(x_W, n_W, signed_distance_m, zeros, zeros.copy())

    @property
    def shape(self) -> tuple[int, ...]:
        return self.signed_distance_m.shape

    @staticmethod
    def select(queries: list[SurfaceQuery], index: np.ndarray) -> SurfaceQuery:
        """Per point, the answer of surface ``index[...]`` among ``queries`` (same shapes)."""

        def pick(name: str) -> np.ndarray:
            stacked = np.stack([getattr(q, name) for q in queries])  # (K, *S, ...)
            idx = index.reshape(1, *index.shape, *([1] * (stacked.ndim - 1 - index.ndim)))
            return np.take_along_axis(stacked, idx, axis=0)[0]

        return SurfaceQuery(*(pick(n) for n in ("x_W", "n_W", "signed_distance_m", "v_W", "a_W")))
