"""The object to grasp: a validated triangle mesh in metres with its mass properties."""

from __future__ import annotations

import hashlib
from dataclasses import dataclass
from functools import cached_property
from pathlib import Path

import numpy as np
import trimesh

from grasp_bench.sim.errors import InvalidMeshError

# Extents outside this range are almost surely wrong units (mm read as m, raw ShapeNet units).
MIN_EXTENT = 0.002
MAX_EXTENT = 5.0
DEFAULT_DENSITY = 150.0


@dataclass(frozen=True, eq=False)
class SimObject:
    """A rigid object in its own mesh frame (the frame the grasps are given in).

    Attributes:
        name: label used in error messages and results (usually the file name).
        vertices: (V, 3) float64 in metres.
        faces: (F, 3) int64 vertex indices.
        mass: kg.
        friction: Coulomb friction coefficient of the object surface.
        com: (3,) centre of mass in the mesh frame.
        inertia: (3, 3) inertia tensor about the COM, in mesh axes (kg m^2).
    """

    name: str
    vertices: np.ndarray
    faces: np.ndarray
    mass: float
    friction: float
    com: np.ndarray
    inertia: np.ndarray

    @classmethod
    def from_mesh(
        cls,
        mesh_or_path: trimesh.Trimesh | str | Path,
        scale: float = 1.0,
        mass: float | None = None,
        friction: float | None = None,
        name: str | None = None,
        density: float = DEFAULT_DENSITY,
        default_friction: float = 1.0,
    ) -> SimObject:
        """Load and validate a mesh; missing mass/friction get defaults.

        Args:
            mesh_or_path: a trimesh mesh or a file trimesh can read (scenes are merged).
            scale: multiplies the vertices (ACRONYM: `object/scale`) to get metres.
            mass: kg; default `density` times the volume (of the convex hull when the mesh is
                not watertight).
            friction: default `default_friction`.
            name: default the file name, or "mesh".
        Raises:
            InvalidMeshError: unreadable, empty, non-finite, zero-volume or absurdly sized mesh.
        """
        if isinstance(mesh_or_path, trimesh.Trimesh):
            mesh = mesh_or_path.copy()
            label = name or "mesh"
        else:
            path = Path(mesh_or_path)
            label = name or path.name
            if not path.is_file():
                raise InvalidMeshError(f"{path}: mesh file not found")
            try:
                mesh = trimesh.load(path, force="mesh", process=False)
            except Exception as exc:  # noqa: BLE001 - trimesh raises many types
                raise InvalidMeshError(f"{path}: cannot read mesh ({exc})") from exc
            label = name or str(path)
        if not isinstance(mesh, trimesh.Trimesh):
            raise InvalidMeshError(f"{label}: not a triangle mesh")
        if not np.isfinite(scale) or scale <= 0:
            raise InvalidMeshError(f"{label}: scale must be a positive number, got {scale}")
        vertices = np.asarray(mesh.vertices, dtype=np.float64) * float(scale)
        faces = np.asarray(mesh.faces, dtype=np.int64)
        _validate(label, vertices, faces)
        mesh = trimesh.Trimesh(vertices, faces, process=True)
        mesh.remove_unreferenced_vertices()
        with np.errstate(invalid="ignore", divide="ignore"):  # flat meshes: 0/0 in trimesh
            solid = mesh if mesh.is_volume else _hull(label, mesh)
            volume = float(solid.volume)
        if not volume > 1e-12:
            raise InvalidMeshError(f"{label}: mesh has zero volume (flat or degenerate)")
        if mass is None:
            mass = density * float(solid.volume)
        if not (np.isfinite(mass) and mass > 0):
            raise InvalidMeshError(f"{label}: mass must be positive, got {mass}")
        friction = default_friction if friction is None else float(friction)
        if not (np.isfinite(friction) and friction >= 0):
            raise InvalidMeshError(f"{label}: friction must be >= 0, got {friction}")
        solid_density = mass / float(solid.volume)
        inertia = np.asarray(solid.moment_inertia, dtype=np.float64) * solid_density
        return cls(
            name=label,
            vertices=np.ascontiguousarray(mesh.vertices, dtype=np.float64),
            faces=np.ascontiguousarray(mesh.faces, dtype=np.int64),
            mass=float(mass),
            friction=friction,
            com=np.asarray(solid.center_mass, dtype=np.float64),
            inertia=inertia,
        )

    def trimesh(self) -> trimesh.Trimesh:
        """The mesh as a fresh trimesh object."""
        return trimesh.Trimesh(self.vertices, self.faces, process=False)

    def principal_inertia(self) -> tuple[np.ndarray, np.ndarray]:
        """(moments (3,), R (3, 3)) with inertia = R @ diag(moments) @ R.T and det R = +1."""
        moments, axes = np.linalg.eigh(0.5 * (self.inertia + self.inertia.T))
        if np.linalg.det(axes) < 0:
            axes[:, 2] *= -1.0
        return np.maximum(moments, 1e-12), axes

    def key(self) -> str:
        """sha256 hex digest of the geometry and mass properties (what a world depends on)."""
        return self._key

    @cached_property
    def _key(self) -> str:
        digest = hashlib.sha256()
        for array in (self.vertices, self.faces, self.com, self.inertia):
            digest.update(np.ascontiguousarray(array).tobytes())
        digest.update(f"{self.mass!r}:{self.friction!r}".encode())
        return digest.hexdigest()

    def to_payload(self) -> dict[str, object]:
        """Plain numpy/float data for sending to worker processes."""
        return {
            "name": self.name,
            "vertices": self.vertices,
            "faces": self.faces,
            "mass": self.mass,
            "friction": self.friction,
            "com": self.com,
            "inertia": self.inertia,
        }

    @classmethod
    def from_payload(cls, payload: dict[str, object]) -> SimObject:
        return cls(**payload)  # type: ignore[arg-type]


def _hull(label: str, mesh: trimesh.Trimesh) -> trimesh.Trimesh:
    try:
        return mesh.convex_hull
    except Exception as exc:  # noqa: BLE001 - qhull fails on degenerate (flat, collinear) input
        raise InvalidMeshError(f"{label}: mesh has zero volume (flat or degenerate)") from exc


def _validate(label: str, vertices: np.ndarray, faces: np.ndarray) -> None:
    if len(vertices) == 0 or len(faces) == 0:
        raise InvalidMeshError(f"{label}: mesh is empty (no vertices or no faces)")
    if not np.isfinite(vertices).all():
        raise InvalidMeshError(f"{label}: mesh has NaN or infinite vertex coordinates")
    if faces.min() < 0 or faces.max() >= len(vertices):
        raise InvalidMeshError(f"{label}: face indices out of range")
    extent = float((vertices.max(axis=0) - vertices.min(axis=0)).max())
    if not MIN_EXTENT <= extent <= MAX_EXTENT:
        raise InvalidMeshError(
            f"{label}: largest extent {extent:.4g} m is outside [{MIN_EXTENT}, {MAX_EXTENT}] m;"
            " wrong units or missing scale?"
        )
