"""`grasp-bench data prepare`: a raw ACRONYM download made into a dataset every command reads.

A raw ACRONYM folder (`grasps/<Category>_<mesh id>_<scale>.h5`, meshes under `meshes/`, path in
`object/file`) holds grasps and FleX labels, but not what training reads: `GraspDataset` needs
SDF samples, the validation curve a stored cloud, single-view sweeps stored views. Per object
(deterministic for (seed, file name), independent of the others, so it runs in any order, in
parallel, and resumes by skipping objects already written):

read the h5 and its mesh at the file name's scale (`acronym.read_grasp_file`) -> check it
(`check_object`: mesh found, largest extent 1 cm - 1 m, within the simulator's limits,
watertight) -> surface cloud, SDF samples and single views with the grasps each observes
(`bench.data.views`, exactly as `data build` makes them, same keys and shapes) -> a copy of the
source h5 with those groups added, and a copy of its mesh, in the output folder (written to a
temporary name and renamed; the source folder is only read).

Labels are not touched: training, the `oracle` and EMD use the file's FleX labels
(`grasps/qualities/flex/object_in_gripper`); the simulator judges only sampled grasps.

An object that fails a check is skipped with a one-line warning and listed, with its reason,
under `skipped` in the manifest; the others are prepared. The splits (`manifest.acronym_splits`:
the GraspMF paper's ID/OOD categories, ID meshes 90/10 into `train`/`id`, a few `train` meshes
into `val`) are drawn from the file names alone, before any check, so a skipped object never
moves another between splits. Test folders (`test_sources`, e.g. a track's own test download)
add objects to `id` and `ood` only, sharing no mesh with the training folder.
"""

from __future__ import annotations

import os
import shutil
import zlib
from collections import Counter
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass, field
from pathlib import Path

import h5py
import numpy as np
import trimesh
from tqdm import tqdm

from grasp_bench.bench.core.atomic import atomic_path, copy_if_changed, make_out_dir, remove_stale_files
from grasp_bench.bench.data.acronym import (
    DataFileError,
    GraspFile,
    MeshNotFoundError,
    MeshTooLargeError,
    parse_acronym_name,
    read_grasp_file,
)
from grasp_bench.bench.data.build import check_build_stamp
from grasp_bench.bench.data.manifest import (
    ID_CATEGORIES,
    MANIFEST_FORMAT,
    OOD_CATEGORIES,
    Manifest,
    acronym_splits,
    write_manifest,
)
from grasp_bench.bench.data.views import sdf_samples, single_views, surface_cloud, write_training_arrays
from grasp_bench.bench.core.errors import GraspBenchError
from grasp_bench.sim.config import SimConfig
from grasp_bench.sim.errors import InvalidMeshError, WorkerCrashedError
from grasp_bench.sim import inputs as sim_inputs
from grasp_bench.sim.objects import SimObject

__all__ = [
    "PREPARE_STAMP", "MIN_EXTENT", "MAX_EXTENT", "HELD_OUT_FRACTION", "VAL_MESHES", "PrepareConfig", "PrepareResult",
    "UnusableObjectError", "check_object", "prepare_object", "prepare_dataset",
]  # fmt: skip

PREPARE_STAMP = "prepare.json"
MIN_EXTENT = 0.01  # m: the largest extent of a graspable object at its scale (ACRONYM's: 8-35 cm)
MAX_EXTENT = 1.0
HELD_OUT_FRACTION = 0.1  # the GraspMF paper's 90/10 split of each ID category's instances
VAL_MESHES = 3  # the validation curve reads 3 objects (`methods.common.validation`)
_FORMAT = "grasp-bench/prepare-v1"


class UnusableObjectError(DataFileError):
    """An ACRONYM object that `data prepare` cannot make training data of.

    Attributes:
        reason: its kind, for the summary: `size`, `simulator limits` or `not watertight`.
    """

    def __init__(self, message: str, reason: str) -> None:
        super().__init__(message)
        self.reason = reason


@dataclass(frozen=True)
class PrepareConfig:
    """What `data prepare` makes per object (the sizes of the embedded dataset's arrays) and how
    it splits the download (`manifest.acronym_splits`).

    Only the per-object fields enter `prepare.json` (`stamp`): a rerun with other categories or
    split settings reuses every object already prepared and writes a new manifest.
    `held_out_fraction=None` is `HELD_OUT_FRACTION`, or 0 when test folders supply the test
    objects (`prepare_dataset(test_sources=...)`): then every ID mesh of the download trains.
    """

    seed: int = 0
    cloud_points: int = 1024
    sdf_points: int = 2048
    views: int = 4
    view_points: int = 512
    id_categories: tuple[str, ...] = ID_CATEGORIES
    ood_categories: tuple[str, ...] = OOD_CATEGORIES
    held_out_fraction: float | None = None
    val_meshes: int = VAL_MESHES

    def stamp(self) -> dict[str, object]:
        """The per-object settings that `prepare.json` and the manifest record."""
        keys = ("seed", "cloud_points", "sdf_points", "views", "view_points")
        return {"format": _FORMAT, **{k: v for k, v in asdict(self).items() if k in keys}}


