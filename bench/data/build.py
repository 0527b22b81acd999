"""`grasp-bench data build`: make the embedded dataset (procedural + pybullet_data objects).

Per object (deterministic for (seed, object), independent of the others, so a build resumes
by skipping objects whose h5 already exists):
mesh -> written as OBJ and read back (everything below uses the read-back mesh, i.e. exactly
what a loader sees) -> antipodal candidates + open-hand collision filter -> simulator labels
(positives and negatives) -> surface cloud, SDF samples, partial views -> one h5, written to a
temporary name and renamed.

A training-set build (`BuildConfig.wide_instances > 0`, `data build --train-set large`) makes
that many wide-mode `train` instances per ID category and copies the embedded dataset's `id`,
`ood` and `real` objects byte for byte, so that a model trained on it is tested on exactly the
objects of the published figures, from one self-contained folder.
"""

from __future__ import annotations

import json
import zlib
from collections.abc import Callable
from dataclasses import asdict, dataclass, replace
from pathlib import Path

import h5py
import numpy as np
import trimesh
from tqdm import tqdm

from grasp_bench.bench.core.atomic import atomic_path, copy_if_changed, remove_stale_files
from grasp_bench.bench.data.acronym import DataFileError, load_mesh, read_grasp_file
from grasp_bench.bench.data.antipodal import antipodal_candidates
from grasp_bench.bench.data.label import label_grasps, simulator_fingerprint
from grasp_bench.bench.data.manifest import (
    ID_CATEGORIES,
    MANIFEST_FORMAT,
    MANIFEST_NAME,
    OOD_CATEGORIES,
    Manifest,
    default_data_dir,
    load_manifest,
    write_manifest,
)
from grasp_bench.bench.data.real import REAL_OBJECTS, load_real_mesh
from grasp_bench.bench.data.shapes import make_object
from grasp_bench.bench.data.views import sdf_samples, single_views, surface_cloud, write_training_arrays
from grasp_bench.bench.core.errors import GraspBenchError

__all__ = [
    "BuildConfig", "ObjectSpec", "LARGE_TRAIN_INSTANCES", "LARGE_TRAIN_CANDIDATES", "plan_objects",
    "build_object", "write_object", "LabelledObject", "object_rng", "source_mesh", "copy_object",
    "for_each_object", "check_build_stamp",
    "build_dataset",
]  # fmt: skip

DENSITY = 150.0  # kg/m^3, ACRONYM's
FRICTION = 1.0
LARGE_TRAIN_INSTANCES = 30  # per ID category: 300 train objects (the paper trains on 374)
# Candidates per large-set object, not the embedded build's 500: labelling is most of an object's
# cost, and at seed 0 this gives 43 500 labelled grasps (37 389 positive, 2.2x the embedded train
# split's) in 51 min on 2 cores (bench/data/README.md).
LARGE_TRAIN_CANDIDATES = 150
_WIDE_STREAM = 1  # appended to a wide object's seed words: its own random stream


@dataclass(frozen=True)
class BuildConfig:
    """What `data build` makes.

    `objects_per_category` instances of each ID category (the last one of each goes to the
    `id` split when there are at least two), min(it, 2) of each OOD category, and
    min(2 * it, 10) pybullet_data objects. `wide_instances` > 0 makes a training-set build:
    that many wide-mode `train` instances per ID category replace the narrow ones, and the
    `id`, `ood`, `real` objects are the embedded dataset's, copied.
    """

    seed: int = 0
    candidates: int = 500  # ~40 min on 2 cores at the simulator's ~10-25 trials/s
    objects_per_category: int = 5
    cloud_points: int = 1024
    sdf_points: int = 2048
    views: int = 4
    view_points: int = 512
    orientations: int = 6
    wide_instances: int = 0

    def stamp(self) -> dict[str, object]:
        """The settings that `build.json` and the manifest record.

        `wide_instances` enters only when set, so that the embedded dataset's record (and
        its manifest hash) stays what it was.
        """
        d = asdict(self)
        if not self.wide_instances:
            del d["wide_instances"]
        return d


