"""The `real` split: meshes shipped in `pybullet_data` that nobody on this project made.

Each entry names a mesh file in pybullet_data and the size (largest extent, m) it is rescaled
to. Meshes made of several closed parts (VHACD hulls, random_urdfs blobs) are fused with a
manifold3d union so that the result is one watertight solid; open slivers (single stray
triangles) are dropped. The pybullet `objects/mug.obj` is left out: its handle is an open
surface, which would make signed distances and the mass meaningless.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pybullet_data
import trimesh

__all__ = ["RealObject", "REAL_OBJECTS", "load_real_mesh"]


@dataclass(frozen=True)
class RealObject:
    name: str
    file: str  # relative to pybullet_data.getDataPath()
    size: float  # target largest extent (m)


REAL_OBJECTS: tuple[RealObject, ...] = (
    RealObject("duck", "duck.obj", 0.10),
    RealObject("teddy", "teddy2_VHACD_CHs.obj", 0.13),
    RealObject("lego", "lego/lego.obj", 0.064),
    RealObject("bunny", "bunny.obj", 0.12),
    RealObject("blob004", "random_urdfs/004/004.obj", 0.09),
    RealObject("blob000", "random_urdfs/000/000.obj", 0.09),
    RealObject("blob002", "random_urdfs/002/002.obj", 0.09),
    RealObject("blob003", "random_urdfs/003/003.obj", 0.09),
    RealObject("blob006", "random_urdfs/006/006.obj", 0.11),
    RealObject("blob008", "random_urdfs/008/008.obj", 0.08),
)


def load_real_mesh(obj: RealObject) -> trimesh.Trimesh:
    """The object's mesh as one watertight solid, rescaled to `obj.size`, base at z = 0.

    Raises:
        ValueError: the mesh cannot be made watertight (an open part carries >1% of the area).
    """
    path = Path(pybullet_data.getDataPath()) / obj.file
    mesh = trimesh.load(path, force="mesh")
    mesh.merge_vertices(merge_tex=True, merge_norm=True)
    parts = mesh.split(only_watertight=False)
    closed = []
    for part in parts:
        if part.is_watertight:
            if part.volume < 0:
                part.invert()
            closed.append(part)
        elif part.area > 0.01 * mesh.area:
            raise ValueError(f"{path}: an open part carries {part.area / mesh.area:.1%} of the area")
    solid = closed[0] if len(closed) == 1 else trimesh.boolean.union(closed, engine="manifold")
    solid.apply_scale(obj.size / float(np.max(solid.extents)))
    lo, hi = solid.bounds
    solid.apply_translation((-(lo[0] + hi[0]) / 2, -(lo[1] + hi[1]) / 2, -lo[2]))
    return solid
