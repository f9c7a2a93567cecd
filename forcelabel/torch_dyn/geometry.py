"""The contact law's inputs in PyTorch: surfaces, nearest points, normals and relative motion.

The torch twin of :mod:`forcelabel.contact_geometry` and the surfaces of
:mod:`forcelabel.geometry`, differentiable in the query points (and in the object's pose and
motion), batched over any leading shape, float32 or float64, any device (buffers follow
``.to(device, dtype)``).

Frames and units: world W (z up) and, for the moving object, its own frame O; metres,
seconds, radians. Shapes: query points ``(*S, 3)`` give answers with leading shape ``S``
(e.g. ``(B, T, C)``).

Surfaces
--------
:class:`GroundPlane`
    ``z = z_m``: exact, the same arithmetic as :class:`forcelabel.geometry.ground.GroundPlane`
    (equal to the last bit in float64).
:class:`SignedDistanceGrid`
    Any other static surface — a scene mesh (:class:`~forcelabel.geometry.mesh.TriangleMesh`),
    a voxel grid (:class:`~forcelabel.geometry.voxels.VoxelGrid`), the object's mesh in its own
    frame — as its signed distance ``d`` (m, positive outside) **sampled once, at
    construction, by the repo's own geometry code** (``surface.query(nodes)`` in NumPy) on the
    regular nodes ``origin + h·(i, j, k)`` of a box around it, and interpolated trilinearly.
    The gradient ``∇d`` is the analytic derivative of that interpolant (continuous inside a
    cell, and what autograd gives for ``d``); the outward normal is ``n = ∇d/‖∇d‖`` and the
    nearest point ``x = p − d n`` (one projection step, as the exact SDF gives it).
:class:`MovingSurface`
    The object's grid in O moved by a :class:`RigidMotion` per frame (the
    :class:`~forcelabel.geometry.moving.MovingRigidMesh` convention
    ``p_W = s R_WO p_O + t``): ``d_W = s d_O``, ``n_W = R n_O``, and the surface's
    material-point velocity and acceleration at ``x``, ``v + ω × r``,
    ``a + ω̇ × r + ω × (ω × r)``, ``r = x − t``.
:class:`StaticScene`
    Several static surfaces answered as one (nearest ``|d|``, first listed on ties, as
    :class:`forcelabel.geometry.scene.Scene`), moved up as a whole by the labeller's ground
    calibration ``ground_offset_m`` (:meth:`forcelabel.geometry.scene.Scene.shifted`,
    :func:`forcelabel.contact_geometry.planted_ground_height_m`), taken here as a given
    constant (a label store records it in meta ``ground_offset_m``).

Interpolation error of a grid (spacing ``h``)
---------------------------------------------
Trilinear interpolation reproduces a linear field exactly, so wherever the eight nodes of a
point's cell lie in one linear piece of the exact SDF (outside over a flat face, or inside
nearer that face than any other), ``d``, ``n`` and ``x`` are exact to rounding. Near a convex
edge or vertex (outside) the SDF is the distance to it, and its interpolant is too large by
at most 0.146 h (edge) and 0.259 h (vertex, in the cell with the vertex at a node); the
normal there turns early, by up to tens of degrees within a cell or two of the edge (the
gradient of a trilinear interpolant is continuous across cell faces only in value). Inside
a solid the SDF has kinks on its medial surfaces; in a cell across one, ``d`` is still
within about h/4 but ``n`` blends the two faces' normals and ``x = p − d n`` can be off by
a few h. Measured on a 20 cm cube (h = 1 cm, scale 1.3, moving; 12,000 points within 3 cm
of its surface; ``tests/test_torch_contact.py`` asserts the bounds in brackets), in units
of the scaled spacing: 83 % of the points exact to 1e-12; outside ``|d − d*|`` ≤ 0.23 h
[0.27 h], ``|x − x*|`` ≤ 0.61 h [0.65 h], normal ≤ 14° at ≥ 2 h from an edge [20°] (39°
within one cell); inside ``|d − d*|`` ≤ 0.25 h [0.4 h], normal up to 48° and ``x`` 2.1 h
off at medial planes. The material velocity ``v + ω × r`` inherits ``ω × (x − x*)``. A
voxel grid's own field is a C² cubic B-spline of its voxel size ``h_v``; sampled at
``h = h_v/2`` its interpolant is within 0.073 ``h_v`` of it [0.1 ``h_v``], the normal within
8.8° at the 99th percentile [10°] (at the field's rounded block edges), and on a floor away
from other features within 0.004 ``h_v`` and 1.5°. Halving ``h`` quarters the smooth part
of the error and halves the kink part.

Beyond the sampled box (the surface's bounding box grown by ``margin_m``, default 5 cm, wider
than the law's reach ≈ 3.3 cm, :func:`forcelabel.contact_law.law_linear_form`),
``d(p) = d(c) + ‖p − c‖`` at the clamp ``c`` of ``p`` into the box (an upper bound, as
:class:`~forcelabel.geometry.voxels.VoxelGrid`'s ``outside="free"``): finite, positive, and
far enough for the law to give no force. (A voxel scene extruded beyond its own grid,
``outside="nearest"``, is only reproduced within the margin.)

Cost: building samples every node once through the NumPy surface (a mesh: ~14 µs a node
with fcl; the tests' 20 cm cube at h = 1 cm with its 5 cm margin, 29,791 nodes, 0.4 s; their
40 × 40 × 20 cm step, 80,631 nodes, 1.9 s; a room of 6 × 6 × 3 m at 2 cm would be 13.5 M
nodes, about 3 minutes and 108 MB in float64, 54 MB in float32); a query is one 8-tap
gather per point.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import numpy as np
import torch
from torch import nn

__all__ = [
    "ContactInputs",
    "GroundPlane",
    "MovingSurface",
    "RigidMotion",
    "SignedDistanceGrid",
    "StaticScene",
    "SurfaceHit",
    "hand_contact_inputs",
    "material_point_motion",
    "object_scene_inputs",
    "scene_contact_inputs",
]

NORMAL_EPS = 1e-9
"""Regulariser of ``‖∇d‖`` in ``n = ∇d/‖∇d‖`` (dimensionless; ‖∇d‖ ≈ 1 for an SDF): never NaN,
and a unit normal to 5e-19 wherever ‖∇d‖ is of order 1."""
OUTSIDE_EPS_M = 1e-9
"""Regulariser of ``‖p − c‖`` beyond a grid's box, m (a finite derivative on the box)."""
DEFAULT_MARGIN_M = 0.05
"""Default margin of a grid's box around its surface, m (> the law's reach, ≈ 3.3 cm)."""


