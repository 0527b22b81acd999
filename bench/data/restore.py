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
* a digest of the full build's arrays, so every restored file is checked against the build.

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

__all__ = ["LABELS_FILE", "LABELS_SHA256", "PACK_FORMAT", "pack_labels", "restore_large_set", "check_labels_file",
           "array_digest"]

LABELS_FILE = Path(__file__).resolve().parent / "large_labels.h5"
# sha256 of LABELS_FILE: a pack that is not this file is refused (damaged, or another build's).
LABELS_SHA256 = "0" * 64
PACK_FORMAT = "grasp-bench-large-labels/1"
_ARRAYS = ("cloud/points", "sdf/points", "sdf/values", "views/directions", "views/points", "views/observed",
           "grasps/transforms", "grasps/qualities/pybullet/object_in_gripper", "grasps/qualities/pybullet/reason")


def array_digest(h5_path: Path) -> str:
    """sha256 over an object file's arrays (`_ARRAYS`, dtype, shape and bytes): what a restore
    must reproduce of a full build's file (h5 containers may differ in layout, never in data)."""
    digest = hashlib.sha256()
    with h5py.File(h5_path, "r") as f:
        for key in _ARRAYS:
            data = np.ascontiguousarray(f[key][()])
            digest.update(f"{key}:{data.dtype.str}:{data.shape};".encode())
            digest.update(data.tobytes())
    return digest.hexdigest()


def _file_sha256(path: Path) -> str:
    digest = hashlib.sha256()
    with open(path, "rb") as f:
        for chunk in iter(lambda: f.read(1 << 20), b""):
            digest.update(chunk)
    return digest.hexdigest()


def _config_of(stamp: dict[str, Any]) -> BuildConfig:
    """The `BuildConfig` a build stamp records."""
    names = {f.name for f in fields(BuildConfig)}
    return BuildConfig(**{k: v for k, v in stamp.items() if k in names})


def _spec_of(stem: str, config: BuildConfig) -> ObjectSpec:
    for spec in plan_objects(config):
        if spec.stem == stem and spec.split == "train":
            return spec
    raise GraspBenchError(f"the labels pack lists {stem}, which no build with its settings makes")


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
        "digest": array_digest(path),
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
    specs = [_spec_of(Path(rel).stem, config) for rel in manifest.data["splits"]["train"]]
    packed = for_each_object(_pack_object, specs, workers, progress, desc="pack labels",
                             one_process_args=(data_dir, config), pool_args=(data_dir, config))  # fmt: skip
    z = {"compression": "gzip", "shuffle": True, "compression_opts": 9}
    with atomic_path(out) as tmp, h5py.File(tmp, "w", track_order=True) as f:
        f.attrs["format"] = PACK_FORMAT
        f.attrs["manifest"] = json.dumps(manifest.data, sort_keys=True)
        f.attrs["manifest_hash"] = manifest.hash
        for spec in specs:
            item = packed[f"grasps/{spec.stem}.h5"]
            g = f.create_group(f"objects/{spec.stem}")
            g.attrs.update({k: item[k] for k in ("mesh_rel", "source", "rng_state", "digest")})
            g.attrs["n_views"], g.attrs["n_grasps"] = len(item["hit_rays"]), len(item["success"])
            g.attrs["rays_per_view"] = 8 * item["hit_rays"].shape[1]
            g.create_dataset("mesh_xz", data=np.frombuffer(item["mesh_xz"], dtype=np.uint8))
            for key in ("transforms", "success", "reason", "hit_rays", "observed"):
                g.create_dataset(key, data=item[key], **z)
    return _file_sha256(out)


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
    digest: str


