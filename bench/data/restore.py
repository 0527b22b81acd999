"""The large training set from its shipped labels, in minutes instead of a full build's 40.

A full build (`data build --train-set large`) spends nearly all its time in the simulator,
labelling 150 candidates on each of 300 objects, and the rest mostly casting the single views'
ray grids. The labels pack (`LABELS_FILE`, made by `pack_labels` from a full build) keeps, per
`train` object, what cannot be made again cheaply or not on every machine:

* the mesh file as the build wrote it (xz-compressed): manifold3d's triangulation of a boolean
  result differs between builds of the library, so a regenerated mesh could differ;
* the candidates (float32, as stored), the simulator's verdicts and failure reasons;
* the state of the object's random generator after its candidates were drawn, so the cloud,
  SDF samples and views that follow are the same draws;
* which rays of each view's grid hit the mesh, and each grasp's observed mask (both need every
  ray cast; with them only the picked rays are cast again, `views.views_from_hit_rays`);
* a digest of each of the full build's arrays, so every restored file is checked against the build.

`restore_large_set` writes the same folder as a full build: the same h5 arrays and mesh bytes,
the same `build.json` and the same manifest (its hash is checked against the pack's), the `id`,
`ood` and `real` objects copied from the embedded dataset as a build copies them. A pack whose
sha256 is not `LABELS_SHA256` (damaged, or made by another build) is refused before anything is
written; each file is written to a temporary name and renamed, the manifest last, so an
interrupted restore leaves nothing half-written and resumes where it stopped.
"""

from __future__ import annotations

import hashlib
import json
import lzma
from dataclasses import dataclass, fields
from pathlib import Path
from typing import Any

import h5py
import numpy as np

from grasp_bench.bench.core.atomic import atomic_path, remove_stale_files
from grasp_bench.bench.core.errors import GraspBenchError
from grasp_bench.bench.core.hashing import file_sha256
from grasp_bench.bench.data.acronym import DataFileError, load_mesh
from grasp_bench.bench.data.build import (
    BuildConfig,
    LabelledObject,
    ObjectSpec,
    check_build_stamp,
    copy_object,
    for_each_object,
    object_rng,
    plan_objects,
    source_mesh,
    write_object,
)
from grasp_bench.bench.data.manifest import Manifest, default_data_dir, load_manifest, write_manifest
from grasp_bench.bench.data.views import sdf_samples, single_views, surface_cloud, views_from_hit_rays

__all__ = ["LABELS_FILE", "LABELS_SHA256", "PACK_FORMAT", "LABEL_ARRAYS", "DRAWN_ARRAYS", "REPORT_NAME", "pack_labels",
           "write_pack", "restore_large_set", "check_labels_file", "array_digests"]

LABELS_FILE = Path(__file__).resolve().parent / "large_labels.h5"
# sha256 of LABELS_FILE: a pack that is not this file is refused (damaged, or another build's).
LABELS_SHA256 = "43f95e93cac43086d57ebd2f563f04562ac7dc3cdb0b4e82ae863b8a7133b5e4"
PACK_FORMAT = "grasp-bench-large-labels/1"
# What a restore copies from the pack (it can only differ by a fault) and what it draws again
# (it can differ where this machine's arithmetic differs from the build's, in the last bits).
LABEL_ARRAYS = ("grasps/transforms", "grasps/qualities/pybullet/object_in_gripper", "grasps/qualities/pybullet/reason",
                "views/observed")
DRAWN_ARRAYS = ("cloud/points", "sdf/points", "sdf/values", "views/directions", "views/points")
_ARRAYS = LABEL_ARRAYS + DRAWN_ARRAYS
REPORT_NAME = "restore.json"


def array_digests(h5_path: Path) -> dict[str, str]:
    """sha256 of each of an object file's arrays (`_ARRAYS`: dtype, shape and bytes), what a
    restore must reproduce of a full build's file (h5 containers may differ in layout, never in data)."""
    digests = {}
    with h5py.File(h5_path, "r") as f:
        for key in _ARRAYS:
            data = np.ascontiguousarray(f[key][()])
            digest = hashlib.sha256(f"{data.dtype.str}:{data.shape};".encode())
            digest.update(data.tobytes())
            digests[key] = digest.hexdigest()
    return digests


def _config_of(stamp: dict[str, Any]) -> BuildConfig:
    """The `BuildConfig` a build stamp records."""
    names = {f.name for f in fields(BuildConfig)}
    return BuildConfig(**{k: v for k, v in stamp.items() if k in names})


def _planned_files(config: BuildConfig) -> dict[str, ObjectSpec]:
    """Every object a build with `config` makes, by its file (`grasps/STEM.h5`)."""
    return {f"grasps/{spec.stem}.h5": spec for spec in plan_objects(config)}


