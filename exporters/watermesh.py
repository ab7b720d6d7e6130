"""Kept for old import paths: the river and lake meshes are :mod:`exporters.mesh.water`."""
from .mesh.water import WATER_ALPHA, WATER_COLOR, WATER_OFFSET, RiverCurve, WaterMesh, build_water

__all__ = ["WaterMesh", "RiverCurve", "build_water", "WATER_OFFSET", "WATER_COLOR", "WATER_ALPHA"]
