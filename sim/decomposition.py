"""Simplified collision geometry of an object mesh, computed once, cached on disk: a decimated
triangle mesh (quadric edge collapse with a surface-distance bound), or a convex decomposition
(pybullet's V-HACD, or CoACD).

The cache key is a hash of the mesh (vertices and faces as float64/int64 bytes) and the
method's settings, so a changed mesh or setting never reuses a stale decomposition. A cached
file is an OBJ with one `o` group per convex piece, which pybullet loads as a compound of hulls.
CoACD (`pip install grasp-bench[coacd]`) cuts along concave features, so it keeps thin walls
that V-HACD's voxels thicken; it is slower (about 40 s per object here).
"""

from __future__ import annotations

import hashlib
import os
import tempfile
from pathlib import Path

import numpy as np
import trimesh

from grasp_bench.bench.core.atomic import atomic_path
from grasp_bench.sim.errors import InvalidMeshError
from grasp_bench.sim.quiet import native_output_silenced

CACHE_ENV = "GRASP_BENCH_CACHE"
# CoACD settings other than its threshold (fixed; part of the cache key): about half the
# default preprocessing and search effort, 40 s instead of 77 s for the ACRONYM Mug.
COACD_SETTINGS = {"preprocess_resolution": 30, "mcts_iterations": 50, "resolution": 1000,
                  "seed": 0}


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


def coacd_decomposition(vertices: np.ndarray, faces: np.ndarray, threshold: float,
                        cache: Path | None = None) -> Path:
    """Path of the cached CoACD OBJ of a mesh (concavity `threshold`), computed when missing.

    Raises:
        InvalidMeshError: the `coacd` package is missing, or CoACD produced no piece.
    """
    folder = Path(cache) if cache is not None else cache_dir()
    digest = hashlib.sha256(decomposition_key(vertices, faces, 0).encode())
    digest.update(f"coacd:{float(threshold)!r}:{sorted(COACD_SETTINGS.items())}".encode())
    path = folder / f"{digest.hexdigest()}.obj"
    if path.is_file():
        return path
    try:
        import coacd
    except ImportError as exc:
        raise InvalidMeshError("object_collision='coacd' needs the coacd package "
                               "(pip install grasp-bench[coacd])") from exc
    coacd.set_log_level("error")
    mesh = coacd.Mesh(np.asarray(vertices, dtype=np.float64), np.asarray(faces, dtype=np.int64))
    parts = coacd.run_coacd(mesh, threshold=float(threshold), **COACD_SETTINGS)
    if not parts:
        raise InvalidMeshError(f"CoACD produced no convex piece for the mesh {path.stem[:12]}")
    lines, offset = [], 1
    for i, (v, f) in enumerate(parts):
        lines.append(f"o piece_{i}")
        lines += [f"v {x:.9g} {y:.9g} {z:.9g}" for x, y, z in np.asarray(v)]
        lines += [f"f {a + offset} {b + offset} {c + offset}" for a, b, c in np.asarray(f)]
        offset += len(v)
    with atomic_path(path) as result:
        result.write_text("\n".join(lines) + "\n")
    return path


# Surface samples per mesh for the Hausdorff estimate of a decimation (seeded: deterministic).
_HAUSDORFF_SAMPLES = 4000
_DECIMATION_VERSION = 1  # part of the cache key: bump when the algorithm below changes


def hausdorff_distance(a: trimesh.Trimesh, b: trimesh.Trimesh,
                       samples: int = _HAUSDORFF_SAMPLES) -> float:
    """Symmetric Hausdorff distance (m) between two surfaces, estimated from below on each one's
    vertices and `samples` seeded area-uniform surface points (closest points on the other)."""
    worst = 0.0
    for source, target in ((a, b), (b, a)):
        points, _ = trimesh.sample.sample_surface(source, samples, seed=0)
        points = np.concatenate([np.asarray(source.vertices), np.asarray(points)])
        _, distance, _ = trimesh.proximity.closest_point(target, points)
        worst = max(worst, float(np.max(distance)))
    return worst


def decimated_mesh(vertices: np.ndarray, faces: np.ndarray, face_budget: int,
                   max_distance: float, cache: Path | None = None) -> tuple[np.ndarray, np.ndarray]:
    """The object's triangle mesh simplified to about `face_budget` faces (quadric edge collapse,
    the `fast-simplification` library through trimesh), cached on disk.

    A simplification whose symmetric Hausdorff distance to the exact surface exceeds
    `max_distance` is redone with twice the budget, until the bound holds or the budget reaches
    the mesh's own face count (then the exact mesh is returned). A mesh with no more faces than
    the budget is returned as it is.

    Args:
        vertices: (V, 3) float64 mesh vertices (m). faces: (F, 3) int64 triangle indices.
        face_budget: target number of triangles. max_distance: surface-distance bound (m).
        cache: cache folder (default `cache_dir()`).
    Returns:
        (vertices (V', 3) float64, faces (F', 3) int64), F' <= F.
    """
    vertices = np.ascontiguousarray(vertices, dtype=np.float64)
    faces = np.ascontiguousarray(faces, dtype=np.int64)
    if len(faces) <= face_budget:
        return vertices, faces
    folder = Path(cache) if cache is not None else cache_dir()
    digest = hashlib.sha256(decomposition_key(vertices, faces, 0).encode())
    digest.update(f"decimated:{_DECIMATION_VERSION}:{int(face_budget)}:{float(max_distance)!r}"
                  .encode())
    path = folder / f"{digest.hexdigest()}.npz"
    if path.is_file():
        with np.load(path, allow_pickle=False) as stored:
            return stored["vertices"], stored["faces"]
    exact = trimesh.Trimesh(vertices, faces, process=False)
    budget, result = int(face_budget), (vertices, faces)
    while budget < len(faces):
        simple = exact.simplify_quadric_decimation(face_count=budget)
        if len(simple.faces) and hausdorff_distance(exact, simple) <= max_distance:
            result = (np.ascontiguousarray(simple.vertices, dtype=np.float64),
                      np.ascontiguousarray(simple.faces, dtype=np.int64))
            break
        budget *= 2
    with atomic_path(path) as target, target.open("wb") as handle:
        np.savez(handle, vertices=result[0], faces=result[1])
    return result


def decomposition_path(vertices: np.ndarray, faces: np.ndarray, config) -> Path:  # noqa: ANN001
    """The cached convex decomposition `config.object_collision` asks for ("vhacd" or "coacd")."""
    if config.object_collision == "coacd":
        return coacd_decomposition(vertices, faces, config.coacd_threshold)
    return convex_decomposition(vertices, faces, config.vhacd_resolution)


def prepare_collision(vertices: np.ndarray, faces: np.ndarray, config) -> None:  # noqa: ANN001
    """Fill the cache with the collision geometry `config.object_collision` needs (nothing for
    "mesh"), so that worker processes find it instead of computing it each."""
    if config.object_collision == "decimated":
        decimated_mesh(vertices, faces, config.decimation_faces, config.decimation_max_distance)
    elif config.object_collision != "mesh":
        decomposition_path(vertices, faces, config)


def convex_pieces(path: Path) -> list[trimesh.Trimesh]:
    """The convex pieces of a V-HACD OBJ (for drawing and tests)."""
    mesh = trimesh.load(path, file_type="obj", process=False, force="mesh")
    if len(mesh.faces) == 0:
        return []
    return list(mesh.split(only_watertight=False))