@dataclass(frozen=True)
class ObjectSpec:
    category: str
    index: int
    split: str  # train / id / ood / real
    wide: bool = False  # a wide-mode instance (`shapes.make_object(..., wide=True)`)

    @property
    def stem(self) -> str:
        if self.wide:
            return f"{self.category}_w{self.index:03d}_1.0"
        return f"{self.category}_{self.index:02d}_1.0"


def plan_objects(config: BuildConfig) -> list[ObjectSpec]:
    """Every object of a build, in build order."""
    if config.wide_instances:
        wide = [ObjectSpec(cat, i, "train", wide=True)
                for cat in ID_CATEGORIES for i in range(config.wide_instances)]  # fmt: skip
        return wide + [s for s in plan_objects(replace(config, wide_instances=0)) if s.split != "train"]
    k = config.objects_per_category
    specs = []
    for cat in ID_CATEGORIES:
        for i in range(k):
            specs.append(ObjectSpec(cat, i, "id" if k >= 2 and i == k - 1 else "train"))
    for cat in OOD_CATEGORIES:
        specs += [ObjectSpec(cat, i, "ood") for i in range(min(k, 2))]
    specs += [ObjectSpec(o.name, 0, "real") for o in REAL_OBJECTS[: min(2 * k, 10)]]
    return specs


def object_rng(config: BuildConfig, spec: ObjectSpec) -> np.random.Generator:
    words = [config.seed, zlib.crc32(spec.category.encode()), spec.index]
    return np.random.default_rng(words + [_WIDE_STREAM] if spec.wide else words)


def source_mesh(spec: ObjectSpec, rng: np.random.Generator) -> tuple[trimesh.Trimesh, str]:
    if spec.split == "real":
        obj = next(o for o in REAL_OBJECTS if o.name == spec.category)
        return load_real_mesh(obj), f"pybullet_data:{obj.file}"
    if spec.wide:
        return make_object(spec.category, rng, wide=True), f"procedural-wide:{spec.category}"
    return make_object(spec.category, rng), f"procedural:{spec.category}"


def _write_mesh(mesh: trimesh.Trimesh, path: Path) -> None:
    with atomic_path(path) as tmp:
        tmp.write_text(mesh.export(file_type="obj", include_normals=False, digits=7))


def build_object(
    spec: ObjectSpec, out: Path, config: BuildConfig, workers: int | None = 1
) -> dict[str, object]:
    """Make, label and write one object; returns its manifest summary."""
    rng = object_rng(config, spec)
    mesh0, source = source_mesh(spec, rng)
    mesh_rel = f"meshes/{spec.category}/{spec.stem}.obj"
    _write_mesh(mesh0, out / mesh_rel)
    mesh = load_mesh(out / mesh_rel)
    if not mesh.is_watertight:
        raise DataFileError(f"{out / mesh_rel}: written mesh is not watertight")
    grasps = antipodal_candidates(mesh, config.candidates, rng, config.orientations)
    grasps = grasps.astype(np.float32).astype(np.float64)  # label exactly what is stored
    success, reasons = label_grasps(
        mesh, grasps, name=spec.stem, mass=DENSITY * float(mesh.volume), friction=FRICTION, workers=workers
    )
    return write_object(spec, out, LabelledObject(mesh_rel, mesh, source, grasps, success, reasons), rng, config)


@dataclass(frozen=True)
class LabelledObject:
    """What only the simulator and the mesh generator make of one object.

    Attributes:
        mesh_rel: the mesh file, relative to the dataset folder (written already).
        mesh: that file, as loaders read it.
        source: `object/source`, e.g. `procedural-wide:Mug`.
        grasps: (n, 4, 4) candidates, float32 values.
        success: (n,) simulator verdicts; reasons: (n,) their failure reasons.
    """

    mesh_rel: str
    mesh: trimesh.Trimesh
    source: str
    grasps: np.ndarray
    success: np.ndarray
    reasons: list[str]


ViewMaker = Callable[[trimesh.Trimesh, np.ndarray, np.random.Generator], tuple[np.ndarray, np.ndarray, np.ndarray]]