def _read_packed(pack: Path, stem: str) -> _PackedObject:
    with h5py.File(pack, "r") as f:
        g = f[f"objects/{stem}"]
        n, rays = int(g.attrs["n_grasps"]), int(g.attrs["rays_per_view"])
        top = g["transforms"][()].astype(np.float32)
        grasps = np.zeros((len(top), 4, 4), dtype=np.float32)
        grasps[:, :3], grasps[:, 3, 3] = top, 1.0
        return _PackedObject(
            stem, str(g.attrs["mesh_rel"]), str(g.attrs["source"]), lzma.decompress(g["mesh_xz"][()].tobytes()),
            grasps.astype(np.float64), g["success"][()], [r.decode() for r in g["reason"][()]],
            json.loads(g.attrs["rng_state"]), np.unpackbits(g["hit_rays"][()], axis=1, count=rays).astype(bool),
            np.unpackbits(g["observed"][()], axis=1, count=n).astype(bool), str(g.attrs["digest"]),
        )  # fmt: skip


def _restore_object(spec: ObjectSpec, out: Path, pack: Path, config: BuildConfig) -> dict[str, object]:
    """Write one object's mesh and h5 file from the pack; returns its manifest summary.

    Raises:
        GraspBenchError: the written file's arrays are not the full build's (other library
            builds draw or cast differently; the file is removed again).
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
    if array_digest(path) != item.digest:
        path.unlink()
        raise GraspBenchError(f"{path}: the restored arrays differ from the full build's (this machine's numpy, "
                              "trimesh or ray caster draw them otherwise); build the set with "
                              "`grasp-bench data build --train-set large` instead")
    return summary


def check_labels_file(pack: Path, expected: str | None) -> dict[str, Any]:
    """The pack's manifest after checking the file: present, the expected sha256 (None: any),
    this format.

    Raises:
        GraspBenchError: missing, damaged or another pack (nothing has been written yet).
    """
    if not pack.is_file():
        raise GraspBenchError(f"no labels pack at {pack}; build the large set with "
                              "`grasp-bench data build --train-set large` instead")
    if expected is not None and (found := _file_sha256(pack)) != expected:
        raise GraspBenchError(f"{pack} is damaged or not this version's labels pack (sha256 {found[:16]}..., "
                              f"expected {expected[:16]}...); restore the file from the repository "
                              "(`git checkout -- bench/data/large_labels.h5`) or build the set")
    with h5py.File(pack, "r") as f:
        if f.attrs.get("format") != PACK_FORMAT:
            raise GraspBenchError(f"{pack} is not a {PACK_FORMAT} labels pack")
        return json.loads(f.attrs["manifest"]) | {"_hash": str(f.attrs["manifest_hash"])}


def restore_large_set(out: str | Path, workers: int = 1, progress: bool = True, pack: Path | None = None,
                      expected_sha256: str | None = None) -> Manifest:  # fmt: skip
    """Write the large training set into `out` from the labels pack (resumable); its manifest,
    whose hash is the full build's.

    Args:
        pack: the labels pack (default: the shipped `LABELS_FILE`, checked against `LABELS_SHA256`).
        expected_sha256: the sha256 another `pack` must have (None: any).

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
    for split, rels in data["splits"].items():
        for rel in rels:
            spec = _spec_of(Path(rel).stem, config) if split == "train" else None
            if spec is None:
                test_spec = next(s for s in plan_objects(config) if f"grasps/{s.stem}.h5" == rel)
                objects[rel] = copy_object(test_spec, out, source)
                continue
            try:
                if array_digest(out / rel) == _read_packed(pack, spec.stem).digest:
                    objects[rel] = dict(data["objects"][rel])
                    continue
            except (OSError, KeyError, DataFileError):
                pass
            todo.append(spec)
    objects.update(for_each_object(_restore_object, todo, workers, progress, desc="restore large set",
                                   one_process_args=(out, pack, config), pool_args=(out, pack, config)))  # fmt: skip
    manifest = write_manifest(out, {**data, "objects": {k: objects[k] for k in sorted(objects)}})
    if manifest.hash != expected_hash:
        raise GraspBenchError(f"{out}: the restored manifest's hash {manifest.hash[:16]}... is not the full "
                              f"build's {expected_hash[:16]}...")
    return manifest
