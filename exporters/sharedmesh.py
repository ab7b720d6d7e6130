"""Kept for old import paths: the shared-vertex mesh is :mod:`exporters.mesh.shared`."""
from .mesh.shared import SharedMesh, build_shared_mesh

__all__ = ["SharedMesh", "build_shared_mesh"]