def write_object(spec: ObjectSpec, out: Path, obj: LabelledObject, rng: np.random.Generator, config: BuildConfig,
                 views: ViewMaker | None = None) -> dict[str, object]:  # fmt: skip
    """Draw an object's surface cloud, SDF samples and single views from `rng` (in that order)
    and write its h5 file; returns its manifest summary.

    Args:
        rng: the object's generator, as the candidates left it.
        views: `(mesh, grasps, rng) -> (directions, points, observed)` (default: `single_views`
            with the config's sizes); a restore passes one that reuses stored ray hits.
    """
    mesh, grasps = obj.mesh, obj.grasps
    cloud = surface_cloud(mesh, config.cloud_points, rng)
    sdf_p, sdf_v = sdf_samples(mesh, config.sdf_points, rng)
    if views is None:
        view_dirs, view_pts, observed = single_views(mesh, grasps, config.views, config.view_points, rng)
    else:
        view_dirs, view_pts, observed = views(mesh, grasps, rng)
    mass = DENSITY * float(mesh.volume)
    path = out / "grasps" / f"{spec.stem}.h5"
    z = {"compression": "gzip", "shuffle": True}
    with atomic_path(path) as tmp, h5py.File(tmp, "w") as f:
        # float32 keeps R orthonormal to ~1e-7, far inside the simulator's 1e-4 tolerance.
        f.create_dataset("grasps/transforms", data=grasps.astype(np.float32), **z)
        q = "grasps/qualities/pybullet/"
        f.create_dataset(q + "object_in_gripper", data=obj.success.astype(np.int8), **z)
        f.create_dataset(q + "reason", data=np.array(obj.reasons, dtype="S24"), **z)
        f["gripper/type"] = "panda"
        f["gripper/configuration"] = np.array([0.04])
        f["object/file"] = obj.mesh_rel
        f["object/scale"] = 1.0
        f["object/mass"] = mass
        f["object/density"] = DENSITY
        f["object/friction"] = FRICTION
        f["object/volume"] = float(mesh.volume)
        f["object/com"] = np.asarray(mesh.center_mass)
        f["object/category"] = spec.category
        f["object/source"] = obj.source
        write_training_arrays(f, cloud, (sdf_p, sdf_v), (view_dirs, view_pts, observed))
    return _summary(spec, len(grasps), int(obj.success.sum()))


def _summary(spec: ObjectSpec, n: int, n_pos: int) -> dict[str, object]:
    return {"category": spec.category, "n_grasps": n, "n_positive": n_pos}


BUILD_STAMP = "build.json"


def check_build_stamp(out: Path, stamp: dict[str, object], *, name: str = BUILD_STAMP,
                      command: str = "build") -> None:
    """Resume only a build made with the same settings: `out/<name>` records them.

    Shared by `data build` (`build.json`) and `data prepare` (`prepare.json`, `command="prepare"`).

    Raises:
        GraspBenchError: `out` holds objects from another build (other seed, candidates,
            simulator, ...), or grasp files or a manifest with no record of how they were made.
    """
    path = out / name
    if path.is_file():
        recorded = json.loads(path.read_text())
        if recorded != json.loads(json.dumps(stamp)):
            changed = sorted(k for k in {*recorded, *stamp} if recorded.get(k) != stamp.get(k))
            raise GraspBenchError(
                f"{out} was made with other settings ({', '.join(changed)} differ); "
                f"{command} into a new --out or delete it"
            )
        return
    if any((out / "grasps").glob("*.h5")) or (command != "build" and (out / MANIFEST_NAME).exists()):
        raise GraspBenchError(f"{out} holds a dataset but no {name}; {command} into a new --out")
    out.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(stamp, sort_keys=True, indent=1) + "\n")


def copy_object(spec: ObjectSpec, out: Path, source: Manifest) -> dict[str, object]:
    """Copy one of `source`'s objects (h5 file and mesh, byte for byte); its manifest summary.

    Raises:
        GraspBenchError: `source` does not list the object in the same split.
    """
    rel = f"grasps/{spec.stem}.h5"
    if rel not in source.data["splits"].get(spec.split, []):
        raise GraspBenchError(f"{source.root}: no {spec.split} object {spec.stem} to copy")
    with h5py.File(source.root / rel, "r") as f:
        mesh_rel = f["object/file"][()].decode()
    copy_if_changed(source.mesh_root / mesh_rel, out / mesh_rel)
    copy_if_changed(source.root / rel, out / rel)
    return dict(source.data["objects"][rel])


