"""Reading a user's point cloud (`grasp-bench predict --cloud FILE`) into an (N, 3) array.

Three formats, chosen by suffix: `.npy` (a numeric (N, k) array), `.ply` (a point cloud, or the
vertices of a mesh, read with trimesh) and `.xyz` (whitespace-separated text, one point per line,
`#` comments allowed). Columns past the first three (normals, colours) are ignored. Every way a
file can be unusable ends in one `GraspBenchError` line that names the file and the problem.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from grasp_bench.bench.core.errors import GraspBenchError

__all__ = ["CLOUD_SUFFIXES", "MAX_COORDINATE", "MAX_POINTS", "MIN_EXTENT", "MIN_POINTS", "read_cloud",
           "units_warning"]

CLOUD_SUFFIXES = (".npy", ".ply", ".xyz")
MIN_POINTS = 32  # fewer cannot describe a graspable surface (and defeat normal estimation)
MAX_POINTS = 10_000_000  # more is refused: 240 MB as float64, and the methods read 1024-2048 points
MAX_COORDINATE = 1e4  # metres; beyond it float32 (the samplers' precision) loses the millimetres
MIN_EXTENT = 1e-6  # metres; points closer than this together are one point, not a surface
_METRES = (0.005, 2.0)  # an object's extent outside this range is probably not in metres


def _check_count(path: Path, n: int) -> None:
    """Refuse a cloud of more than `MAX_POINTS` points (its size in memory is bounded)."""
    if n > MAX_POINTS:
        raise GraspBenchError(f"{path}: the cloud has {n} points, more than the {MAX_POINTS} grasp-bench reads "
                              "(each method samples 1024-2048 of them); subsample it first")  # fmt: skip


def _npy_rows(path: Path) -> int:
    """The length of the first axis of a `.npy` file's array, read from its header alone."""
    from numpy.lib import format as npy

    with open(path, "rb") as f:
        major, _ = npy.read_magic(f)
        shape, _, _ = (npy.read_array_header_1_0 if major == 1 else npy.read_array_header_2_0)(f)
    return int(shape[0]) if shape else 1


def _read_array(path: Path) -> np.ndarray:
    suffix = path.suffix.lower()
    if suffix == ".npy":
        _check_count(path, _npy_rows(path))  # from the header, before any data is read
        return np.load(path, allow_pickle=False)
    if suffix == ".xyz":
        return np.loadtxt(path, dtype=np.float64, comments="#", ndmin=2)
    import trimesh

    loaded = trimesh.load(path, process=False)
    if isinstance(loaded, trimesh.Scene):
        loaded = loaded.to_geometry() if loaded.geometry else None
    vertices = getattr(loaded, "vertices", None)
    if vertices is None:
        raise ValueError("no points in the file")
    return np.asarray(vertices)


def read_cloud(path: str | Path) -> np.ndarray:
    """The (N, 3) float32 points of a `.npy`, `.ply` or `.xyz` file (metres expected).

    Raises:
        GraspBenchError: missing or unreadable file, unsupported suffix, not a numeric (N, k >= 3)
            array, fewer than `MIN_POINTS` or more than `MAX_POINTS` points, a non-finite coordinate, one farther than
            `MAX_COORDINATE` from the origin, or all points within `MIN_EXTENT` of each other.
    """
    path = Path(path)
    if path.suffix.lower() not in CLOUD_SUFFIXES:
        raise GraspBenchError(f"{path}: unsupported cloud format {path.suffix or '(no suffix)'!r} "
                              f"(use {', '.join(CLOUD_SUFFIXES)})")  # fmt: skip
    if not path.is_file():
        raise GraspBenchError(f"{path}: no such file")
    try:
        points = _read_array(path)
    except Exception as exc:  # noqa: BLE001 - numpy, trimesh and the OS raise many kinds
        reason = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
        raise GraspBenchError(f"{path}: unreadable as a point cloud ({reason})") from None
    if points.dtype.kind not in "iuf":
        raise GraspBenchError(f"{path}: expected numbers, got an array of dtype {points.dtype}")
    if points.ndim != 2 or points.shape[1] < 3:
        raise GraspBenchError(f"{path}: expected an (N, 3) array of points, got shape {points.shape}")
    if len(points) == 0:
        raise GraspBenchError(f"{path}: the cloud is empty")
    _check_count(path, len(points))
    if len(points) < MIN_POINTS:
        raise GraspBenchError(f"{path}: the cloud has {len(points)} points; at least {MIN_POINTS} are needed")
    points = points[:, :3].astype(np.float64)
    bad = ~np.isfinite(points).all(axis=1)
    if bad.any():
        raise GraspBenchError(f"{path}: {int(bad.sum())} of {len(points)} points are not finite "
                              "(NaN or inf); drop them first (e.g. a depth camera's missing pixels)")  # fmt: skip
    farthest = float(np.abs(points).max())
    if farthest > MAX_COORDINATE:
        raise GraspBenchError(f"{path}: a coordinate of {farthest:.3g} (metres expected): a cloud must lie "
                              f"within {MAX_COORDINATE:g} m of its frame's origin (float32 keeps "
                              "millimetres only that far)")  # fmt: skip
    extent = float(np.ptp(points, axis=0).max())
    if extent < MIN_EXTENT:
        raise GraspBenchError(f"{path}: the cloud is degenerate: its {len(points)} points all lie within "
                              f"{extent:.3g} m of each other (no surface to grasp)")  # fmt: skip
    return points.astype(np.float32)


def units_warning(cloud: np.ndarray) -> str | None:
    """A one-line warning (without the `grasp-bench: warning:` prefix) when the cloud's extent
    suggests it is not in metres: its extent, the expected range and the likely factor, in metres.

    A millimetre cloud is 1000x too large, one in kilometres (or scaled down by mistake) 1000x too
    small; both still sample, so this warns rather than refuses.
    """
    extent = float(np.ptp(cloud, axis=0).max())
    low, high = _METRES
    if low <= extent <= high:
        return None
    if extent > high:
        hint = f"in millimetres? divide by 1000: {extent / 1000:.4g} m"
    else:
        hint = f"scaled down by mistake? multiply by 1000: {extent * 1000:.4g} m"
    return (f"the cloud spans {extent:.4g} m along its longest axis; grasp-bench expects metres and an "
            f"object of {low:g} m to {high:g} m ({hint})")  # fmt: skip