@dataclass(frozen=True)
class SurfaceHit:
    """The torch twin of :class:`forcelabel.geometry.surface.SurfaceQuery`.

    Attributes
    ----------
    x_W : (*S, 3) m, nearest surface point, world.
    n_W : (*S, 3) outward unit normal at ``x_W``, world.
    signed_distance_m : (*S,) m, positive outside.
    v_W : (*S, 3) m/s, velocity of the surface's material point at ``x_W`` (0 for static).
    a_W : (*S, 3) m/s², its acceleration (0 for static).
    """

    x_W: torch.Tensor
    n_W: torch.Tensor
    signed_distance_m: torch.Tensor
    v_W: torch.Tensor
    a_W: torch.Tensor

    @classmethod
    def static(cls, x_W, n_W, signed_distance_m) -> SurfaceHit:
        zeros = torch.zeros_like(x_W)
        return cls(x_W, n_W, signed_distance_m, zeros, zeros)

    def translated(self, offset_W: torch.Tensor) -> SurfaceHit:
        """The answer of the surface moved by ``offset_W`` (3,) m for points moved likewise
        (:class:`forcelabel.geometry.scene.Translated`): only ``x_W`` moves."""
        return dataclasses.replace(self, x_W=self.x_W + offset_W)

    @staticmethod
    def select(hits: list[SurfaceHit], index: torch.Tensor) -> SurfaceHit:
        """Per point, the answer of surface ``index[...]`` (*S,) among ``hits``."""

        def pick(name: str) -> torch.Tensor:
            stacked = torch.stack(
                torch.broadcast_tensors(*(getattr(h, name) for h in hits))
            )  # (K, *S, ...)
            idx = index.reshape(1, *index.shape, *([1] * (stacked.ndim - 1 - index.ndim)))
            idx = idx.expand(1, *stacked.shape[1:])
            return torch.take_along_dim(stacked, idx, dim=0)[0]

        names = ("x_W", "n_W", "signed_distance_m", "v_W", "a_W")
        return SurfaceHit(*(pick(n) for n in names))


