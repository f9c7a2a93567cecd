"""Signed distance field of a voxel occupancy grid (e.g. a TRUMANS scene), with a C² interpolant.

Frames and units: everything is in the world frame **W** the grid is given in, metres. The class
does not care which axis is up: occupancy axis ``k`` is world axis ``k`` (TRUMANS grids are y-up;
the adapter that converts them to our z-up world permutes the axes before building this class).

Index convention (TRUMANS, ``shared/spec/datasets/trumans.md`` §2; ``shared/spec/seq_npz.md``):
``occupancy[i, j, k]`` is the cell ``[origin + h·(i, j, k), origin + h·(i+1, j+1, k+1))``, so its
centre is ``origin + h·(i+½, j+½, k+½)`` and a point's cell is ``floor((p − origin)/h)``;
``True`` (or a non-zero integer) = occupied = solid.

Signed distance φ (positive outside, negative inside; the normal points out of the solid)
-----------------------------------------------------------------------------------------
1. The grid is padded by ``pad_voxels`` cells per side with the ``outside`` rule (below).
2. At every voxel centre, ``scipy.ndimage.distance_transform_edt`` gives the Euclidean distance
   ``D`` (in voxels) to the nearest centre of the *other* kind, and the surface is put half-way
   between an occupied and a free centre::

       free centre:      φ = +(D_to_nearest_occupied_centre − ½)·h
       occupied centre:  φ = −(D_to_nearest_free_centre − ½)·h

   A face between two cells is then exactly at φ = 0 and the field of a half-space (or of a box
   face, away from its edges) is exactly linear, φ = signed distance to the face. Beside a
   grid-aligned box's edges and corners the field is too large by at most (√3 − 1)·h/2 ≈ 0.37·h
   (distance to a corner *centre* minus h/2). Voxelising a shape by its cell centres moves each
   face by up to h/2, and a convex corner by up to (√3/2)·h; that is an error of the data.
3. The sampled field is smoothed by a Gaussian of ``smoothing_voxels`` (σ, default 0.5 voxel),
   which averages the voxel staircase of oblique and curved surfaces (normals, below). The EDT
   is computed ``⌈4σ⌉`` cells beyond the padding and cropped after smoothing, so no array-border
   rule distorts the padding (a half-space stays exactly linear there).
4. Thin features are kept: the spline coefficients of the centres whose interpolated φ would
   end up within 0.1 voxel of the wrong sign are pushed (locally, iterated ≤ 30 times) until
   every occupied centre has φ ≤ −0.1·h and every free centre φ ≥ +0.1·h. Without this the
   smoothing of steps 3 and 5 erases one-voxel rods and single voxels (φ at their centre
   +0.1…+0.6·h) and nearly erases one-voxel sheets (−0.02·h); with it ``φ(centre) < 0`` ⇔
   occupied, for every cell. Thick shapes are hardly touched (a box: its 8 corner cells, a
   15-voxel sphere: ~50 staircase tips, coefficient changes < 0.75 voxel); the TRUMANS-like
   benchmark scene (one-voxel table top and legs): 3,784 of 14.4 M. Near a corrected feature
   ‖∇φ‖ can reach ≈ 1.5–2 (the field is not 1-Lipschitz there). ``sign_violations`` counts
   centres that did not reach the margin (0 for real scenes; a 3-D checkerboard leaves some,
   with every sign still right).
5. φ between centres is the **approximating uniform cubic B-spline** of those samples (the
   samples are the coefficients, no prefilter): C² everywhere, exact for linear fields (a planar
   face's SDF is reproduced exactly), no ringing, and a further σ ≈ 0.58-voxel smoothing. (The
   interpolating alternatives ring on the staircase: the prefiltered B-spline of
   ``map_coordinates(order=3)`` and Catmull–Rom rotated sphere normals by up to 60°.) The
   gradient is the **analytic** derivative of that spline, exact to rounding (the tests check it
   against central differences of φ to 1e-7).

Measured accuracy (h = 0.02 m, 20,000 random points within ±0.15 m of the surface, defaults;
``tests/test_geometry_voxels.py`` asserts the bounds in brackets):

==============================  ==============  =========================  =====================
shape (voxelised by centres)    max |φ − SDF|   normal error               nearest x: max |SDF|
==============================  ==============  =========================  =====================
sphere r = 0.3 m, unaligned     0.50·h  [h]     p95 9°, p99 12°, max 24°   0.34·h  [h]
                                                [p95 12°, max 30°]
box, faces off the cell faces   0.76·h  [h]     ≤ 0.2° off edges  [5°]     0.55·h  [h]
L-prism, faces on cell faces    0.73·h  [h]     ≤ 3.3° off edges  [5°]     0.60·h  [h]
==============================  ==============  =========================  =====================

"Off edges": points where the analytic normal varies < 1° within ±3·h. The sphere's normal
error is the voxel staircase of a 15-voxel radius, largest within a voxel of the surface.
``smoothing_voxels=0``: sphere normals max 31° / p99 17°, |φ − SDF| ≤ 0.67·h. ``1.0``: sphere
max 16° / p99 8°, but rounder corners (|φ − SDF| up to 1.06·h box, 1.18·h L). The default
0.5 keeps every value error within one voxel with a margin.

Normal and nearest point
------------------------
``n = ∇φ/‖∇φ‖`` at the query point ``p`` (the gradient of the returned signed distance, which is
what a gradient-based solver differentiates; for an exact SDF it equals the normal at ``x``).
Where ``‖∇φ‖ < 1e-6`` (an exact symmetry point such as the centre of a single voxel, or a grid
with no surface at all) ``n`` falls back to ``(0, 0, 1)``; never NaN. The nearest point is the
first-order projection ``x₀ = p − φ(p)·n(p)``, refined up to ``refine_steps`` times (default 2)
by ``x ← x − φ(x)·n(x)`` on the interpolated field; a point stops once its step is < 0.1 mm
(points on flat faces stop after the first). Measured (points as above): without refinement
``x`` is within 0.5·h of the analytic sphere but up to 2.5·h (box) and 4.9·h (L) off the
surface for points on medial axes, where ``n(p)`` blends two faces' normals; one step: ≤ 1.4·h;
two: ≤ 0.60·h, with |φ(x)| ≤ 0.29·h (p99 0.014·h). Near edges ``x`` lies on the field's
slightly rounded zero set.

Outside the grid (``outside=``)
-------------------------------
The padded field is C² inside ``smooth_bounds_m`` = the grid box grown by ``(pad_voxels − 1.5)·h``
on every side (4.5·h = 9 cm by default). A point ``p`` beyond it is evaluated at its clamp
``c`` into that box and extended by the mode's rule:

- ``"nearest"`` (default): occupancy beyond the grid copies the nearest boundary cell (the scene
  is extruded outwards; exact inside the padding), and beyond the padding φ is extrapolated to
  first order, ``φ(p) = φ(c) + ∇φ(c)·(p − c)``, returned gradient ``∇φ(c)`` (C¹ across the box;
  the exact derivative adds ``∇²φ(c)·(p − c)``, neglected). For a TRUMANS scene this keeps a
  floor layer at the bottom of the grid solid below it (a point 30 cm below the grid gets
  φ = −32 cm, the depth below the floor layer's top, with the normal still pointing up),
  keeps walls at the grid border solid and leaves a free top (above the grid's 2 m) free.
  Exact wherever the extruded scene's nearest surface is planar across the box face (a floor,
  a wall); a first-order guess elsewhere.
- ``"free"``: empty space beyond the grid (an object's grid); ``φ(p) = φ(c) + ‖p − c‖`` (an
  upper bound of the distance that grows with it; C⁰ across the box, the gradient turns to
  ``(p − c)/‖p − c‖`` along the clamped axes).
- ``"occupied"``: TRUMANS' own rule (``occ_for_points[~in_bound] = True``): solid beyond the grid,
  ``φ(p) = φ(c) − ‖p − c‖``. Not the default: a hand above the grid's 2 m top would be "inside".

Every finite point gives finite values (tested 10⁶ m away). Non-finite points raise ValueError.

Cost (2-core x86 VM, numpy 2.4 / scipy 1.17, one thread; ``benchmarks/bench_voxels.py``)
-----------------------------------------------------------------------------------------
Construction of a TRUMANS-size 300×100×400 grid (h = 0.02 m): 6.3–8.4 s, of which the two EDTs
(on 316×116×416 cells) take ≈ 6.6 s and the smoothing and thin-feature passes ≈ 0.6 s; peak
resident memory ≈ 0.9 GB (transient float64 EDT output and int32 feature indices); the field
is stored as float32, 312×112×412 cells, 58 MB. A query of 12,000 points (φ, ∇φ, normal and
nearest point: two to three spline evaluations) takes ≈ 19 ms (≈ 0.62 M points/s/core; 1.7×
faster than SciPy's ``map_coordinates`` for the same spline with a central-difference gradient);
φ and ∇φ alone ≈ 8–11 ms (1.1–1.5 M points/s/core). Each spline evaluation is one 64-tap gather
and separable contractions over all points at once (in blocks of ``_CHUNK`` points to bound
scratch memory), with no Python loop over points.
"""

