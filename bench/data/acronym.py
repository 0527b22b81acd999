"""Reader for ACRONYM-format grasp files (the real dataset and the embedded default alike).

An ACRONYM h5 holds one object: `object/file` (mesh path relative to a mesh root), `object/scale`
(raw mesh units -> metres; the file name `<Category>_<mesh id>_<scale>.h5` carries it at full
precision, and that value is the one used, `parse_acronym_name`), physical properties, and
`grasps/transforms` (n, 4, 4): Panda-hand poses (origin at the hand base, +z approach, fingers
along +-x) in the *scaled* mesh frame.
The success label lives under `grasps/qualities/<source>/object_in_gripper` where source is
`flex` (the original ACRONYM labels) or `pybullet` (labels made by this project's simulator).

Extra per-object arrays written by `grasp-bench data build` (`cloud/points`, `sdf/*`,
`views/*`) are read when present; real ACRONYM files simply lack them.
"""

from __future__ import annotations

import errno
import os
import stat
from dataclasses import dataclass, field
from pathlib import Path

import h5py
import numpy as np
import trimesh

from grasp_bench.bench.core.errors import GraspBenchError

__all__ = [
    "DataFileError",
    "MeshNotFoundError",
    "MeshTooLargeError",
    "LABEL_SOURCES",
    "AcronymName",
    "parse_acronym_name",
    "GraspFile",
    "read_grasp_file",
    "load_mesh",
    "rigid",
]

LABEL_SOURCES: tuple[str, ...] = ("flex", "pybullet")
"""Label sources in the order they are looked up."""


class DataFileError(GraspBenchError):
    """A grasp file, its mesh or a manifest is missing, truncated or lacks a key."""


class MeshNotFoundError(DataFileError):
    """The mesh a grasp file names (`object/file`) does not exist under the mesh root."""


class MeshTooLargeError(DataFileError):
    """A mesh with more triangles than its reader allows (`load_mesh(max_faces=...)`)."""


_SCALE_RTOL = 1e-3  # a stored `object/scale` within this of the name's is that number, rounded


@dataclass(frozen=True)
class AcronymName:
    """The parts of an ACRONYM file name, `<Category>_<mesh id>_<scale>.h5`.

    Attributes:
        category: the prefix (ShapeNetSem category, e.g. `Mug`).
        mesh: the mesh id (ShapeNetSem hash): every scale of one mesh shares it.
        scale: raw mesh units -> metres at full precision, or None when the name ends in no
            number (then `mesh` is the whole stem after the category).
    """

    category: str
    mesh: str
    scale: float | None


def parse_acronym_name(path: str | Path) -> AcronymName:
    """Split a grasp file's name into category, mesh id and scale (see `AcronymName`).

    `Mug_10f6e0..._0.0002682457830986903.h5` -> (`Mug`, `10f6e0...`, 0.0002682457830986903);
    `Box_test_1.0.h5` -> (`Box`, `test`, 1.0); `cube.h5` -> (`cube`, `cube`, None).
    """
    parts = Path(path).stem.split("_")
    if len(parts) >= 3:
        try:
            scale = float(parts[-1])
        except ValueError:
            scale = None
        if scale is not None and np.isfinite(scale) and scale > 0:
            return AcronymName(parts[0], "_".join(parts[1:-1]), scale)
    return AcronymName(parts[0], "_".join(parts[1:]) or parts[0], None)


def _scale(stored: float, path: Path) -> float:
    """The object's scale: the file name's (full precision) where it has one, else `object/scale`.

    ACRONYM writes the scale into the file name at full precision; the stored value may be
    rounded (float32, or to 10 decimals in some redistributions), so the name's is used when the
    two agree to rounding (relative 1e-3).

    Raises:
        DataFileError: the stored scale is not a positive number, or the name and the stored
            value disagree (a renamed or rewritten file: which size is right is unknown).
    """
    if not (np.isfinite(stored) and stored > 0):
        raise DataFileError(f"{path}: key 'object/scale' is {stored}, want a positive number")
    named = parse_acronym_name(path).scale
    if named is None:
        return stored
    if abs(named - stored) > _SCALE_RTOL * named:
        raise DataFileError(f"{path}: key 'object/scale' ({stored:.6g}) disagrees with the scale in the "
                            f"file name ({named:.6g}); rename the file or fix the key")
    return named


