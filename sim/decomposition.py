"""Convex decomposition of an object mesh with pybullet's V-HACD, computed once, cached on disk.

The cache key is a hash of the mesh (vertices and faces as float64/int64 bytes) and the V-HACD
resolution, so a changed mesh or setting never reuses a stale decomposition. The cached file is
V-HACD's own OBJ (one `o` group per convex piece), which pybullet loads as a compound of hulls.
"""

from __future__ import annotations

import hashlib
import os
import tempfile
from pathlib import Path

import numpy as np
import trimesh

from grasp_bench.bench.atomic import atomic_path
from grasp_bench.sim.errors import InvalidMeshError
from grasp_bench.sim.quiet import native_output_silenced

CACHE_ENV = "GRASP_BENCH_CACHE"


def cache_dir() -> Path:
    """Folder of cached decompositions: `$GRASP_BENCH_CACHE/vhacd`, else ~/.cache/grasp_bench/vhacd."""
    root = os.environ.get(CACHE_ENV) or Path.home() / ".cache" / "grasp_bench"
    return Path(root) / "vhacd"


def decomposition_key(vertices: np.ndarray, faces: np.ndarray, resolution: int) -> str:
    """sha256 hex digest identifying one (mesh, resolution) decomposition."""
    digest = hashlib.sha256()
    digest.update(np.ascontiguousarray(vertices, dtype=np.float64).tobytes())
    digest.update(np.ascontiguousarray(faces, dtype=np.int64).tobytes())
    digest.update(f"vhacd:{int(resolution)}".encode())
    return digest.hexdigest()


def convex_decomposition(vertices: np.ndarray, faces: np.ndarray, resolution: int,
                         cache: Path | None = None) -> Path:
    """Path of the cached V-HACD OBJ of a mesh, computing it first when it is not cached.

    Args:
        vertices: (V, 3) mesh vertices (m). faces: (F, 3) triangle indices.
        resolution: V-HACD voxel resolution.
        cache: cache folder (default `cache_dir()`).
    Raises:
        InvalidMeshError: V-HACD produced no convex piece.
    """
    folder = Path(cache) if cache is not None else cache_dir()
    path = folder / f"{decomposition_key(vertices, faces, resolution)}.obj"
    if path.is_file():
        return path
    # Processes racing to fill one entry each write their own temporary file, renamed into place.
    with tempfile.TemporaryDirectory() as tmp, atomic_path(path) as result:
        source = Path(tmp) / "mesh.obj"
        trimesh.Trimesh(vertices, faces, process=False).export(source)
        with native_output_silenced():
            import pybullet as p

            p.vhacd(str(source), str(result), str(Path(tmp) / "vhacd.log"), resolution=int(resolution))
        if not result.is_file() or not convex_pieces(result):
            raise InvalidMeshError(f"V-HACD produced no convex piece for the mesh {path.stem[:12]}")
    return path


def convex_pieces(path: Path) -> list[trimesh.Trimesh]:
    """The convex pieces of a V-HACD OBJ (for drawing and tests)."""
    mesh = trimesh.load(path, file_type="obj", process=False, force="mesh")
    if len(mesh.faces) == 0:
        return []
    return list(mesh.split(only_watertight=False))