from __future__ import annotations

from numbers import Integral, Real

import numpy as np
from scipy import ndimage

from forcelabel.geometry.surface import SurfaceQuery

__all__ = ["OUTSIDE_MODES", "VoxelGrid"]

OUTSIDE_MODES = ("nearest", "free", "occupied")

# Points interpolated per vectorised block: 64 float64 taps each → 17 MB of scratch per block.
_CHUNK = 32_768
# ‖∇φ‖ below this (φ is 1-Lipschitz, so ‖∇φ‖ ≈ 1 except at medial axes) → fallback normal.
_GRAD_EPS = 1e-6
_FALLBACK_NORMAL = np.array([0.0, 0.0, 1.0])
_GAUSS_TRUNCATE = 4.0  # Gaussian kernel radius, in σ
# Nearest-point refinement stops for a point once its step is below this (m).
_REFINE_TOL_M = 1e-4
# (4, 4, 4) tap offsets of one cubic B-spline stencil, as strides into the flattened field.
_TAPS = np.arange(4)


def _bspline_weights(t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Uniform cubic B-spline weights of taps ``i0−1 … i0+2`` and their d/dt, for ``t ∈ [0, 1]``.

    ``t`` : (M, 3) fractional index coordinate; returns two (M, 3, 4) arrays.
    """
    s = 1.0 - t
    t2 = t * t
    t3 = t2 * t
    w = np.stack(
        [
            s * s * s / 6.0,
            (3.0 * t3 - 6.0 * t2 + 4.0) / 6.0,
            (-3.0 * t3 + 3.0 * t2 + 3.0 * t + 1.0) / 6.0,
            t3 / 6.0,
        ],
        axis=-1,
    )
    dw = np.stack(
        [-0.5 * s * s, 1.5 * t2 - 2.0 * t, -1.5 * t2 + t + 0.5, 0.5 * t2],
        axis=-1,
    )
    return w, dw


def _signed_field_voxels(occupied: np.ndarray) -> np.ndarray:
    """Signed distance at every voxel centre, in voxels, positive outside; (Nx, Ny, Nz) float32.

    Free centre: (distance to the nearest occupied centre) − ½; occupied centre:
    −((distance to the nearest free centre) − ½). A grid with no surface gets ± its diagonal.
    """
    field = np.zeros(occupied.shape, dtype=np.float32)
    n_occupied = int(np.count_nonzero(occupied))
    if n_occupied == 0 or n_occupied == occupied.size:
        cap = float(np.linalg.norm(occupied.shape))
        field.fill(cap if n_occupied == 0 else -cap)
        return field
    dist = ndimage.distance_transform_edt(occupied)  # occupied → nearest free, voxels
    dist -= 0.5
    np.negative(dist, out=dist)
    np.copyto(field, dist, where=occupied, casting="same_kind")
    del dist
    free = ~occupied
    dist = ndimage.distance_transform_edt(free)  # free → nearest occupied, voxels
    dist -= 0.5
    np.copyto(field, dist, where=free, casting="same_kind")
    return field


# Thin features: every voxel centre's interpolated φ is pushed at least this far (in voxels) to
# its own side. 0.1 voxel keeps one-voxel sheets, rods and single voxels solid, which the
# smoothing would otherwise erase, and touches only a handful of centres of thick shapes (a
# box's corner cells, a sphere's staircase tips), so their normals keep the smoothing's benefit.
_CENTRE_MARGIN = 0.1
_SIGN_ITERATIONS = 30
_SPLINE_AT_CENTRE = np.array([1.0, 4.0, 1.0]) / 6.0  # B-spline weights of taps −1, 0, +1 at t = 0


def _spline_at_centres(c: np.ndarray, flat_index: np.ndarray) -> np.ndarray:
    """Approximating-spline value at the sample points ``flat_index`` (K,) of ``c`` (3-D), with
    edge-clamped neighbours: Σ over the 3×3×3 stencil of ``c`` × (1, 4, 1)/6 ⊗ ⊗; (K,) float64."""
    shape = np.array(c.shape)
    ijk = np.stack(np.unravel_index(flat_index, c.shape), axis=-1)  # (K, 3)
    flat = c.reshape(-1)
    v = np.zeros(len(flat_index))
    for dx in (-1, 0, 1):
        for dy in (-1, 0, 1):
            for dz in (-1, 0, 1):
                nb = np.clip(ijk + (dx, dy, dz), 0, shape - 1)
                w = (
                    _SPLINE_AT_CENTRE[dx + 1]
                    * _SPLINE_AT_CENTRE[dy + 1]
                    * _SPLINE_AT_CENTRE[dz + 1]
                )
                v += w * flat[np.ravel_multi_index(nb.T, c.shape)]
    return v


def _neighbourhoods(flat_index: np.ndarray, shape: tuple[int, int, int]) -> np.ndarray:
    """Sorted unique flat indices of the 3×3×3 neighbourhoods of ``flat_index`` (K,)."""
    ijk = np.stack(np.unravel_index(flat_index, shape), axis=-1)
    off = np.stack(np.meshgrid(*([np.arange(-1, 2)] * 3), indexing="ij"), axis=-1).reshape(-1, 3)
    nb = np.clip(ijk[:, None, :] + off[None], 0, np.array(shape) - 1).reshape(-1, 3)
    return np.unique(np.ravel_multi_index(nb.T, shape))


def _enforce_centre_signs(c: np.ndarray, occupied: np.ndarray) -> int:
    """Adjust the spline coefficients ``c`` (voxels, in place) until the spline is ≤ −margin at
    every occupied centre and ≥ +margin at every free centre; returns how many still are not.

    One full separable pass finds the offending centres; then only their neighbourhoods are
    re-evaluated (a correction of ``c[i]`` changes the spline at the 27 centres around ``i``).
    """
    v = c
    for axis in range(3):
        v = ndimage.correlate1d(v, _SPLINE_AT_CENTRE, axis=axis, mode="nearest", output=np.float32)
    sign = np.where(occupied, np.float32(-1.0), np.float32(1.0))
    viol = np.flatnonzero(sign * v < _CENTRE_MARGIN)
    del v, sign
    if viol.size == 0:
        return 0
    occ_flat = occupied.reshape(-1)
    c_flat = c.reshape(-1)
    w_self = _SPLINE_AT_CENTRE[1] ** 3  # weight of a centre's own coefficient
    v_viol = _spline_at_centres(c, viol)
    for _ in range(_SIGN_ITERATIONS):
        s = np.where(occ_flat[viol], -1.0, 1.0)
        c_flat[viol] += ((s * _CENTRE_MARGIN - v_viol) / w_self).astype(np.float32)
        cand = _neighbourhoods(viol, c.shape)
        v_cand = _spline_at_centres(c, cand)
        bad = np.where(occ_flat[cand], -1.0, 1.0) * v_cand < _CENTRE_MARGIN * (1.0 - 1e-4)
        viol, v_viol = cand[bad], v_cand[bad]
        if viol.size == 0:
            return 0
    return int(viol.size)


def _normalise(g: np.ndarray) -> np.ndarray:
    """Unit vectors of ``g`` (M, 3); rows with ‖g‖ < ``_GRAD_EPS`` become ``_FALLBACK_NORMAL``."""
    norm = np.sqrt(np.einsum("mi,mi->m", g, g))
    ok = norm >= _GRAD_EPS
    n = np.divide(g, norm[:, None], out=np.zeros_like(g), where=ok[:, None])
    n[~ok] = _FALLBACK_NORMAL
    return n


class VoxelGrid:
    """Smooth signed distance field of an occupancy grid, static in world W.

    Parameters
    ----------
    occupancy : (Nx, Ny, Nz) bool (or integer, non-zero = occupied)
        ``occupancy[i, j, k]`` is the cell ``[origin + h·(i, j, k), origin + h·(i+1, j+1, k+1))``.
    origin_m : (3,) float, m, world W
        Position of voxel ``[0, 0, 0]``'s min corner.
    voxel_size_m : float, m
        Voxel edge ``h`` (> 0).
    outside : {"nearest", "free", "occupied"}
        What lies beyond the grid (see the module docstring); default ``"nearest"`` (extrude).
    pad_voxels : int
        Cells of padding per side (≥ 2); the field is C² up to ``(pad_voxels − 1.5)·h`` beyond the
        grid box. Default 6 (4.5·h: 9 cm at h = 2 cm).
    smoothing_voxels : float
        Gaussian σ, in voxels, applied to the sampled field before interpolation (≥ 0; default 0.5).
    refine_steps : int
        Most extra projection steps ``x ← x − φ(x)·n(x)`` for the nearest point (≥ 0; default 2;
        a point stops once its step is below 0.1 mm).

    Raises
    ------
    ValueError
        On a non-3-D or empty occupancy, a non-bool/integer dtype, an origin that is not a finite
        (3,) vector, a voxel size that is not a finite positive scalar, or bad options.
    """

    def __init__(
        self,
        occupancy: np.ndarray,
        origin_m: np.ndarray,
        voxel_size_m: float,
        *,
        outside: str = "nearest",
        pad_voxels: int = 6,
        smoothing_voxels: float = 0.5,
        refine_steps: int = 2,
    ) -> None:
        occ = np.asarray(occupancy)
        if occ.ndim != 3:
            raise ValueError(f"occupancy must be a 3-D (Nx, Ny, Nz) array, got shape {occ.shape}")
        if min(occ.shape) < 1:
            raise ValueError(f"occupancy must have at least one cell per axis, got {occ.shape}")
        if occ.dtype != np.bool_:
            if not np.issubdtype(occ.dtype, np.integer):
                raise ValueError(
                    f"occupancy must be bool or integer (non-zero = occupied), got {occ.dtype}"
                )
            occ = occ != 0
        origin = np.asarray(origin_m, dtype=float)
        if origin.shape != (3,) or not np.all(np.isfinite(origin)):
            raise ValueError(
                f"origin_m must be a finite (3,) position in metres, got shape {origin.shape}"
            )
        h = np.asarray(voxel_size_m)
        if h.ndim != 0 or not np.issubdtype(h.dtype, np.number) or np.iscomplexobj(h):
            raise ValueError(f"voxel_size_m must be a real scalar in metres, got {voxel_size_m!r}")
        h = float(h)
        if not (np.isfinite(h) and h > 0.0):
            raise ValueError(f"voxel_size_m must be finite and > 0 m, got {h}")
        if outside not in OUTSIDE_MODES:
            raise ValueError(f"outside must be one of {OUTSIDE_MODES}, got {outside!r}")
        if not isinstance(pad_voxels, Integral) or pad_voxels < 2:
            raise ValueError(f"pad_voxels must be an integer >= 2, got {pad_voxels!r}")
        if (
            not isinstance(smoothing_voxels, Real)
            or not np.isfinite(smoothing_voxels)
            or smoothing_voxels < 0
        ):
            raise ValueError(f"smoothing_voxels must be finite and >= 0, got {smoothing_voxels!r}")
        if not isinstance(refine_steps, Integral) or refine_steps < 0:
            raise ValueError(f"refine_steps must be an integer >= 0, got {refine_steps!r}")

        self._occupancy = occ.copy()
        self._occupancy.flags.writeable = False
        self._origin = origin.copy()
        self._origin.flags.writeable = False
        self._h = h
        self._outside = outside
        self._pad = int(pad_voxels)
        self._smoothing = float(smoothing_voxels)
        self._refine_steps = int(refine_steps)

        P = self._pad
        # The Gaussian reaches R cells; compute the EDT R cells further out and crop them after
        # smoothing, so that no array-border rule distorts the field inside the padding.
        R = int(_GAUSS_TRUNCATE * self._smoothing + 0.5) if self._smoothing > 0.0 else 0
        if outside == "nearest":
            padded = np.pad(occ, P + R, mode="edge")
        else:
            padded = np.pad(occ, P + R, mode="constant", constant_values=outside == "occupied")
        field = _signed_field_voxels(padded)
        if R > 0:
            field = ndimage.gaussian_filter(
                field,
                self._smoothing,
                mode="nearest",
                truncate=_GAUSS_TRUNCATE,
                output=np.float32,
            )
            crop = (slice(R, -R),) * 3
            field = np.ascontiguousarray(field[crop])
            padded = padded[crop]
        self._sign_violations = _enforce_centre_signs(field, padded)  # in place
        del padded
        field *= np.float32(h)  # voxels → m
        self._field = np.ascontiguousarray(field)  # (Nx+2P, Ny+2P, Nz+2P) float32, m
        self._field.flags.writeable = False
        self._field_flat = self._field.reshape(-1)
        npad = np.array(self._field.shape)
        self._strides = np.array([npad[1] * npad[2], npad[2], 1], dtype=np.int64)
        self._tap_offsets = (
            _TAPS[:, None, None] * self._strides[0]
            + _TAPS[None, :, None] * self._strides[1]
            + _TAPS[None, None, :] * self._strides[2]
        ).reshape(-1)  # (64,)
        # Continuous index u of a point: u = (p − origin)/h − ½ + P (u = i at padded centre i);
        # the spline is evaluated for u in [1, N_padded − 2], i.e. inside smooth_bounds_m.
        self._i0_max = npad - 3  # lowest tap i0 − 1 ≥ 0 and highest i0 + 2 ≤ N_padded − 1
        self._smooth_lo, self._smooth_hi = self.smooth_bounds_m

    # ---- properties ----------------------------------------------------------------------
    @property
    def occupancy(self) -> np.ndarray:
        """(Nx, Ny, Nz) bool, the (read-only) occupancy the field was built from."""
        return self._occupancy

    @property
    def shape(self) -> tuple[int, int, int]:
        """(Nx, Ny, Nz), cells per axis."""
        return self._occupancy.shape

    @property
    def origin_m(self) -> np.ndarray:
        """(3,) m, world W: min corner of voxel [0, 0, 0]."""
        return self._origin

    @property
    def voxel_size_m(self) -> float:
        """m, voxel edge h."""
        return self._h

    @property
    def outside(self) -> str:
        """The out-of-grid rule: "nearest", "free" or "occupied"."""
        return self._outside

    @property
    def pad_voxels(self) -> int:
        """P, cells of padding per side of the stored field."""
        return self._pad

    @property
    def bounds_m(self) -> np.ndarray:
        """(2, 3) m, world W: min and max corner of the grid box ``origin + [0, h·N]``."""
        return np.stack([self._origin, self._origin + self._h * np.array(self.shape)])

    @property
    def smooth_bounds_m(self) -> np.ndarray:
        """(2, 3) m, world W: the box within which the field is C² (grid box + (pad − 1.5)·h)."""
        margin = (self._pad - 1.5) * self._h
        b = self.bounds_m
        return np.stack([b[0] - margin, b[1] + margin])

    @property
    def sign_violations(self) -> int:
        """Voxel centres whose interpolated φ could not be pushed 0.1·h to their own side (0
        for any real scene; see the module docstring, step 4)."""
        return self._sign_violations

    @property
    def field_m(self) -> np.ndarray:
        """(Nx+2P, Ny+2P, Nz+2P) float32, m: the (smoothed) sampled field, i.e. the B-spline
        coefficients; entry ``[i, j, k]`` belongs to the centre of cell ``(i−P, j−P, k−P)``."""
        return self._field

    # ---- index convention ----------------------------------------------------------------
    def voxel_centres_m(self, index: np.ndarray) -> np.ndarray:
        """Centres of cells ``index`` (..., 3) int: ``origin + h·(index + ½)``, (..., 3) m, W."""
        return self._origin + self._h * (np.asarray(index, dtype=float) + 0.5)

    def voxel_index(self, points_W: np.ndarray) -> np.ndarray:
        """TRUMANS index ``floor((p − origin)/h)`` of each point, (*S, 3) int64 (may be out of
        range; see :meth:`occupied_at`)."""
        p = self._points(points_W)
        index = np.floor((p - self._origin) / self._h)
        return np.clip(index, -(2.0**62), 2.0**62).astype(np.int64)  # no overflow far away

    def occupied_at(self, points_W: np.ndarray) -> np.ndarray:
        """Raw occupancy of the cell containing each point (*S, 3) m, W → (*S,) bool, with the
        ``outside`` rule beyond the grid (nearest cell / False / True)."""
        idx = self.voxel_index(points_W)
        shape = np.array(self.shape)
        inside = np.all((idx >= 0) & (idx < shape), axis=-1)
        clamped = np.clip(idx, 0, shape - 1)
        occ = self._occupancy[clamped[..., 0], clamped[..., 1], clamped[..., 2]]
        if self._outside == "nearest":
            return occ
        return np.where(inside, occ, self._outside == "occupied")

    # ---- queries -------------------------------------------------------------------------
    def signed_distance(self, points_W: np.ndarray) -> np.ndarray:
        """φ of each point (*S, 3) m, W → (*S,) m, positive outside the solid."""
        return self.signed_distance_and_gradient(points_W)[0]

    def signed_distance_and_gradient(self, points_W: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """φ and its analytic gradient ∇φ at each point.

        Parameters
        ----------
        points_W : (*S, 3) m, world W.

        Returns
        -------
        phi_m : (*S,) m, signed distance, positive outside.
        grad_W : (*S, 3) dimensionless (m/m), world W; ‖∇φ‖ ≈ 1 except near medial axes.
        """
        p = self._points(points_W)
        lead = p.shape[:-1]
        phi, grad = self._phi_grad(p.reshape(-1, 3))
        return phi.reshape(lead), grad.reshape(*lead, 3)

    def query(self, points_W: np.ndarray) -> SurfaceQuery:
        """Nearest surface point, outward normal and signed distance of each point.

        Parameters
        ----------
        points_W : (*S, 3) m, world W.

        Returns
        -------
        SurfaceQuery with ``x_W`` (*S, 3) m (projection of ``p`` onto the zero set, refined
        ``refine_steps`` times), ``n_W`` (*S, 3) unit normal ``∇φ/‖∇φ‖`` at ``p``,
        ``signed_distance_m`` (*S,) m = φ(p), and zero velocity/acceleration (static).
        """
        p = self._points(points_W)
        lead = p.shape[:-1]
        flat = p.reshape(-1, 3)
        phi, grad = self._phi_grad(flat)
        n = _normalise(grad)
        x = flat - phi[:, None] * n
        active = np.arange(len(flat))
        for _ in range(self._refine_steps):
            phi_x, grad_x = self._phi_grad(x[active])
            x[active] -= phi_x[:, None] * _normalise(grad_x)
            active = active[np.abs(phi_x) > _REFINE_TOL_M]  # the rest moved < 0.1 mm
            if active.size == 0:
                break
        return SurfaceQuery.static(x.reshape(*lead, 3), n.reshape(*lead, 3), phi.reshape(lead))

    # ---- internals -----------------------------------------------------------------------
    @staticmethod
    def _points(points_W: np.ndarray) -> np.ndarray:
        p = np.asarray(points_W, dtype=float)
        if p.ndim < 1 or p.shape[-1] != 3:
            raise ValueError(f"points_W must have shape (..., 3), got {p.shape}")
        if not np.all(np.isfinite(p)):
            raise ValueError("points_W must be finite (got NaN or inf)")
        return p

    def _phi_grad(self, p: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """φ (M,) m and ∇φ (M, 3) at points p (M, 3) m, W, with the out-of-grid extension."""
        c = np.clip(p, self._smooth_lo, self._smooth_hi)  # (M, 3) m, clamp into the C² box
        d = p - c  # (M, 3) m, zero on unclamped axes
        uc = (c - self._origin) / self._h + (self._pad - 0.5)  # continuous padded index
        phi = np.zeros(len(p))
        grad_u = np.zeros((len(p), 3))
        for start in range(0, len(p), _CHUNK):
            sl = slice(start, start + _CHUNK)
            phi[sl], grad_u[sl] = self._spline(uc[sl])
        grad = grad_u / self._h
        clamped = d != 0.0
        if np.any(clamped):
            if self._outside == "nearest":  # first-order extrapolation, C¹ across the box
                phi = phi + np.einsum("mi,mi->m", grad, d)
            else:
                sign = 1.0 if self._outside == "free" else -1.0
                dist = np.hypot(np.hypot(d[:, 0], d[:, 1]), d[:, 2])
                far = dist > 0.0
                unit = np.divide(d, dist[:, None], out=np.zeros_like(d), where=far[:, None])
                phi = phi + sign * dist
                grad = np.where(clamped, sign * unit, grad)
        return phi, grad

    def _spline(self, u: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Cubic B-spline value (M,) m and d/du (M, 3) m/voxel at index coordinates u (M, 3),
        all within ``[1, N_padded − 2]`` (up to rounding)."""
        i0 = np.floor(u).astype(np.int64)
        np.clip(i0, 1, self._i0_max, out=i0)  # taps i0−1 … i0+2 in range
        t = u - i0
        w, dw = _bspline_weights(t)  # (M, 3, 4)
        base = (i0 - 1) @ self._strides  # (M,)
        taps = self._field_flat[base[:, None] + self._tap_offsets].astype(np.float64)
        c = taps.reshape(-1, 4, 4, 4)  # [m, x-tap, y-tap, z-tap]
        cz = np.einsum("mabc,mc->mab", c, w[:, 2])
        cdz = np.einsum("mabc,mc->mab", c, dw[:, 2])
        cyz = np.einsum("mab,mb->ma", cz, w[:, 1])
        cdyz = np.einsum("mab,mb->ma", cz, dw[:, 1])
        cydz = np.einsum("mab,mb->ma", cdz, w[:, 1])
        phi = np.einsum("ma,ma->m", cyz, w[:, 0])
        grad = np.stack(
            [
                np.einsum("ma,ma->m", cyz, dw[:, 0]),
                np.einsum("ma,ma->m", cdyz, w[:, 0]),
                np.einsum("ma,ma->m", cydz, w[:, 0]),
            ],
            axis=-1,
        )
        return phi, grad
