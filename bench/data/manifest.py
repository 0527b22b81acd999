"""Dataset manifests: which grasp files form the `train`, `id`, `ood` (and `val`, `real`) splits.

A dataset is a folder with `manifest.json` and ACRONYM-format h5 files. The manifest is plain
JSON::

    {"format": "grasp-bench/manifest-v1", "name": ..., "seed": ..., "mesh_root": ".",
     "splits": {"train": ["grasps/Mug_x.h5", ...], "id": [...], "ood": [...], "real": [...]},
     "objects": {"grasps/Mug_x.h5": {"category": "Mug", "n_grasps": 812, "n_positive": 301}},
     "build": {...}}

Paths are relative to the manifest's folder; `objects` and `build` are optional. A subset made
by `grasp-bench data subset` also records its `source` (root and manifest hash), which is how
the command tells its own output from any other dataset before it replaces a manifest. Checkpoints
record `manifest_hash`, the sha256 of the canonical JSON (sorted keys, no whitespace).
"""

from __future__ import annotations

import json
import os
from collections import Counter, defaultdict
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from grasp_bench.bench.core.atomic import atomic_path
from grasp_bench.bench.core.hashing import sha256_json
from grasp_bench.bench.data.acronym import DataFileError, GraspFile, parse_acronym_name, read_grasp_file

__all__ = [
    "MANIFEST_NAME",
    "MANIFEST_FORMAT",
    "SPLITS",
    "ID_CATEGORIES",
    "OOD_CATEGORIES",
    "Manifest",
    "default_data_dir",
    "large_set_root",
    "LARGE_SET_BUILD_MINUTES",
    "LARGE_SET_RESTORE_MINUTES",
    "large_data_dir",
    "large_set_build_hint",
    "train_data_dir",
    "manifest_hash",
    "load_manifest",
    "write_manifest",
    "subset_manifest",
    "is_subset",
    "acronym_splits",
    "build_acronym_manifest",
]

MANIFEST_NAME = "manifest.json"
MANIFEST_FORMAT = "grasp-bench/manifest-v1"
SPLITS: tuple[str, ...] = ("train", "val", "id", "ood", "real")

ID_CATEGORIES: tuple[str, ...] = (
    "Book", "Bottle", "Bowl", "Cap", "CellPhone", "Cup", "Hammer", "Mug", "Scissors", "Shampoo",
)  # fmt: skip
OOD_CATEGORIES: tuple[str, ...] = ("Car", "Donut", "Laptop", "Pencil", "RubiksCube", "Spoon")

LARGE_SET_BUILD_MINUTES = 39
"""Wall time of `grasp-bench data build --train-set large --workers 2` on an idle 2-core machine
(38 min 48 s measured, bench/data/README.md). Every printed duration of the build reads this
constant, and the README and bench/data/README.md quote it (tests/test_project_text.py)."""

LARGE_SET_RESTORE_MINUTES = 2
"""Wall time of `grasp-bench data restore` (the large set from its shipped labels) on an idle
2-core machine (bench/data/README.md)."""


def default_data_dir() -> Path:
    """The embedded dataset shipped inside the package (used wherever `--data` is not given)."""
    return Path(__file__).resolve().parent / "embedded"


def large_data_dir() -> Path:
    """Default folder of the large training set (built, not shipped):
    `$GRASP_BENCH_CACHE/data/large`, else `~/.cache/grasp_bench/data/large`."""
    root = os.environ.get("GRASP_BENCH_CACHE") or Path.home() / ".cache" / "grasp_bench"
    return Path(root) / "data" / "large"


def large_set_build_hint(out: Path | None = None) -> str:
    """The commands that make the large training set (into `out`, else its default folder), with
    their run times: the one wording every message that points at them uses."""
    target = f" --out {out}" if out is not None else ""
    return (f"`grasp-bench data restore{target}` (from the shipped labels, about {LARGE_SET_RESTORE_MINUTES} min "
            f"on 2 cores) or `grasp-bench data build --train-set large{target}` (about {LARGE_SET_BUILD_MINUTES} "
            "min on 2 cores); both resume")


def large_set_root(train_set: str | None, data: str | Path | None) -> Path | None:
    """The large set's folder that `train --train-set/--data` names, None where they name another
    dataset: `train_set` None (the shipped recipe) or `large` without `data` is `large_data_dir()`,
    `large` with `data` is `data`.

    Raises:
        DataFileError: unknown set.
    """
    if train_set not in (None, "embedded", "large"):
        raise DataFileError(f"unknown training set {train_set!r} (embedded, large)")
    if train_set == "embedded" or (train_set is None and data is not None):
        return None
    return Path(data) if data is not None else large_data_dir()


