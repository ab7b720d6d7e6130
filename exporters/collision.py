"""Kept for old import paths: the collision mesh is :mod:`exporters.mesh.collision`."""
from .mesh.collision import MAX_SIDE, CollisionMesh, CollisionOptions, build_collision, grid_side, triangle_count

__all__ = ["CollisionOptions", "CollisionMesh", "build_collision", "grid_side", "triangle_count", "MAX_SIDE"]