@dataclass
class GraspFile:
    """One object of an ACRONYM-format dataset, fully in memory.

    Attributes:
        path: the h5 file.
        mesh_file: absolute path of the (unscaled) mesh.
        scale: raw mesh units -> metres (the file name's, `parse_acronym_name`, where it has one).
        transforms: (n, 4, 4) float64 grasp poses in the scaled mesh frame.
        success: (n,) bool simulator verdicts.
        label_source: "flex" or "pybullet": which `grasps/qualities/<source>` held the label.
        mass, friction: object properties (kg, Coulomb coefficient); None when absent.
        category: from the file (`object/category`) or else the file-name prefix.
        extras: the arrays of `cloud/`, `sdf/`, `views/` groups when present, by h5 key.
    """

    path: Path
    mesh_file: Path
    scale: float
    transforms: np.ndarray
    success: np.ndarray
    label_source: str
    mass: float | None
    friction: float | None
    category: str
    extras: dict[str, np.ndarray] = field(default_factory=dict)

    @property
    def object_id(self) -> str:
        """The file stem, e.g. `Mug_10f6..._0.00026`."""
        return self.path.stem

    @property
    def positives(self) -> np.ndarray:
        """(p, 4, 4) successful grasps."""
        return self.transforms[self.success]

    @property
    def negatives(self) -> np.ndarray:
        """(q, 4, 4) failed grasps."""
        return self.transforms[~self.success]

    def mesh(self, max_faces: int | None = None) -> trimesh.Trimesh:
        """The object mesh in metres, in the frame of `transforms` (`load_mesh`'s `max_faces`)."""
        return load_mesh(self.mesh_file, self.scale, h5_path=self.path, max_faces=max_faces)


_EXTRA_GROUPS = ("cloud", "sdf", "views")


def _get(f: h5py.File, key: str, path: Path) -> np.ndarray:
    if key not in f:
        raise DataFileError(f"{path}: missing key '{key}'")
    try:
        return f[key][()]
    except (OSError, KeyError, ValueError) as exc:  # truncated or corrupt dataset
        raise DataFileError(f"{path}: cannot read key '{key}': {exc}") from exc


def _optional_float(f: h5py.File, key: str, path: Path) -> float | None:
    return float(_get(f, key, path)) if key in f else None


_RIGID_TOL = 1e-4  # the simulator's own test of a pose (`sim.precheck.valid_poses`)


def rigid(poses: np.ndarray) -> np.ndarray:
    """(n,) bool: finite, a rotation (orthonormal, det +1, to 1e-4) and a last row [0, 0, 0, 1]."""
    finite = np.isfinite(poses).all(axis=(1, 2))
    safe = np.where(finite[:, None, None], poses, 0.0)
    rot = safe[:, :3, :3]
    ortho = np.abs(rot @ rot.transpose(0, 2, 1) - np.eye(3)).max(axis=(1, 2), initial=0.0) < _RIGID_TOL
    det = np.abs(np.linalg.det(rot) - 1.0) < _RIGID_TOL
    last = np.abs(safe[:, 3] - [0.0, 0.0, 0.0, 1.0]).max(axis=1, initial=0.0) < 1e-9
    return finite & ortho & det & last


def _transforms(raw: object, path: Path) -> np.ndarray:
    """`grasps/transforms` as (n, 4, 4) float64 rigid poses, refusing anything else.

    Ground truth that is not finite or not rigid would give every method a meaningless EMD (a
    NaN pose makes the transport's costs NaN, which the solver reports as 0).
    """
    raw = np.asarray(raw)
    if raw.dtype.kind not in "fiu":
        raise DataFileError(f"{path}: key 'grasps/transforms' holds {raw.dtype} values, want numbers")
    transforms = raw.astype(np.float64)
    if transforms.ndim != 3 or transforms.shape[1:] != (4, 4):
        raise DataFileError(f"{path}: key 'grasps/transforms' has shape {transforms.shape}, want (n, 4, 4)")
    bad = int((~rigid(transforms)).sum())
    if bad:
        raise DataFileError(f"{path}: {bad} of {len(transforms)} poses in 'grasps/transforms' are not "
                            "finite rigid transforms (NaN/inf entries, or not a rotation and a "
                            "translation); fix or drop them")
    return transforms


def _text(value: object, key: str, path: Path) -> str:
    """A string key's value; bytes must be UTF-8 (a mesh path in another encoding names no file
    that a manifest, which is JSON, could list).

    Raises:
        DataFileError: the bytes are not UTF-8.
    """
    if not isinstance(value, bytes):
        return str(value)
    try:
        return value.decode()
    except UnicodeDecodeError:
        raise DataFileError(f"{path}: key '{key}' is not UTF-8 text ({value[:60]!r}); rename the mesh "
                            "and rewrite the key in UTF-8") from None


def _check_file(path: Path, where: str, missing: type[DataFileError]) -> None:
    """Refuse a path that is not a readable regular file, saying what it is instead (`where`
    starts the message: the file and what it is for).

    Raises:
        DataFileError: a symbolic-link loop, a folder or another non-file; `missing` (a
            `MeshNotFoundError` for meshes) when nothing is there.
    """
    try:
        mode = os.stat(path).st_mode
    except FileNotFoundError:
        raise missing(f"{where} not found") from None
    except OSError as exc:
        reason = "is a symbolic-link loop" if exc.errno == errno.ELOOP else f"cannot be read ({exc.strerror})"
        raise DataFileError(f"{where} {reason}") from None
    if stat.S_ISDIR(mode):
        raise DataFileError(f"{where} is a folder, not a file")
    if not stat.S_ISREG(mode):
        raise DataFileError(f"{where} is not a regular file")


