"""Contact geometry: nearest surface points, outward normals, signed distances, and the motion
of the surface's material point, vectorised over all frames × candidate points.

Sign convention, everywhere: signed distance is **positive outside** (separated), negative
inside (penetrating); the normal points out of the solid.
"""

from forcelabel.geometry.surface import SurfaceQuery

__all__ = ["SurfaceQuery"]