def _unit(g: torch.Tensor) -> torch.Tensor:
    """``g / sqrt(‖g‖² + NORMAL_EPS²)`` along the last axis."""
    return g / torch.sqrt((g * g).sum(-1, keepdim=True) + NORMAL_EPS**2)


def _project(points, distance, gradient) -> SurfaceHit:
    """Static answer from a signed distance ``d`` (*S,) m and its gradient (*S, 3): the normal
    ``n = ∇d/‖∇d‖`` and the nearest point ``x = p − d n``."""
    n = _unit(gradient)
    return SurfaceHit.static(points - distance.unsqueeze(-1) * n, n, distance)


# ---------------------------------------------------------------------------------------------
# surfaces
# ---------------------------------------------------------------------------------------------


class GroundPlane(nn.Module):
    """The plane ``z = z_m`` (world), solid below: exact (see the module docstring).

    Parameters
    ----------
    z_m : float, m, height of the plane in world.
    """

    def __init__(self, z_m: float = 0.0):
        super().__init__()
        if not math.isfinite(z_m):
            raise ValueError(f"z_m must be finite, got {z_m}")
        self.register_buffer("z_m", torch.tensor(float(z_m), dtype=torch.float64))

    def forward(self, points_W: torch.Tensor, dz_m: torch.Tensor | None = None) -> SurfaceHit:
        """``points_W`` (*S, 3) m → ``x_W`` the vertical projection, ``n_W = +z``,
        ``signed_distance_m = z − z_m``, zero motion; with ``dz_m`` (0-d, m) the plane at
        ``z_m + dz_m`` (the arithmetic of :meth:`forcelabel.geometry.scene.Scene.shifted`)."""
        z = self.z_m if dz_m is None else self.z_m + dz_m
        z = z.to(points_W.dtype)
        height = points_W[..., 2] - z
        x = torch.cat([points_W[..., :2], torch.broadcast_to(z, height.shape)[..., None]], -1)
        n = torch.zeros_like(points_W)
        n[..., 2] = 1.0
        return SurfaceHit.static(x, n, height)