def _train_spec(rel: str, planned: dict[str, ObjectSpec]) -> ObjectSpec:
    spec = planned.get(rel)
    if spec is None or spec.split != "train":
        raise GraspBenchError(f"the labels pack lists {Path(rel).stem}, which no build with its settings makes")
    return spec


def _differing(found: dict[str, str], wanted: dict[str, str]) -> tuple[list[str], list[str]]:
    """(the copied arrays, the drawn arrays) whose digests in `found` are not those in `wanted`."""
    return ([k for k in LABEL_ARRAYS if found[k] != wanted[k]], [k for k in DRAWN_ARRAYS if found[k] != wanted[k]])


# -- making the pack from a full build ---------------------------------------------------------------


def _pack_object(spec: ObjectSpec, data_dir: Path, config: BuildConfig) -> dict[str, Any]:
    """Replay one object's generator against its built file and collect what the pack keeps.

    Raises:
        GraspBenchError: the replay does not reproduce the file (then a restore could not either).
    """
    from grasp_bench.bench.data.antipodal import antipodal_candidates

    path = data_dir / "grasps" / f"{spec.stem}.h5"
    with h5py.File(path, "r") as f:
        mesh_rel, source = f["object/file"][()].decode(), f["object/source"][()].decode()
        stored = {key: f[key][()] for key in _ARRAYS}
    mesh_bytes = (data_dir / mesh_rel).read_bytes()
    rng = object_rng(config, spec)
    source_mesh(spec, rng)  # its draws come first; the mesh itself is the file's
    mesh = load_mesh(data_dir / mesh_rel)
    grasps = antipodal_candidates(mesh, config.candidates, rng, config.orientations).astype(np.float32)
    if not np.array_equal(grasps, stored["grasps/transforms"]):
        raise GraspBenchError(f"{path}: its candidates are not what its generator draws on this machine")
    state = rng.bit_generator.state
    cloud = surface_cloud(mesh, config.cloud_points, rng)
    sdf = sdf_samples(mesh, config.sdf_points, rng)
    *views, hit_rays = single_views(mesh, grasps.astype(np.float64), config.views, config.view_points, rng,
                                    with_hit_rays=True)  # fmt: skip
    made = {"cloud/points": cloud, "sdf/points": sdf[0], "sdf/values": sdf[1], "views/directions": views[0],
            "views/points": views[1], "views/observed": views[2]}  # fmt: skip
    for key, value in made.items():
        if not np.array_equal(value, stored[key]):
            raise GraspBenchError(f"{path}: {key} is not what its generator draws on this machine")
    return {
        "stem": spec.stem, "mesh_rel": mesh_rel, "source": source, "mesh_xz": lzma.compress(mesh_bytes, preset=9 | lzma.PRESET_EXTREME),
        "transforms": stored["grasps/transforms"][:, :3, :], "success": stored["grasps/qualities/pybullet/object_in_gripper"],
        "reason": stored["grasps/qualities/pybullet/reason"], "rng_state": json.dumps(state),
        "hit_rays": np.packbits(hit_rays, axis=1), "observed": np.packbits(views[2], axis=1),
        "digest": json.dumps(array_digests(path), sort_keys=True),
    }  # fmt: skip


def pack_labels(data_dir: str | Path, out: str | Path, workers: int = 1, progress: bool = True) -> str:
    """Write the labels pack of a full large-set build in `data_dir` to `out`; its sha256.

    Every object is replayed first (its candidates, cloud, SDF and views drawn again and compared
    with its file), so a pack is only made where a restore reproduces the build.
    """
    data_dir, out = Path(data_dir), Path(out)
    manifest = load_manifest(data_dir)
    if manifest.data.get("name") != "large":
        raise GraspBenchError(f"{data_dir} is not a large training set build (manifest name "
                              f"{manifest.data.get('name')!r})")
    config = _config_of(manifest.data["build"])
    planned = _planned_files(config)
    specs = [_train_spec(rel, planned) for rel in manifest.data["splits"]["train"]]
    packed = for_each_object(_pack_object, specs, workers, progress, desc="pack labels",
                             one_process_args=(data_dir, config), pool_args=(data_dir, config))  # fmt: skip
    write_pack(out, manifest, [packed[f"grasps/{spec.stem}.h5"] for spec in specs])
    return file_sha256(out)


# Per-object fields of the pack, each one flat dataset over all objects (an h5 group per object
# would cost more in h5 bookkeeping than its data): strings, and arrays cut by offsets.
_STRINGS = ("stem", "mesh_rel", "source", "rng_state", "digest")
_PER_GRASP = ("transforms", "success", "reason")