@dataclass
class PrepareResult:
    """What `prepare_dataset` did.

    Attributes:
        manifest: the written manifest.
        prepared: objects made in this run; reused: objects found already made.
        skipped: h5 path (relative) -> (reason, one-line message) of each object left out.
        unlisted: category -> files of the download in neither category list.
    """

    manifest: Manifest
    prepared: int = 0
    reused: int = 0
    skipped: dict[str, tuple[str, str]] = field(default_factory=dict)
    unlisted: dict[str, int] = field(default_factory=dict)

    def skip_counts(self) -> dict[str, int]:
        """reason -> number of skipped objects."""
        return dict(sorted(Counter(reason for reason, _ in self.skipped.values()).items()))


def check_object(g: GraspFile) -> trimesh.Trimesh:
    """The object's mesh in metres, after the checks that make it usable for training and the
    simulator.

    Raises:
        MeshNotFoundError: the mesh file is missing.
        DataFileError: the mesh cannot be read.
        UnusableObjectError: its largest extent is outside [MIN_EXTENT, MAX_EXTENT] (a wrong
            scale), it exceeds what the simulator accepts (`sim.objects.SimObject`,
            `sim.inputs.check_mesh_limits`), or it is not watertight (signed distances, and so
            the SDF samples, need a closed surface).
    """
    try:
        mesh = g.mesh(max_faces=sim_inputs.PYBULLET_MAX_INDICES // 3)
    except MeshTooLargeError as exc:  # refused before the seconds a huge mesh's checks take
        raise UnusableObjectError(str(exc), "simulator limits") from None
    extent = float(mesh.extents.max())
    if not MIN_EXTENT <= extent <= MAX_EXTENT:
        raise UnusableObjectError(
            f"{g.path}: largest extent {extent:.4g} m at scale {g.scale:.6g} is outside "
            f"{MIN_EXTENT * 100:g} cm - {MAX_EXTENT:g} m; wrong scale in the file name?", "size")
    try:
        obj = SimObject.from_mesh(mesh, mass=g.mass, friction=g.friction, name=str(g.mesh_file))
        sim_inputs.check_mesh_limits(obj, SimConfig(), remedy="simplify the mesh")
    except InvalidMeshError as exc:
        raise UnusableObjectError(f"{g.path}: {exc}", "simulator limits") from None
    if not mesh.is_watertight:
        raise UnusableObjectError(
            f"{g.path}: mesh {g.mesh_file} is not watertight (open edges): its signed distances "
            "would be wrong; repair it (e.g. with Manifold, as ACRONYM's meshes were) or leave it out",
            "not watertight")
    return mesh


def _mesh_rel(g: GraspFile, source: Path) -> str:
    """The mesh's path in the output folder: `object/file` itself where it names a file inside
    the source folder, else `meshes/<Category>/<file name>` (the copy's `object/file` says which)."""
    try:
        rel = g.mesh_file.relative_to(source)  # read_grasp_file made it source / object/file
    except ValueError:
        rel = None
    if rel is None or ".." in rel.parts:
        return f"meshes/{g.category}/{g.mesh_file.name}"
    return rel.as_posix()


def prepare_object(rel: str, source: Path, out: Path, config: PrepareConfig) -> dict[str, object]:
    """Check one object, make its training arrays and write it to `out`; its manifest summary.

    Writes `out/<rel>` (the source h5 copied, plus `cloud/points` (C, 3), `sdf/points` (S, 3),
    `sdf/values` (S,), `views/directions` (V, 3), `views/points` (V, P, 3), `views/observed`
    (V, n) over every grasp, `object/category`, `object/source`) and the mesh, byte for byte.

    Raises:
        DataFileError: the file cannot be read, or `check_object` refuses it.
    """
    src = source / rel
    g = read_grasp_file(src, source, load_extras=False)
    mesh = check_object(g)
    rng = np.random.default_rng([config.seed, zlib.crc32(src.stem.encode())])
    cloud = surface_cloud(mesh, config.cloud_points, rng)
    sdf_p, sdf_v = sdf_samples(mesh, config.sdf_points, rng)
    view_dirs, view_pts, observed = single_views(mesh, g.transforms, config.views, config.view_points, rng)

    mesh_rel = _mesh_rel(g, source)
    copy_if_changed(g.mesh_file, out / mesh_rel)
    with atomic_path(out / rel) as tmp:
        shutil.copyfile(src, tmp)
        with h5py.File(tmp, "a") as f:
            for key in ("cloud", "sdf", "views", "object/file", "object/category", "object/source"):
                if key in f:
                    del f[key]
            f["object/file"] = mesh_rel
            f["object/category"] = g.category
            f["object/source"] = f"acronym:{rel}"
            write_training_arrays(f, cloud, (sdf_p, sdf_v), (view_dirs, view_pts, observed))
    return _summary(g, rel)


def _summary(g: GraspFile, rel: str) -> dict[str, object]:
    name = parse_acronym_name(rel)
    return {"category": g.category, "mesh": name.mesh, "scale": g.scale, "labels": g.label_source,
            "n_grasps": len(g.success), "n_positive": int(g.success.sum())}  # fmt: skip


_NEEDED = ("cloud/points", "sdf/points", "sdf/values", "views/points", "views/observed")


def _prepared(rel: str, out: Path) -> dict[str, object] | None:
    """The summary of an object already prepared in `out`, None when it must be (re)made."""
    path = out / rel
    if not path.is_file():
        return None
    try:
        g = read_grasp_file(path, out, load_extras=False)
        with h5py.File(path, "r") as f:
            if not all(key in f for key in _NEEDED):
                return None
    except (DataFileError, OSError):
        return None
    return _summary(g, rel)


def _reason(exc: GraspBenchError) -> str:
    if isinstance(exc, UnusableObjectError):
        return exc.reason
    if isinstance(exc, MeshNotFoundError):
        return "mesh not found"
    return "unreadable"


def _prepare_task(rel: str, source: Path, out: Path, config: PrepareConfig) -> tuple[object, ...]:
    """`prepare_object` in a worker: ("ok", summary) or ("skip", reason, message) (an exception
    with extra fields does not survive the trip back to the parent)."""
    try:
        return ("ok", prepare_object(rel, source, out, config))
    except DataFileError as exc:
        return ("skip", _reason(exc), str(exc))


def _check_source_out(source: Path, out: Path) -> None:
    """Refuse an `out` that would write over the download.

    Raises:
        GraspBenchError: `source` has no `grasps/` folder, or `out` is the source folder.
    """
    if not (source / "grasps").is_dir():
        raise DataFileError(f"{source / 'grasps'}: grasp folder not found (want an ACRONYM folder: "
                            "grasps/*.h5 and meshes/)")
    if out.resolve() == source.resolve() or (out / "grasps").resolve() == (source / "grasps").resolve():
        raise GraspBenchError(f"--out {out} is the ACRONYM folder itself: its files would be replaced; "
                              "name a new folder (inside it is fine)")


def _grasp_files(folder: Path) -> list[str]:
    """The `grasps/*.h5` files of `folder` whose names are UTF-8 (`_unnamed_files` has the rest)."""
    return sorted(f"grasps/{p.name}" for p in (folder / "grasps").glob("*.h5") if _utf8(p.name))


def _utf8(name: str) -> bool:
    """Whether a file name read from the disk is UTF-8 (Python maps other bytes to surrogates)."""
    try:
        name.encode("utf-8")
    except UnicodeEncodeError:
        return False
    return True


def _unnamed_files(folder: Path) -> dict[str, tuple[str, str]]:
    """rel (non-UTF-8 bytes escaped) -> (reason, message) of each `grasps/*.h5` whose name is not
    UTF-8: a manifest (JSON) cannot list it, so it is skipped, not prepared."""
    skipped = {}
    for p in (folder / "grasps").glob("*.h5"):
        if not _utf8(p.name):
            shown = os.fsencode(p.name).decode("utf-8", "backslashreplace")
            skipped[f"grasps/{shown}"] = ("name not UTF-8", f"{folder / 'grasps'}/{shown}: the file name is "
                                          "not UTF-8, which a manifest cannot list; rename it")
    return skipped


def prepare_dataset(
    source: str | Path, out: str | Path, config: PrepareConfig = PrepareConfig(),
    workers: int = 1, progress: bool = True, on_skip: Callable[[str], None] | None = None,
    test_sources: Sequence[str | Path] = (),
) -> PrepareResult:
    """Prepare (or resume) every object of the listed categories of `source` (and of each
    `test_sources` folder) into `out` and write its manifest (see the module docstring).

    Args:
        source: the ACRONYM folder (`grasps/`, and the meshes `object/file` names, relative to it).
        out: the output folder (made if absent; never `source` itself).
        workers: processes (`sim.pool.WorkerPool`; 1: in this process).
        on_skip: called with the one-line message of each skipped object, as it is skipped.
        test_sources: more ACRONYM folders whose files are test objects only: ID categories' into
            `id`, OOD categories' into `ood` (`acronym_splits(test_files=...)`), none shares a mesh
            with `source`.
    Raises:
        GraspBenchError: `out` is a source, not a folder, or holds another dataset or one made
            with other settings; no file of the listed categories; a mesh in two folders; no
            object could be prepared.
    """
    source, out = Path(source), Path(out)
    tests = [Path(t) for t in test_sources]
    root_of: dict[str, Path] = {}
    for folder in [source, *tests]:
        _check_source_out(folder, out)
        for f in _grasp_files(folder):
            if f in root_of:  # one name is one mesh at one scale
                raise DataFileError(f"{f} is in both {root_of[f]} and {folder}; keep one of them")
            root_of[f] = folder
    files = [f for f, root in root_of.items() if root == source]
    test_files = [f for f, root in root_of.items() if root != source]
    held_out = config.held_out_fraction
    if held_out is None:
        held_out = 0.0 if tests else HELD_OUT_FRACTION
    splits = acronym_splits(files, config.id_categories, config.ood_categories,
                            held_out_fraction=held_out, seed=config.seed,
                            val_meshes=config.val_meshes, test_files=test_files)  # fmt: skip
    listed = sorted({f for v in splits.values() for f in v})
    if not listed:
        raise DataFileError(f"{source / 'grasps'}: no grasp file of the listed categories "
                            f"(ID {', '.join(config.id_categories) or 'none'}; OOD "
                            f"{', '.join(config.ood_categories) or 'none'})")
    stamp = config.stamp()
    check_build_stamp(make_out_dir(out), stamp, name=PREPARE_STAMP, command="prepare")
    for folder in ("grasps", "meshes"):  # the partial files of a run killed outright
        remove_stale_files(out / folder, recursive=True)
    in_splits = set(listed)
    unlisted = Counter(parse_acronym_name(f).category for f in root_of if f not in in_splits)
    objects: dict[str, dict[str, object]] = {}
    skipped: dict[str, tuple[str, str]] = {}
    for folder in [source, *tests]:
        for rel, (reason, message) in _unnamed_files(folder).items():
            skipped[rel] = (reason, message)
            if on_skip is not None:
                on_skip(message)
    todo = []
    for rel in listed:
        summary = _prepared(rel, out)
        if summary is None:
            todo.append(rel)
        else:
            objects[rel] = summary
    reused = len(objects)

    def finish(rel: str, outcome: tuple[object, ...]) -> None:
        if outcome[0] == "ok":
            objects[rel] = outcome[1]  # type: ignore[assignment]
        else:
            skipped[rel] = (str(outcome[1]), str(outcome[2]))
            if on_skip is not None:
                on_skip(str(outcome[2]))

    bar = tqdm(total=len(todo), desc="data prepare", unit="obj", disable=not progress or not todo)
    try:
        if workers <= 1:
            for rel in todo:
                bar.set_postfix_str(Path(rel).stem[:40])
                finish(rel, _prepare_task(rel, root_of[rel], out, config))
                bar.update()
        else:
            from grasp_bench.sim.pool import WorkerPool

            with WorkerPool(workers) as pool:
                futures = {rel: pool.submit(_prepare_task, rel, root_of[rel], out, config) for rel in todo}
                for rel, future in futures.items():
                    try:
                        finish(rel, future.result())
                    except WorkerCrashedError as exc:  # that object alone; a rerun retries it
                        finish(rel, ("skip", "worker died", f"{root_of[rel] / rel}: {exc}"))
                    bar.update()
    finally:
        bar.close()
    if not objects:
        first = next(iter(skipped.values()))[1]
        raise DataFileError(f"no object could be prepared ({len(skipped)} skipped); the first: {first}")
    manifest = write_manifest(out, {
        "format": MANIFEST_FORMAT,
        "name": "+".join(f"acronym:{folder.resolve().name}" for folder in [source, *tests]),
        "seed": config.seed,
        "mesh_root": ".",
        "splits": {s: [f for f in v if f in objects] for s, v in splits.items()},
        "objects": objects,
        "skipped": {rel: reason for rel, (reason, _) in sorted(skipped.items())},
        "categories": {"id": sorted(config.id_categories), "ood": sorted(config.ood_categories)},
        "held_out_fraction": held_out,
        "val_meshes": config.val_meshes,
        "prepare": stamp,
    })
    return PrepareResult(manifest, prepared=len(objects) - reused, reused=reused,
                         skipped=dict(sorted(skipped.items())), unlisted=dict(sorted(unlisted.items())))