class SignedDistanceGrid(nn.Module):
    """A static surface as its signed distance sampled on a regular grid, interpolated
    trilinearly (see the module docstring for the error), in the surface's own frame.

    Parameters
    ----------
    values_m : (Nx, Ny, Nz) m, signed distance at the nodes ``origin + h·(i, j, k)``, positive
        outside (each ≥ 2).
    origin_m : (3,) m, the node ``(0, 0, 0)``.
    spacing_m : float, m, the node spacing ``h``.

    Buffers: ``values_m``, ``origin_m``, ``spacing_m`` (floating: follow ``.to(dtype)``) and
    ``sizes`` (3,) int64.
    """

    def __init__(self, values_m: np.ndarray, origin_m: np.ndarray, spacing_m: float):
        super().__init__()
        values = np.asarray(values_m, dtype=np.float64)
        if values.ndim != 3 or min(values.shape) < 2:
            raise ValueError(f"values_m must be (Nx, Ny, Nz) with every N >= 2, got {values.shape}")
        if not np.all(np.isfinite(values)):
            raise ValueError("values_m has non-finite entries")
        origin = np.asarray(origin_m, dtype=np.float64)
        if origin.shape != (3,) or not np.all(np.isfinite(origin)):
            raise ValueError(f"origin_m must be a finite (3,) vector, got {origin_m!r}")
        if not (math.isfinite(spacing_m) and spacing_m > 0):
            raise ValueError(f"spacing_m must be finite and > 0, got {spacing_m}")
        self.register_buffer("values_m", torch.from_numpy(values.copy()))
        self.register_buffer("origin_m", torch.from_numpy(origin.copy()))
        self.register_buffer("spacing_m", torch.tensor(float(spacing_m), dtype=torch.float64))
        self.register_buffer("sizes", torch.tensor(values.shape, dtype=torch.int64))

    @classmethod
    def sample(
        cls, surface, lo_m: np.ndarray, hi_m: np.ndarray, spacing_m: float
    ) -> SignedDistanceGrid:
        """Sample ``surface`` (anything with ``query(points (*S, 3)) -> SurfaceQuery`` in its
        own frame: a :class:`~forcelabel.geometry.mesh.TriangleMesh`, a
        :class:`~forcelabel.geometry.voxels.VoxelGrid`, …) on the nodes from ``lo_m`` (3,) m
        with spacing ``spacing_m`` up to at least ``hi_m`` (3,) m."""
        lo = np.asarray(lo_m, dtype=np.float64)
        hi = np.asarray(hi_m, dtype=np.float64)
        counts = np.maximum(np.ceil((hi - lo) / spacing_m - 1e-9).astype(int) + 1, 2)
        axes = [lo[i] + spacing_m * np.arange(counts[i]) for i in range(3)]
        nodes = np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1)
        values = np.asarray(surface.query(nodes.reshape(-1, 3)).signed_distance_m)
        return cls(values.reshape(*counts), lo, spacing_m)

    @classmethod
    def around(
        cls, surface, spacing_m: float = 0.01, margin_m: float = DEFAULT_MARGIN_M
    ) -> SignedDistanceGrid:
        """The grid of a :class:`~forcelabel.geometry.mesh.TriangleMesh` (its vertices' box)
        or a :class:`~forcelabel.geometry.voxels.VoxelGrid` (its grid box), grown by
        ``margin_m`` m on every side, at spacing ``spacing_m`` m."""
        if hasattr(surface, "vertices_m"):
            box = np.stack([surface.vertices_m.min(0), surface.vertices_m.max(0)])
        elif hasattr(surface, "bounds_m"):
            box = np.asarray(surface.bounds_m)
        else:
            raise TypeError(f"cannot bound {surface!r}: give lo_m, hi_m to sample()")
        return cls.sample(surface, box[0] - margin_m, box[1] + margin_m, spacing_m)

    def distance_and_gradient(self, points: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """Interpolated signed distance (*S,) m and its gradient (*S, 3) (m/m) at ``points``
        (*S, 3) m, the grid's frame; beyond the box, the upper bound of the module docstring."""
        dtype = points.dtype
        h = self.spacing_m.to(dtype)
        values = self.values_m.to(dtype)
        top = (self.sizes - 1).to(dtype)
        u = (points - self.origin_m.to(dtype)) / h  # continuous node index
        c = torch.minimum(torch.clamp(u, min=0.0), top)
        i0 = torch.minimum(torch.floor(c), top - 1.0).detach()
        t = c - i0
        i0 = i0.long()
        ny, nz = int(self.sizes[1]), int(self.sizes[2])
        base = (i0[..., 0] * ny + i0[..., 1]) * nz + i0[..., 2]  # (*S,)
        offsets = torch.tensor(
            [(a * ny + b) * nz + e for a in (0, 1) for b in (0, 1) for e in (0, 1)],
            device=points.device,
        )
        corners = values.reshape(-1)[base.unsqueeze(-1) + offsets].reshape(*base.shape, 2, 2, 2)
        tx, ty, tz = t[..., 0, None], t[..., 1, None], t[..., 2, None]
        cz = corners[..., 0] * (1.0 - tz[..., None]) + corners[..., 1] * tz[..., None]
        dz = corners[..., 1] - corners[..., 0]  # ∂/∂tz, (*S, 2, 2)
        cyz = cz[..., 0] * (1.0 - ty) + cz[..., 1] * ty  # (*S, 2)
        dy = cz[..., 1] - cz[..., 0]
        dzy = dz[..., 0] * (1.0 - ty) + dz[..., 1] * ty

        def along_x(f):
            return f[..., 0] * (1.0 - tx[..., 0]) + f[..., 1] * tx[..., 0]

        distance = along_x(cyz)
        gradient = torch.stack([cyz[..., 1] - cyz[..., 0], along_x(dy), along_x(dzy)], -1) / h
        delta = (u - c) * h  # m, nonzero only beyond the box
        outside = delta != 0.0
        reach = torch.sqrt((delta * delta).sum(-1, keepdim=True) + OUTSIDE_EPS_M**2)
        distance = distance + reach[..., 0] - OUTSIDE_EPS_M
        gradient = torch.where(outside, delta / reach, gradient)
        return distance, gradient

    def forward(self, points: torch.Tensor) -> SurfaceHit:
        """Nearest point ``x = p − d n``, normal ``n = ∇d/‖∇d‖`` and ``d`` of each point
        (*S, 3) m in the grid's frame; a static answer (zero motion)."""
        return _project(points, *self.distance_and_gradient(points))


def _static_surface(surface, spacing_m: float, margin_m: float) -> nn.Module:
    """The torch surface of one NumPy static surface (not :class:`Translated`)."""
    from forcelabel.geometry.ground import GroundPlane as NumpyGround

    if isinstance(surface, NumpyGround):
        return GroundPlane(surface.z_m)
    if isinstance(surface, nn.Module):
        return surface
    return SignedDistanceGrid.around(surface, spacing_m, margin_m)


class StaticScene(nn.Module):
    """Static surfaces in world W answered as one, like :class:`forcelabel.geometry.scene.Scene`
    (nearest ``|d|``, first listed on ties), the whole scene moved up by ``ground_offset_m``.

    Parameters
    ----------
    surfaces : torch surfaces (:class:`GroundPlane`, :class:`SignedDistanceGrid` in W, …).
    translations_m : (K, 3) m, world: each surface's own rigid translation (a
        :class:`forcelabel.geometry.scene.Translated`); default zeros.
    ground_offset_m : float, m: the labeller's ground calibration, added to every surface's
        height (:meth:`forcelabel.geometry.scene.Scene.shifted`): a :class:`GroundPlane`
        moves to ``z_m + ground_offset_m``, every other surface is translated.
    """

    def __init__(self, surfaces, translations_m=None, ground_offset_m: float = 0.0):
        super().__init__()
        self.surfaces = nn.ModuleList(surfaces)
        if len(self.surfaces) == 0:
            raise ValueError("the scene has no surface (no ground plane, mesh or voxel grid)")
        K = len(self.surfaces)
        shift = np.zeros((K, 3)) if translations_m is None else np.asarray(translations_m, float)
        if shift.shape != (K, 3) or not np.all(np.isfinite(shift)):
            raise ValueError(f"translations_m must be finite ({K}, 3), got {shift.shape}")
        shift = shift.copy()
        shift[:, 2] += float(ground_offset_m)
        self.register_buffer("translations_m", torch.from_numpy(shift))

    @classmethod
    def from_scene(
        cls,
        scene,
        ground_offset_m: float = 0.0,
        spacing_m: float = 0.01,
        margin_m: float = DEFAULT_MARGIN_M,
    ) -> StaticScene:
        """The torch scene of a :class:`forcelabel.geometry.scene.Scene` (already shifted or
        not) moved up by a further ``ground_offset_m`` m; every mesh and voxel grid sampled
        once at ``spacing_m`` within ``margin_m`` of it (:meth:`SignedDistanceGrid.around`)."""
        from forcelabel.geometry.scene import Translated

        surfaces, shifts = [], []
        for s in scene.surfaces:
            offset = np.zeros(3)
            if isinstance(s, Translated):
                s, offset = s.surface, s.offset_m
            surfaces.append(_static_surface(s, spacing_m, margin_m))
            shifts.append(offset)
        return cls(surfaces, np.array(shifts), ground_offset_m)

    @classmethod
    def from_sequence(
        cls,
        seq,
        ground_offset_m: float = 0.0,
        spacing_m: float = 0.01,
        margin_m: float = DEFAULT_MARGIN_M,
    ) -> StaticScene:
        """The scene of a :class:`forcelabel.sequence.Sequence`
        (:meth:`forcelabel.geometry.scene.Scene.from_sequence`) at the ground calibration
        ``ground_offset_m`` m (a label store's meta ``ground_offset_m``)."""
        from forcelabel.geometry.scene import Scene

        return cls.from_scene(Scene.from_sequence(seq), ground_offset_m, spacing_m, margin_m)

    def forward(self, points_W: torch.Tensor) -> SurfaceHit:
        """The nearest surface's answer for each point (*S, 3) m, world."""
        hits = []
        for k, surface in enumerate(self.surfaces):
            shift = self.translations_m[k].to(points_W.dtype)
            if isinstance(surface, GroundPlane):  # z_m + dz: Scene.shifted's arithmetic
                hits.append(surface(points_W, self.translations_m[k, 2]))
            else:
                hits.append(surface(points_W - shift).translated(shift))
        if len(hits) == 1:
            return hits[0]
        gap = torch.stack(torch.broadcast_tensors(*(h.signed_distance_m.abs() for h in hits)))
        return SurfaceHit.select(hits, torch.argmin(gap, dim=0))


# ---------------------------------------------------------------------------------------------
# the moving object
# ---------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class RigidMotion:
    """Pose and motion of a rigid, uniformly scaled object for frames of leading shape ``F``
    (e.g. ``(B, T)``); the convention of :class:`forcelabel.geometry.moving.MovingRigidMesh`.

    Attributes
    ----------
    rot : (*F, 3, 3) ``R_WO``, object axes to world.
    trans_m : (*F, 3) m, world position of the object frame's origin.
    scale : (*F,) uniform scale (> 0; its rate is ignored in the velocities).
    v_W : (*F, 3) m/s, origin velocity. w_W : (*F, 3) rad/s, angular velocity, world axes.
    a_W : (*F, 3) m/s², origin acceleration. dw_W : (*F, 3) rad/s², angular acceleration.
    """

    rot: torch.Tensor
    trans_m: torch.Tensor
    scale: torch.Tensor
    v_W: torch.Tensor
    w_W: torch.Tensor
    a_W: torch.Tensor
    dw_W: torch.Tensor

    @classmethod
    def from_moving_mesh(cls, moving, dtype=torch.float64, device=None) -> RigidMotion:
        """From a :class:`forcelabel.geometry.moving.MovingRigidMesh` (T frames)."""
        names = [f.name for f in dataclasses.fields(cls)]
        return cls(
            *(torch.as_tensor(getattr(moving, n), dtype=dtype, device=device) for n in names)
        )

    def material_motion(self, r_W: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """Velocity ``v + ω × r`` (*F, C, 3) m/s and acceleration ``a + ω̇ × r + ω × (ω × r)``
        (*F, C, 3) m/s² of the object's material points at ``r_W`` (*F, C, 3) m, world, from
        the object frame's origin."""
        w = self.w_W.unsqueeze(-2)
        v = self.v_W.unsqueeze(-2) + torch.linalg.cross(w, r_W)
        a = (
            self.a_W.unsqueeze(-2)
            + torch.linalg.cross(self.dw_W.unsqueeze(-2), r_W)
            + torch.linalg.cross(w, torch.linalg.cross(w, r_W))
        )
        return v, a


class MovingSurface(nn.Module):
    """The moving object's surface: a :class:`SignedDistanceGrid` in its frame O (unscaled, m)
    under a :class:`RigidMotion` (see the module docstring)."""

    def __init__(self, grid: SignedDistanceGrid):
        super().__init__()
        self.grid = grid

    @classmethod
    def from_mesh(
        cls, mesh, spacing_m: float = 0.01, margin_m: float = DEFAULT_MARGIN_M
    ) -> MovingSurface:
        """From the object's :class:`~forcelabel.geometry.mesh.TriangleMesh` in O (or
        ``(verts_m, faces)``), sampled at ``spacing_m`` within ``margin_m`` (both m, in O's
        unscaled units)."""
        if isinstance(mesh, tuple):
            from forcelabel.geometry.mesh import TriangleMesh

            mesh = TriangleMesh.cached(*mesh)
        return cls(SignedDistanceGrid.around(mesh, spacing_m, margin_m))

    def forward(self, points_W: torch.Tensor, motion: RigidMotion) -> SurfaceHit:
        """Nearest object point of each point ``points_W`` (*F, C, 3) m at its frame (the
        frames ``F`` of ``motion``), with the normal, ``d`` (``scale ×`` the one in O) and
        the motion of the object's material point at ``x``."""
        R, t, s = motion.rot.unsqueeze(-3), motion.trans_m.unsqueeze(-2), motion.scale
        p_O = ((points_W - t).unsqueeze(-2) @ R).squeeze(-2) / s[..., None, None]  # Rᵀ(p − t)/s
        hit = self.grid(p_O)
        r_W = s[..., None, None] * (R @ hit.x_W.unsqueeze(-1)).squeeze(-1)  # x_W − t
        n_W = (R @ hit.n_W.unsqueeze(-1)).squeeze(-1)
        v, a = motion.material_motion(r_W)
        return SurfaceHit(r_W + t, n_W, s[..., None] * hit.signed_distance_m, v, a)


def material_point_motion(
    motion: RigidMotion, points_O_m: torch.Tensor
) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    """World position, velocity and acceleration (*F, C, 3) of points fixed on the object
    (``points_O_m`` (C, 3) m, object frame **at scale**; ``r = R p_O``, ``p = t + r``): the
    twin of :func:`forcelabel.object_model.material_point_motion`."""
    r = (motion.rot.unsqueeze(-3) @ points_O_m.unsqueeze(-1)).squeeze(-1)
    v, a = motion.material_motion(r)
    return motion.trans_m.unsqueeze(-2) + r, v, a


# ---------------------------------------------------------------------------------------------
# the law's inputs
# ---------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class ContactInputs:
    """The law's inputs for C points, the torch twin of
    :class:`forcelabel.contact_geometry.ContactInputs` (without the Jacobians, which the body
    supplies). Leading shape ``(*F, C)``.

    Attributes
    ----------
    points_W : (*F, C, 3) m, the points. nearest_W : (*F, C, 3) m, their nearest points ``x``.
    p_rel_m : (*F, C, 3) m, ``p − x``. normal : (*F, C, 3) outward unit normals at ``x``.
    signed_distance_m : (*F, C) m, positive outside.
    v_rel_mps : (*F, C, 3) m/s, ``ṗ − ẋ``.
    friction_source : (*F, C, 3) m/s², the static-friction direction source ``s``.
    group : ``"scene"``, ``"hand"`` or ``"object_scene"``
        (:data:`forcelabel.contact_law.CONTACT_GROUPS`).
    """

    points_W: torch.Tensor
    nearest_W: torch.Tensor
    p_rel_m: torch.Tensor
    normal: torch.Tensor
    signed_distance_m: torch.Tensor
    v_rel_mps: torch.Tensor
    friction_source: torch.Tensor
    group: str = "scene"

    def forces(self, cfg, coeff: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """Forces (*F, C, 3) N on the points' body (the human; the object for the
        object–scene group) and signed normal components (*F, C) N for
        ``coeff`` (*F, C, 4) ``(κ, δ, ρ, μ)`` (:func:`forcelabel.torch_dyn.contact.forces`)."""
        from forcelabel.torch_dyn.contact import forces

        return forces(cfg, self, coeff)


def _against(p, p_dot, hit: SurfaceHit, source, group) -> ContactInputs:
    """The inputs of points ``p`` (m), ``ṗ`` (m/s) against a surface's answer ``hit``."""
    return ContactInputs(
        points_W=p,
        nearest_W=hit.x_W,
        p_rel_m=p - hit.x_W,
        normal=hit.n_W,
        signed_distance_m=hit.signed_distance_m,
        v_rel_mps=p_dot - hit.v_W,
        friction_source=torch.broadcast_to(source, p.shape),
        group=group,
    )


def scene_contact_inputs(
    scene: nn.Module,
    points_W: torch.Tensor,
    velocity_W: torch.Tensor,
    acceleration_W: torch.Tensor | None = None,
    body_source_mps2: torch.Tensor | None = None,
    source: str = "required_force",
) -> ContactInputs:
    """Inputs of the human–scene points against a static scene (:class:`StaticScene`,
    :class:`GroundPlane`, …), as :func:`forcelabel.contact_geometry.scene_contact_inputs`.

    Parameters
    ----------
    points_W, velocity_W, acceleration_W : (*F, C, 3) the points' ``p`` m, ``ṗ`` m/s, ``p̈``
        m/s², world (``p̈`` only for ``source="point_acceleration"``).
    body_source_mps2 : (*F, 3) m/s², the body's ``a_com − g`` (the root-force row of
        ``M q̈ + C + G`` over the body mass, :func:`forcelabel.contact_law.body_friction_source`;
        plus ``push / m`` where the labeller turns the friction towards a known push,
        :func:`forcelabel.contact_geometry.sliding_push_N`), for
        ``source="required_force"``.
    source : :attr:`forcelabel.contact_law.ContactLawConfig.scene_friction_source`.
    """
    hit = scene(points_W)
    if source == "required_force":
        if body_source_mps2 is None:
            raise ValueError('source "required_force" needs body_source_mps2 (a_com − g)')
        s = body_source_mps2.unsqueeze(-2)
    elif source == "point_acceleration":
        if acceleration_W is None:
            raise ValueError('source "point_acceleration" needs acceleration_W')
        s = acceleration_W - hit.a_W
    else:
        raise ValueError(f"unknown scene friction source {source!r}")
    return _against(points_W, velocity_W, hit, s, "scene")


def hand_contact_inputs(
    surface: MovingSurface,
    motion: RigidMotion,
    points_W: torch.Tensor,
    velocity_W: torch.Tensor,
    object_com_acc_W: torch.Tensor,
    gravity_W: torch.Tensor,
) -> ContactInputs:
    """Inputs of the hand–object points (``points_W``, ``velocity_W`` (*F, C, 3) m, m/s)
    against the moving object, as :func:`forcelabel.contact_geometry.hand_contact_inputs`:
    the friction source is ``−(a − g)`` of the object's COM (``object_com_acc_W`` (*F, 3)
    m/s², ``gravity_W`` (3,) m/s²; :func:`forcelabel.contact_law.object_friction_source`)."""
    s = -(object_com_acc_W - gravity_W).unsqueeze(-2)
    return _against(points_W, velocity_W, surface(points_W, motion), s, "hand")


def object_scene_inputs(
    motion: RigidMotion, points_O_m: torch.Tensor, scene: nn.Module
) -> ContactInputs:
    """Inputs of points fixed on the object (``points_O_m`` (C, 3) m, object frame at scale)
    against the static scene, as :func:`forcelabel.contact_geometry.object_scene_inputs`: the
    friction source is the point's acceleration relative to the surface, ``p̈ − ẍ``."""
    p, p_dot, p_ddot = material_point_motion(motion, points_O_m)
    hit = scene(p)
    return _against(p, p_dot, hit, p_ddot - hit.a_W, "object_scene")