def write_pack(out: Path, manifest: Manifest, items: list[dict[str, Any]]) -> None:
    """Write the pack of `items` (`_pack_object`'s, in manifest order) atomically; the same items
    give the same bytes."""
    z = {"compression": "gzip", "shuffle": True, "compression_opts": 9}
    with atomic_path(out) as tmp, h5py.File(tmp, "w", track_order=True) as f:
        f.attrs["format"] = PACK_FORMAT
        f.attrs["manifest"] = json.dumps(manifest.data, sort_keys=True)
        f.attrs["manifest_hash"] = manifest.hash
        for key in _STRINGS:
            f.create_dataset(key, data=np.array([item[key].encode() for item in items], dtype=bytes), **z)
        meshes = [np.frombuffer(item["mesh_xz"], dtype=np.uint8) for item in items]
        f.create_dataset("mesh_xz", data=np.concatenate(meshes))  # xz already
        f.create_dataset("mesh_offsets", data=np.cumsum([0] + [len(m) for m in meshes]), **z)
        f.create_dataset("grasp_offsets", data=np.cumsum([0] + [len(item["success"]) for item in items]), **z)
        for key in _PER_GRASP:
            f.create_dataset(key, data=np.concatenate([item[key] for item in items]), **z)
        # (sum n, V): grasp i's observed flag in each view; (objects, V, R / 8): the hit rays, packed.
        f.create_dataset("observed", data=np.concatenate([np.unpackbits(item["observed"], axis=1,
                         count=len(item["success"])).T for item in items]), **z)  # fmt: skip
        f.create_dataset("hit_rays", data=np.stack([item["hit_rays"] for item in items]), **z)
        f.attrs["rays_per_view"] = 8 * items[0]["hit_rays"].shape[1]


# -- restoring ------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class _PackedObject:
    """One object of the pack, as a restore reads it."""

    stem: str
    mesh_rel: str
    source: str
    mesh_bytes: bytes
    grasps: np.ndarray  # (n, 4, 4) float64 of the stored float32 values
    success: np.ndarray
    reasons: list[str]
    rng_state: dict[str, Any]
    hit_rays: np.ndarray  # (V, R) bool
    observed: np.ndarray  # (V, n) bool
    digests: dict[str, str]


def _read_packed(pack: Path, stem: str) -> _PackedObject:
    with h5py.File(pack, "r") as f:
        i = int(np.flatnonzero(f["stem"][()] == stem.encode())[0])
        strings = {key: f[key][i].decode() for key in _STRINGS}
        a, b = f["mesh_offsets"][i : i + 2]
        g0, g1 = f["grasp_offsets"][i : i + 2]
        top = f["transforms"][g0:g1].astype(np.float32)
        grasps = np.zeros((len(top), 4, 4), dtype=np.float32)
        grasps[:, :3], grasps[:, 3, 3] = top, 1.0
        rays = int(f.attrs["rays_per_view"])
        return _PackedObject(
            stem, strings["mesh_rel"], strings["source"], lzma.decompress(f["mesh_xz"][a:b].tobytes()),
            grasps.astype(np.float64), f["success"][g0:g1], [r.decode() for r in f["reason"][g0:g1]],
            json.loads(strings["rng_state"]), np.unpackbits(f["hit_rays"][i], axis=1, count=rays).astype(bool),
            f["observed"][g0:g1].T.astype(bool), json.loads(strings["digest"]),
        )  # fmt: skip


def _restore_object(spec: ObjectSpec, out: Path, pack: Path, config: BuildConfig,
                    exact: bool) -> dict[str, object]:  # fmt: skip
    """Write one object's mesh and h5 file from the pack; returns its manifest summary, with
    `drawn_otherwise`: the drawn arrays that differ from the full build's (`DRAWN_ARRAYS`).

    Raises:
        GraspBenchError: a copied array differs (a fault), or with `exact` a drawn one does (this
            machine's arithmetic differs from the build's); the file is removed again.
    """
    item = _read_packed(pack, spec.stem)
    mesh_path = out / item.mesh_rel
    with atomic_path(mesh_path) as tmp:
        tmp.write_bytes(item.mesh_bytes)
    mesh = load_mesh(mesh_path)
    rng = np.random.default_rng()
    rng.bit_generator.state = item.rng_state

    def views(mesh_: Any, grasps: np.ndarray, rng_: np.random.Generator) -> tuple[np.ndarray, ...]:
        dirs, points = views_from_hit_rays(mesh_, item.hit_rays, config.view_points, rng_)
        return dirs, points, item.observed

    summary = write_object(spec, out, LabelledObject(item.mesh_rel, mesh, item.source, item.grasps, item.success,
                                                     item.reasons), rng, config, views=views)  # fmt: skip
    path = out / "grasps" / f"{spec.stem}.h5"
    copied, drawn = _differing(array_digests(path), item.digests)
    if copied or (exact and drawn):
        path.unlink()
        raise GraspBenchError(f"{path}: restored {', '.join(copied + drawn)} differ from the full build's"
                              + ("" if copied else
                                 " (this machine draws them otherwise in the last bits; leave out --exact to keep "
                                 "them, or build the set with `grasp-bench data build --train-set large`)"))
    return {**summary, "drawn_otherwise": drawn}


