"""The scatter placements in USD: one ``PointInstancer`` under ``/Island/Scatter`` with a placeholder prototype per species.

Imported only when the ``usd`` format runs with ``usd_scatter`` (it imports pxr). The placements
are :func:`exporters.scatterpoints.scatter_points`, the same rows as ``NAME.scatter.csv``: instance
``i`` is CSV row ``i``. Layout::

    /Island/Scatter                      Scope
    /Island/Scatter/Instances            PointInstancer: positions, orientations (quath), scales,
                                         protoIndices, ids (the CSV row), primvars:biome, primvars:cell
    /Island/Scatter/Instances/Prototypes/SPECIES   Mesh, the placeholder, with displayColor

Prototypes live beneath the instancer, so they are drawn only through it. Never in usdz: AR
viewers (ARKit's rules) do not support PointInstancer, so the usdz keeps the terrain alone.
"""
from __future__ import annotations

import numpy as np
from pxr import Gf, Sdf, Usd, UsdGeom, Vt

from ._usdgeometry import ROOT, _stage_points
from .mesh.colors import srgb_to_linear

__all__ = ["SCATTER", "INSTANCER", "author_scatter"]

SCATTER = ROOT + "/Scatter"
INSTANCER = SCATTER + "/Instances"


def author_scatter(stage: Usd.Stage, island, options) -> None:
    """Define the scatter instancer and its prototypes on ``stage`` (in its up axis)."""
    from islandkit.biomes import hex_to_rgb

    from .scatter import placeholder
    from .scatterpoints import scatter_points

    placements = scatter_points(island, options)
    up = options.up_axis
    UsdGeom.Scope.Define(stage, SCATTER)
    inst = UsdGeom.PointInstancer.Define(stage, INSTANCER)
    UsdGeom.Scope.Define(stage, INSTANCER + "/Prototypes")
    targets = []
    for sp in placements.species:
        v, f = placeholder(sp)
        mesh = UsdGeom.Mesh.Define(stage, f"{INSTANCER}/Prototypes/{sp.name}")
        # Placeholder vertices are +Z up (the placements' frame); the glTF frame is (x, z, -y).
        gl = np.column_stack([v[:, 0], v[:, 2], -v[:, 1]])
        mesh.CreatePointsAttr(Vt.Vec3fArray.FromNumpy(_stage_points(gl, up).astype(np.float32)))
        mesh.CreateFaceVertexCountsAttr(Vt.IntArray.FromNumpy(np.full(len(f), 3, dtype=np.int32)))
        mesh.CreateFaceVertexIndicesAttr(Vt.IntArray.FromNumpy(f.reshape(-1).astype(np.int32)))
        mesh.CreateOrientationAttr(UsdGeom.Tokens.rightHanded)
        mesh.CreateSubdivisionSchemeAttr(UsdGeom.Tokens.none)
        mesh.CreateExtentAttr(UsdGeom.Boundable.ComputeExtentFromPlugins(mesh, Usd.TimeCode.Default()))
        rgb = srgb_to_linear(np.array(hex_to_rgb(sp.color)) / 255.0)
        mesh.CreateDisplayColorAttr(Vt.Vec3fArray([Gf.Vec3f(*(float(c) for c in rgb))]))
        targets.append(mesh.GetPath())
    inst.CreatePrototypesRel().SetTargets(targets)
    xyz = placements.xyz
    gl = np.column_stack([xyz[:, 0], xyz[:, 2], -xyz[:, 1]])
    inst.CreatePositionsAttr(Vt.Vec3fArray.FromNumpy(_stage_points(gl, up).astype(np.float32)))
    half = np.radians(placements.yaw) / 2.0
    # A turn of yaw about the stage's up axis (counter-clockwise seen from above in both frames).
    q = np.zeros((len(half), 4))  # (w, x, y, z): GfQuath's real part first
    q[:, 0] = np.cos(half)
    q[:, 2 if up == "Y" else 3] = np.sin(half)
    inst.CreateOrientationsAttr(Vt.QuathArray.FromNumpy(q.astype(np.float16)))
    inst.CreateScalesAttr(Vt.Vec3fArray.FromNumpy(np.repeat(placements.scale[:, None], 3, axis=1).astype(np.float32)))
    inst.CreateProtoIndicesAttr(Vt.IntArray.FromNumpy(placements.species_index.astype(np.int32)))
    inst.CreateIdsAttr(Vt.Int64Array.FromNumpy(np.arange(len(placements), dtype=np.int64)))
    pv = UsdGeom.PrimvarsAPI(inst)
    pv.CreatePrimvar("biome", Sdf.ValueTypeNames.IntArray, UsdGeom.Tokens.vertex).Set(
        Vt.IntArray.FromNumpy(placements.biome.astype(np.int32)))
    pv.CreatePrimvar("cell", Sdf.ValueTypeNames.IntArray, UsdGeom.Tokens.vertex).Set(
        Vt.IntArray.FromNumpy(placements.cell.astype(np.int32)))
    extent = inst.ComputeExtentAtTime(Usd.TimeCode.Default(), Usd.TimeCode.Default())
    if extent:
        inst.CreateExtentAttr(extent)