def read_grasp_file(
    path: str | Path, mesh_root: str | Path | None = None, *, load_extras: bool = True
) -> GraspFile:
    """Read one ACRONYM-format h5 file and resolve its mesh.

    Args:
        path: the h5 file.
        mesh_root: folder that `object/file` is relative to; default: the parent of the h5's
            folder (ACRONYM layout `<root>/grasps/X.h5` + `<root>/meshes/...`).
        load_extras: also read `cloud/`, `sdf/`, `views/` arrays when present.
    Raises:
        DataFileError: the file is missing, unreadable or truncated, a required key is absent,
            the transforms are not (n, 4, 4), or the scale in the name and in `object/scale`
            disagree; `MeshNotFoundError` when the mesh file does not exist.
    """
    path = Path(path)
    root = Path(mesh_root) if mesh_root is not None else path.parent.parent
    _check_file(path, f"{path}: grasp file", DataFileError)
    try:
        f = h5py.File(path, "r")
    except OSError as exc:
        raise DataFileError(f"{path}: not a readable HDF5 file ({exc})") from exc
    with f:
        transforms = _transforms(_get(f, "grasps/transforms", path), path)
        for source in LABEL_SOURCES:
            key = f"grasps/qualities/{source}/object_in_gripper"
            if key in f:
                success = np.asarray(_get(f, key, path)).astype(bool).reshape(-1)
                break
        else:
            raise DataFileError(
                f"{path}: missing key 'grasps/qualities/{{flex,pybullet}}/object_in_gripper'"
            )
        if success.shape[0] != transforms.shape[0]:
            raise DataFileError(
                f"{path}: key '{key}' has {success.shape[0]} labels for "
                f"{transforms.shape[0]} transforms"
            )
        mesh_rel = _text(_get(f, "object/file", path), "object/file", path)
        scale = _scale(float(_get(f, "object/scale", path)), path)
        mass = _optional_float(f, "object/mass", path)
        friction = _optional_float(f, "object/friction", path)
        category = (
            _text(_get(f, "object/category", path), "object/category", path)
            if "object/category" in f
            else parse_acronym_name(path).category
        )
        extras: dict[str, np.ndarray] = {}
        if load_extras:
            for group in _EXTRA_GROUPS:
                if group in f:
                    for name in f[group]:
                        extras[f"{group}/{name}"] = _get(f, f"{group}/{name}", path)
    mesh_file = root / mesh_rel
    if not mesh_file.exists() and not mesh_file.is_symlink():
        raise MeshNotFoundError(
            f"{path}: mesh named by key 'object/file' not found: {mesh_file} (mesh root {root})"
        )
    _check_file(mesh_file, f"{path}: mesh {mesh_file} named by key 'object/file'", MeshNotFoundError)
    return GraspFile(
        path=path,
        mesh_file=mesh_file,
        scale=scale,
        transforms=transforms,
        success=success,
        label_source=source,
        mass=mass,
        friction=friction,
        category=category,
        extras=extras,
    )


def load_mesh(
    mesh_file: str | Path, scale: float = 1.0, *, h5_path: Path | None = None,
    max_faces: int | None = None,
) -> trimesh.Trimesh:
    """Load a mesh as one Trimesh and scale it to metres.

    `max_faces` refuses a larger mesh right after parsing, before the watertightness test and
    the vertex merge, which take seconds and gigabytes on a mesh of millions of faces.

    Raises:
        MeshNotFoundError: nothing at `mesh_file`.
        MeshTooLargeError: more than `max_faces` triangles.
        DataFileError: a folder, a link loop, unreadable, or no triangles.
    """
    mesh_file = Path(mesh_file)
    where = f"{h5_path}: mesh {mesh_file}" if h5_path else f"{mesh_file}"
    _check_file(mesh_file, f"{where}:", MeshNotFoundError)
    try:
        # process=False keeps the file's topology: merging near-coincident vertices can break
        # a boolean result's watertightness; files with split seams are merged below instead.
        mesh = trimesh.load(mesh_file, force="mesh", process=False)
        if isinstance(mesh, trimesh.Trimesh):
            _check_faces(mesh, max_faces, where)
            if not mesh.is_watertight:
                mesh.merge_vertices()
    except MeshTooLargeError:
        raise
    except Exception as exc:  # noqa: BLE001 - trimesh raises many types for bad files
        raise DataFileError(f"{where}: cannot be read ({exc})") from exc
    if not isinstance(mesh, trimesh.Trimesh) or len(mesh.faces) == 0:
        raise DataFileError(f"{where}: holds no triangles")
    mesh.apply_scale(scale)
    return mesh


def _check_faces(mesh: trimesh.Trimesh, max_faces: int | None, where: str) -> None:
    """Raise `MeshTooLargeError` when `mesh` has more than `max_faces` triangles (None: no limit)."""
    if max_faces is not None and len(mesh.faces) > max_faces:
        raise MeshTooLargeError(f"{where}: {len(mesh.faces)} faces exceed pybullet's limit for a mesh "
                                f"collision shape ({max_faces} faces); simplify the mesh")