def check_labels_file(pack: Path, expected: str | None) -> dict[str, Any]:
    """The pack's manifest after checking the file: present, the expected sha256 (None: any),
    this format.

    Raises:
        GraspBenchError: missing, damaged or another pack (nothing has been written yet).
    """
    if not pack.is_file():
        raise GraspBenchError(f"no labels pack at {pack}; build the large set with "
                              "`grasp-bench data build --train-set large` instead")
    if expected is not None and (found := file_sha256(pack)) != expected:
        raise GraspBenchError(f"{pack} is damaged or not this version's labels pack (sha256 {found[:16]}..., "
                              f"expected {expected[:16]}...); restore the file from the repository "
                              "(`git checkout -- bench/data/large_labels.h5`) or build the set")
    with h5py.File(pack, "r") as f:
        if f.attrs.get("format") != PACK_FORMAT:
            raise GraspBenchError(f"{pack} is not a {PACK_FORMAT} labels pack")
        return json.loads(f.attrs["manifest"]) | {"_hash": str(f.attrs["manifest_hash"])}


def restore_large_set(out: str | Path, workers: int = 1, progress: bool = True, pack: Path | None = None,
                      expected_sha256: str | None = None, exact: bool = False) -> Manifest:  # fmt: skip
    """Write the large training set into `out` from the labels pack (resumable); its manifest,
    whose hash is the full build's.

    Args:
        pack: the labels pack (default: the shipped `LABELS_FILE`, checked against `LABELS_SHA256`).
        expected_sha256: the sha256 another `pack` must have (None: any).
        exact: refuse a file whose drawn arrays differ from the build's in the last bits (another
            CPU's or library's arithmetic; the default keeps it and lists it in `restore.json`).

    Raises:
        GraspBenchError: a damaged pack, an embedded dataset other than the one the pack was made
            with, `out` holding another build, or a restored file that differs from the build's.
    """
    out = Path(out)
    if pack is None:
        pack, expected_sha256 = LABELS_FILE, LABELS_SHA256
    data = check_labels_file(pack, expected_sha256)
    expected_hash = data.pop("_hash")
    stamp = data["build"]
    source = load_manifest(default_data_dir())
    if stamp.get("embedded") != source.hash:
        raise GraspBenchError("the labels pack was made with another embedded dataset (its `id`, `ood` and "
                              "`real` objects would not be the ones the pack's manifest names); build the set")
    config = _config_of(stamp)
    check_build_stamp(out, stamp)
    for folder in ("grasps", "meshes"):  # the partial files of a run killed outright
        remove_stale_files(out / folder, recursive=True)
    objects: dict[str, dict[str, object]] = {}
    todo = []
    planned = _planned_files(config)
    for split, rels in data["splits"].items():
        for rel in rels:
            if split != "train":
                objects[rel] = copy_object(planned[rel], out, source)
                continue
            spec = _train_spec(rel, planned)
            try:  # restored before: its copied arrays are the pack's
                copied, drawn = _differing(array_digests(out / rel), _read_packed(pack, spec.stem).digests)
                if not copied and not (exact and drawn):
                    objects[rel] = {**data["objects"][rel], "drawn_otherwise": drawn}
                    continue
            except (OSError, KeyError, DataFileError):
                pass
            todo.append(spec)
    args = (out, pack, config, exact)
    objects.update(for_each_object(_restore_object, todo, workers, progress, desc="restore large set",
                                   one_process_args=args, pool_args=args))  # fmt: skip
    otherwise = {Path(rel).stem: o.pop("drawn_otherwise") for rel, o in objects.items() if "drawn_otherwise" in o}
    report = {"objects": len(otherwise), "identical": sum(not v for v in otherwise.values()),
              "drawn_otherwise": {stem: keys for stem, keys in sorted(otherwise.items()) if keys}}
    with atomic_path(out / REPORT_NAME) as tmp:
        tmp.write_text(json.dumps(report, indent=1) + "\n")
    manifest = write_manifest(out, {**data, "objects": {k: objects[k] for k in sorted(objects)}})
    if manifest.hash != expected_hash:
        raise GraspBenchError(f"{out}: the restored manifest's hash {manifest.hash[:16]}... is not the full "
                              f"build's {expected_hash[:16]}...")
    return manifest
