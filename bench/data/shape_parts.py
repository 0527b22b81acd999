"""The mesh-building helpers of the procedural object families (`shapes`, `shapes_wide`):
uniform draws, manifold3d booleans, revolved profiles and placements, in metres.
"""

from __future__ import annotations

import numpy as np
import trimesh
from trimesh.creation import cylinder, revolve

_SECTIONS = 40
Rng = np.random.Generator


def _u(rng: Rng, lo: float, hi: float) -> float:
    return float(rng.uniform(lo, hi))


def _union(*meshes: trimesh.Trimesh) -> trimesh.Trimesh:
    return trimesh.boolean.union(list(meshes), engine="manifold")


def _diff(a: trimesh.Trimesh, *b: trimesh.Trimesh) -> trimesh.Trimesh:
    return trimesh.boolean.difference([a, *b], engine="manifold")


def _inter(*meshes: trimesh.Trimesh) -> trimesh.Trimesh:
    return trimesh.boolean.intersection(list(meshes), engine="manifold")


def _revolve(profile: list[tuple[float, float]]) -> trimesh.Trimesh:
    """Solid of revolution about z of a closed (r, z) polygon whose ends lie on the axis."""
    mesh = revolve(np.asarray(profile, dtype=float), sections=_SECTIONS)
    if mesh.volume < 0:
        mesh.invert()
    return mesh


def _at(mesh: trimesh.Trimesh, xyz: tuple[float, float, float], rot: np.ndarray | None = None):
    T = np.eye(4)
    if rot is not None:
        T[:3, :3] = rot
    T[:3, 3] = xyz
    mesh.apply_transform(T)
    return mesh


def _rot(axis: tuple[float, float, float], angle: float) -> np.ndarray:
    return trimesh.transformations.rotation_matrix(angle, axis)[:3, :3]


def _arc(r: float, z0: float, a0: float, a1: float, n: int = 12) -> list[tuple[float, float]]:
    """Points of a circle of radius r about (0, z0) in the (r, z) plane, angles from +r."""
    return [(r * np.cos(a), z0 + r * np.sin(a)) for a in np.linspace(a0, a1, n)]


# ---- ID categories -------------------------------------------------------------------------


def _rounded_slab(lx: float, ly: float, lz: float, r: float) -> trimesh.Trimesh:
    """Box of extents (lx, ly, lz) with its vertical edges rounded to radius r, base at z = 0."""
    pts = []
    for sx in (-1, 1):
        for sy in (-1, 1):
            c = cylinder(r, lz, sections=16)
            c.apply_translation((sx * (lx / 2 - r), sy * (ly / 2 - r), lz / 2))
            pts.append(c.vertices)
    return trimesh.convex.convex_hull(np.vstack(pts))