def train_data_dir(train_set: str | None, data: str | Path | None) -> Path | None:
    """The dataset folder that `train --train-set/--data` names (None: the embedded dataset).

    `train_set` None is the shipped recipe: `data` if given (any dataset), else the large set.
    `embedded` is `data` if given, else the embedded dataset. `large` is `data` if given, else
    `large_data_dir()`; it must have been built.

    Raises:
        DataFileError: unknown set, or the large set is not built (the message says how).
    """
    root = large_set_root(train_set, data)
    if root is None:
        return Path(data) if data is not None else None
    if not (root / MANIFEST_NAME).is_file():
        other = "; or train on the 40 embedded objects with --train-set embedded" if train_set is None else ""
        raise DataFileError(f"no large training set at {root}; make it with "
                            f"{large_set_build_hint(root if data is not None else None)}{other}")
    return root


def manifest_hash(data: dict) -> str:
    """sha256 hex digest of the manifest's canonical JSON."""
    return sha256_json(data)


@dataclass
class Manifest:
    """A parsed manifest bound to its folder."""

    root: Path
    data: dict

    @property
    def hash(self) -> str:
        return manifest_hash(self.data)

    @property
    def name(self) -> str:
        return str(self.data.get("name", self.root.name))

    @property
    def mesh_root(self) -> Path:
        return self.root / self.data.get("mesh_root", ".")

    def split_names(self) -> list[str]:
        return [s for s in self.data["splits"] if self.data["splits"][s]]

    def files(self, split: str) -> list[Path]:
        """Absolute h5 paths of one split.

        Raises:
            DataFileError: the manifest has no such split.
        """
        splits = self.data["splits"]
        if split not in splits:
            raise DataFileError(
                f"{self.root / MANIFEST_NAME}: no split '{split}' (has {', '.join(splits)})"
            )
        return [self.root / p for p in splits[split]]

    def open(self, split: str, *, load_extras: bool = True) -> list[GraspFile]:
        """Read every object of a split."""
        return [
            read_grasp_file(p, self.mesh_root, load_extras=load_extras) for p in self.files(split)
        ]

    def find(self, object_id: str) -> tuple[str, Path]:
        """(split, h5 path) of an object given its id (file stem).

        Raises:
            DataFileError: no object of that id.
        """
        for split, paths in self.data["splits"].items():
            for p in paths:
                if Path(p).stem == object_id:
                    return split, self.root / p
        raise DataFileError(f"{self.root / MANIFEST_NAME}: no object '{object_id}'")


def load_manifest(data_dir: str | Path | None = None) -> Manifest:
    """Read `<data_dir>/manifest.json` (default: the embedded dataset).

    Raises:
        DataFileError: the folder or manifest is missing, not JSON, or lacks `splits`.
    """
    root = Path(data_dir) if data_dir is not None else default_data_dir()
    path = root / MANIFEST_NAME
    if not path.is_file():
        hint = " (build it with `grasp-bench data build`)" if data_dir is None else ""
        raise DataFileError(f"{path}: manifest not found{hint}")
    try:
        data = json.loads(path.read_bytes().decode("utf-8"))
    except OSError as exc:
        raise DataFileError(f"{path}: cannot be read ({exc.strerror or exc})") from None
    except UnicodeDecodeError as exc:
        raise DataFileError(f"{path}: not UTF-8 text (byte {exc.start}), not a manifest") from None
    except RecursionError:
        raise DataFileError(f"{path}: JSON nested too deeply, not a manifest") from None
    except ValueError as exc:  # json.JSONDecodeError among them
        raise DataFileError(f"{path}: not valid JSON ({exc})") from None
    _check_schema(data, path)
    return Manifest(root=root, data=data)


