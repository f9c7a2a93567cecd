"""Contact geometry: nearest surface points, outward normals, signed distances, and the motion
of the surface's material point, vectorised over all frames × candidate points.

Sign convention, everywhere: signed distance is **positive outside** (separated), negative
inside (penetrating); the normal points out of the solid.
"""

from forcelabel.geometry.ground import GroundPlane
from forcelabel.geometry.mesh import TriangleMesh
from forcelabel.geometry.moving import MovingRigidMesh
from forcelabel.geometry.scene import Scene
from forcelabel.geometry.surface import SurfaceQuery
from forcelabel.geometry.voxels import VoxelGrid

__all__ = ["GroundPlane", "MovingRigidMesh", "Scene", "SurfaceQuery", "TriangleMesh", "VoxelGrid"]