def for_each_object(make: Callable[..., dict[str, object]], todo: list[ObjectSpec], workers: int, progress: bool,
                    desc: str = "data build", one_process_args: tuple = (),
                    pool_args: tuple = ()) -> dict[str, dict[str, object]]:  # fmt: skip
    """`make(spec, *args)` for every object of `todo`, `workers` objects at a time in as many
    processes (1: in this process, with `one_process_args`; else with `pool_args`); every object
    depends on (seed, object) alone, so the files do not depend on `workers`. Returns each
    object's manifest summary by its h5 path."""
    objects: dict[str, dict[str, object]] = {}
    bar = tqdm(total=len(todo), desc=desc, unit="obj", disable=not progress or not todo)
    try:
        if workers == 1 or len(todo) <= 1:
            for spec in todo:
                bar.set_postfix_str(spec.stem)
                objects[f"grasps/{spec.stem}.h5"] = make(spec, *one_process_args)
                bar.update()
            return objects
        from grasp_bench.sim.pool import WorkerPool

        with WorkerPool(workers) as pool:
            futures = [(spec, pool.submit(make, spec, *pool_args)) for spec in todo]
            for spec, future in futures:
                objects[f"grasps/{spec.stem}.h5"] = future.result()  # an object's h5 is written
                bar.set_postfix_str(spec.stem)  # before its future completes: a rerun resumes
                bar.update()
    finally:
        bar.close()
    return objects


def build_dataset(
    out: str | Path, config: BuildConfig = BuildConfig(), workers: int | None = 1,
    progress: bool = True, specs: list[ObjectSpec] | None = None,
) -> Manifest:
    """Build (or resume) the dataset in `out` and write its manifest.

    Objects whose h5 exists and reads cleanly are kept; the rest are (re)made. In a
    training-set build every non-`train` object is copied from the embedded dataset.

    Args:
        workers: objects built at once, in that many processes with one simulator each (1:
            one object at a time in this process; `None`: 1). Labels do not depend on it.
        specs: build only these objects (default `plan_objects(config)`).
    """
    out = Path(out)
    stamp = {**config.stamp(), "simulator": simulator_fingerprint()}
    source = load_manifest(default_data_dir()) if config.wide_instances else None
    if source is not None:
        stamp["embedded"] = source.hash  # a relabelled embedded dataset is another build
    check_build_stamp(out, stamp)
    for folder in ("grasps", "meshes"):  # the partial files of a run killed outright
        remove_stale_files(out / folder, recursive=True)
    specs = plan_objects(config) if specs is None else specs
    objects: dict[str, dict[str, object]] = {}  # the manifest sorts its keys
    todo: list[ObjectSpec] = []
    for spec in specs:
        rel = f"grasps/{spec.stem}.h5"
        if source is not None and spec.split != "train":
            objects[rel] = copy_object(spec, out, source)
            continue
        try:
            g = read_grasp_file(out / rel, out, load_extras=False)
            objects[rel] = _summary(spec, len(g.success), int(g.success.sum()))
        except DataFileError:
            todo.append(spec)
    # One simulator process per object labels it; alone, the object may use every worker.
    objects.update(for_each_object(build_object, todo, workers or 1, progress,
                                   one_process_args=(out, config, workers or 1), pool_args=(out, config, 1)))
    splits = {s: sorted(f"grasps/{p.stem}.h5" for p in specs if p.split == s)
              for s in ("train", "id", "ood", "real")}  # fmt: skip
    data = {
        "format": MANIFEST_FORMAT,
        "name": "large" if config.wide_instances else "embedded",
        "seed": config.seed,
        "mesh_root": ".",
        "splits": splits,
        "objects": objects,
        "build": stamp,
    }
    return write_manifest(out, data)