def _check_schema(data: object, path: Path) -> None:
    """Refuse a manifest whose parts are not of the kinds this module reads (a split given as a
    string would otherwise be read character by character).

    Raises:
        DataFileError: naming the first key of the wrong kind.
    """
    if not isinstance(data, dict) or not isinstance(data.get("splits"), dict):
        raise DataFileError(f"{path}: missing key 'splits' (an object of split name -> list of files)")
    for split, files in data["splits"].items():
        if not isinstance(files, list) or not all(isinstance(f, str) and f for f in files):
            raise DataFileError(f"{path}: split {split!r} must be a list of grasp-file paths, "
                                f"got {type(files).__name__}")
    for key, kind in (("name", str), ("mesh_root", str), ("objects", dict)):
        if key in data and not isinstance(data[key], kind):
            raise DataFileError(f"{path}: key {key!r} must be a {'string' if kind is str else 'JSON object'}")
    if not all(isinstance(v, dict) for v in data.get("objects", {}).values()):
        raise DataFileError(f"{path}: each entry of 'objects' must be a JSON object")


def write_manifest(data_dir: str | Path, data: dict) -> Manifest:
    """Write `manifest.json` atomically (temp file + rename); returns the bound manifest."""
    root = Path(data_dir)
    with atomic_path(root / MANIFEST_NAME) as tmp:
        tmp.write_text(json.dumps(data, sort_keys=True, indent=1) + "\n")
    return Manifest(root=root, data=data)


def subset_manifest(source: Manifest, object_ids: Sequence[str], splits: Sequence[str]) -> dict:
    """A manifest whose every split in `splits` lists exactly `object_ids` of `source`.

    It points at the source's h5 files and meshes by absolute path, so nothing is copied. It is
    how a one-object overfit study trains and tests on the same object (`grasp-bench data
    subset`); the source's per-object summaries are kept.

    Raises:
        DataFileError: an object is not in `source`, or no object or split is given.
    """
    if not object_ids or not splits:
        raise DataFileError("a subset needs at least one object and one split")
    bad = [s for s in splits if s not in SPLITS]
    if bad:
        raise DataFileError(f"unknown split {bad[0]!r} (splits: {', '.join(SPLITS)})")
    unique = list(dict.fromkeys(object_ids))
    paths = [source.find(object_id)[1].resolve() for object_id in unique]
    by_path = {str((source.root / rel).resolve()): s for rel, s in source.data.get("objects", {}).items()}
    return {
        "format": MANIFEST_FORMAT,
        "name": f"{source.name} subset: {', '.join(unique)}",
        "mesh_root": str(source.mesh_root.resolve()),
        "splits": {split: [str(p) for p in paths] for split in splits},
        "objects": {str(p): by_path[str(p)] for p in paths if str(p) in by_path},
        "source": {"root": str(source.root.resolve()), "manifest_hash": source.hash},
    }


def is_subset(data: dict) -> bool:
    """True for a manifest that `subset_manifest` made (it records its `source`)."""
    source = data.get("source")
    return isinstance(source, dict) and isinstance(source.get("manifest_hash"), str)


def acronym_splits(
    files: Sequence[str],
    id_categories: Sequence[str] = ID_CATEGORIES,
    ood_categories: Sequence[str] = OOD_CATEGORIES,
    *,
    held_out_fraction: float = 0.1,
    seed: int = 0,
    val_meshes: int = 0,
    test_files: Sequence[str] = (),
) -> dict[str, list[str]]:
    """The GraspMF paper's split of ACRONYM files, by mesh: {"train", "val", "id", "ood"} -> files.

    A file's category and mesh come from its name (`parse_acronym_name`: `<Category>_<mesh
    id>_<scale>.h5`). Inside each ID category the *meshes* are shuffled with `seed` and
    `round(held_out_fraction * n)` of them (at least one when n >= 2 and the fraction is above 0)
    go to `id` with every file (scale) of each, the rest to `train`: ACRONYM has many meshes at two
    or more scales, and one mesh in both `train` and a test split would leak its shape into the
    test. Then `val_meshes` meshes are drawn from `train` into `val` (all their files), never a
    category's last training mesh. Every file of an OOD category goes to `ood`; files of other
    categories are left out. `test_files` (another folder's files, e.g. a test download) go whole
    into `id` (ID categories) or `ood` (OOD categories) and never into `train` or `val`. The result
    depends on the names, `seed` and the settings alone, not on the order of the file or category
    lists.

    Raises:
        DataFileError: a category is in both lists, the fraction is outside [0, 1], or a mesh of a
            listed category is both in `files` and in `test_files`.
    """
    overlap = set(id_categories) & set(ood_categories)
    if overlap:
        raise DataFileError(f"categories both ID and OOD: {', '.join(sorted(overlap))}")
    if not 0.0 <= held_out_fraction <= 1.0:
        raise DataFileError(f"held-out fraction must be in [0, 1], got {held_out_fraction}")
    by_mesh: dict[str, dict[str, list[str]]] = defaultdict(lambda: defaultdict(list))
    for f in sorted(set(files)):
        name = parse_acronym_name(f)
        by_mesh[name.category][name.mesh].append(f)
    listed = set(id_categories) | set(ood_categories)
    test_by_mesh: dict[str, dict[str, list[str]]] = defaultdict(lambda: defaultdict(list))
    for f in sorted(set(test_files)):
        name = parse_acronym_name(f)
        if name.category in listed:
            test_by_mesh[name.category][name.mesh].append(f)
    shared = sorted(f"{cat}_{mesh}" for cat in test_by_mesh for mesh in test_by_mesh[cat] if mesh in by_mesh.get(cat, {}))
    if shared:
        raise DataFileError(f"{len(shared)} meshes are both in the training folder and a test folder "
                            f"(first: {shared[0]}); one shape on both sides would leak into the test: "
                            "remove it from one of them")  # fmt: skip
    rng = np.random.default_rng(seed)
    splits: dict[str, list[str]] = {s: [] for s in ("train", "val", "id", "ood")}
    train_meshes: list[tuple[str, str]] = []
    for cat in sorted(set(id_categories)):  # sorted: the draw must not depend on the list order
        meshes = sorted(by_mesh.get(cat, {}))
        order = rng.permutation(len(meshes))
        n_held = max(1, round(held_out_fraction * len(meshes))) if len(meshes) >= 2 and held_out_fraction > 0 else 0
        for i in order[:n_held]:
            splits["id"] += by_mesh[cat][meshes[i]]
        train_meshes += sorted((cat, meshes[i]) for i in order[n_held:])
    left = Counter(cat for cat, _ in train_meshes)
    taken: set[tuple[str, str]] = set()
    for i in rng.permutation(len(train_meshes)) if val_meshes > 0 else ():
        cat, mesh = train_meshes[i]
        if len(taken) < val_meshes and left[cat] > 1:
            taken.add((cat, mesh))
            left[cat] -= 1
    for cat, mesh in train_meshes:
        splits["val" if (cat, mesh) in taken else "train"] += by_mesh[cat][mesh]
    for cat in sorted(set(ood_categories)):
        splits["ood"] += [f for mesh in sorted(by_mesh.get(cat, {})) for f in by_mesh[cat][mesh]]
    for cat, meshes_of in test_by_mesh.items():
        splits["id" if cat in id_categories else "ood"] += [f for fs in meshes_of.values() for f in fs]
    return {s: sorted(v) for s, v in splits.items()}


def build_acronym_manifest(
    data_dir: str | Path,
    id_categories: Sequence[str] = ID_CATEGORIES,
    ood_categories: Sequence[str] = OOD_CATEGORIES,
    *,
    held_out_fraction: float = 0.1,
    seed: int = 0,
    grasp_dir: str = "grasps",
    mesh_root: str = ".",
    write: bool = False,
) -> Manifest:
    """Split a real ACRONYM download into train / id / ood by category and mesh (`acronym_splits`).

    Files are `<data_dir>/<grasp_dir>/<Category>_<mesh id>_<scale>.h5`; they are not opened.
    `grasp-bench data prepare` splits with the same function, adding a `val` split.

    Raises:
        DataFileError: the grasp folder is missing, a category is in both lists, or no file
            matches any listed category.
    """
    root = Path(data_dir)
    gdir = root / grasp_dir
    if not gdir.is_dir():
        raise DataFileError(f"{gdir}: grasp folder not found")
    files = [f"{grasp_dir}/{p.name}" for p in gdir.glob("*.h5")]
    splits = acronym_splits(files, id_categories, ood_categories,
                            held_out_fraction=held_out_fraction, seed=seed)  # fmt: skip
    del splits["val"]
    if not any(splits.values()):
        raise DataFileError(f"{gdir}: no grasp file of the listed categories")
    data = {
        "format": MANIFEST_FORMAT,
        "name": f"acronym:{root.resolve().name}",
        "seed": seed,
        "mesh_root": mesh_root,
        "splits": splits,
        "categories": {"id": sorted(id_categories), "ood": sorted(ood_categories)},
        "held_out_fraction": held_out_fraction,
    }
    if write:
        return write_manifest(root, data)
    return Manifest(root=root, data=data)
