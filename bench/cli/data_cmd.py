"""`grasp-bench data {build,restore,pack-labels,prepare,info,show,subset}`: make, restore, prepare,
summarise, look at and subset grasp datasets."""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import TYPE_CHECKING

from grasp_bench.bench.data.build import LARGE_TRAIN_CANDIDATES, LARGE_TRAIN_INSTANCES, BuildConfig
from grasp_bench.bench.data.manifest import LARGE_SET_BUILD_MINUTES, LARGE_SET_RESTORE_MINUTES
from grasp_bench.bench.data.prepare import HELD_OUT_FRACTION, PrepareConfig
from grasp_bench.bench.core.errors import GraspBenchError

if TYPE_CHECKING:
    from grasp_bench.bench.data.manifest import Manifest

__all__ = ["register", "run"]


def register(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser("data", help="build, summarise or show grasp datasets")
    sub = parser.add_subparsers(dest="data_command", metavar="ACTION")

    b = sub.add_parser("build", help="build (or resume) the embedded dataset or the large training set")
    b.add_argument("--train-set", choices=("embedded", "large"), default="embedded",
                   help="embedded: the shipped dataset; large: N wide-shape train instances per ID "
                        "category plus the embedded id/ood/real objects, the shipped checkpoints' "
                        f"training set (about {LARGE_SET_BUILD_MINUTES} min on 2 cores) "
                        "(default: embedded)")  # fmt: skip
    b.add_argument("--out", type=Path, default=None,
                   help="output folder (default: the packaged embedded dataset folder; for "
                        "--train-set large $GRASP_BENCH_CACHE/data/large)")  # fmt: skip
    b.add_argument("--seed", type=int, default=0)
    b.add_argument("--candidates", type=int, default=None,
                   help=f"grasp candidates per object (default {BuildConfig.candidates}; "
                        f"--train-set large {LARGE_TRAIN_CANDIDATES})")  # fmt: skip
    b.add_argument("--workers", type=int, default=None,
                   help="objects built at once, one process and one simulator each (default: CPU "
                        "count); the files do not depend on it")  # fmt: skip
    b.add_argument("--objects-per-category", type=int, default=None, metavar="K",
                   help="embedded set: instances per ID category (OOD: min(K, 2); real: min(2K, 10); "
                        "default 5)")  # fmt: skip
    b.add_argument("--wide-instances", type=int, default=None, metavar="N",
                   help=f"large set: wide-shape train instances per ID category "
                        f"(default {LARGE_TRAIN_INSTANCES})")  # fmt: skip

    r = sub.add_parser("restore", help="write the large training set from its shipped labels (minutes, resumable)",
                       description="Write the large training set (the shipped checkpoints' training set) from "
                       "the labels pack shipped in the package: the same files and manifest as `data build "
                       f"--train-set large`, in about {LARGE_SET_RESTORE_MINUTES} min on 2 cores instead of "
                       f"{LARGE_SET_BUILD_MINUTES}. Rerunning it resumes.")  # fmt: skip
    r.add_argument("--out", type=Path, default=None,
                   help="output folder (default: $GRASP_BENCH_CACHE/data/large, else ~/.cache/grasp_bench/data/large)")
    r.add_argument("--workers", type=int, default=None, help="objects restored at once (default: CPU count)")
    r.add_argument("--exact", action="store_true",
                   help="refuse a file whose cloud, SDF or views this machine draws in other last bits than "
                        "the build's machine (default: keep it, its labels exact, and list it in restore.json)")
    r.add_argument("--no-progress", action="store_true", help="no progress bar")

    k = sub.add_parser("pack-labels", help="write the labels pack of a full large-set build (what `restore` reads)",
                       description="Replay every train object of a full `data build --train-set large` (its "
                       "candidates, cloud, SDF and views drawn again and compared with its file) and write what "
                       "a restore cannot draw again: meshes, candidates, verdicts, generator states, ray hits. "
                       "Prints the pack's sha256, which bench/data/restore.py must name.")  # fmt: skip
    k.add_argument("data", type=Path, metavar="DIR", help="the full build")
    k.add_argument("--out", type=Path, required=True, help="pack file to write")
    k.add_argument("--workers", type=int, default=None, help="objects replayed at once (default: CPU count)")

    p = sub.add_parser("prepare", help="make a raw ACRONYM download into a dataset (resumable)",
                       description="Copy each object of a raw ACRONYM folder (grasps/*.h5 and meshes/) "
                       "into --out with what training and the sweep read (surface cloud, SDF samples, "
                       "single views), and split it by mesh as the GraspMF paper does. The source "
                       "folder is only read; rerunning the same command resumes.")  # fmt: skip
    p.add_argument("acronym", type=Path, metavar="ACRONYM_DIR",
                   help="the download: grasps/<Category>_<mesh id>_<scale>.h5, meshes named by object/file")  # fmt: skip
    p.add_argument("--out", type=Path, required=True, help="output folder (a new one, or an earlier prepare's)")
    p.add_argument("--id-categories", type=_categories, default=None, metavar="A,B",
                   help="categories split 90/10 by mesh into train/id (default: the GraspMF paper's ten)")  # fmt: skip
    p.add_argument("--ood-categories", type=_categories, default=None, metavar="A,B",
                   help="categories that go whole into ood (default: the paper's six; '' for none)")  # fmt: skip
    p.add_argument("--test", type=Path, action="append", default=[], metavar="DIR",
                   help="another ACRONYM folder whose objects are test objects only (ID categories' "
                        "into id, OOD into ood; no mesh shared with ACRONYM_DIR); repeatable")  # fmt: skip
    p.add_argument("--held-out-fraction", type=float, default=None,
                   help=f"share of each ID category's meshes of ACRONYM_DIR in id (default "
                        f"{HELD_OUT_FRACTION}, or 0 with --test: all train)")  # fmt: skip
    p.add_argument("--val-meshes", type=int, default=PrepareConfig.val_meshes, metavar="N",
                   help=f"train meshes held out as the val split the validation curve reads (default "
                        f"{PrepareConfig.val_meshes}; 0: none)")  # fmt: skip
    p.add_argument("--seed", type=int, default=0, help="split and sampling seed (default 0)")
    p.add_argument("--workers", type=int, default=1, help="processes (default 1)")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")

    i = sub.add_parser("info", help="print the splits of a dataset")
    i.add_argument("--data", type=Path, default=None, help="dataset folder (default: embedded)")
    i.add_argument("--acronym", action="store_true",
                   help="DIR is a raw ACRONYM download without manifest: split it by category and "
                        "mesh, as `data prepare` does (without its val split)")  # fmt: skip

    s = sub.add_parser("show", help="write a rerun recording and a PNG of one object")
    s.add_argument("object", help="object id (h5 file stem), e.g. Mug_00_1.0")
    s.add_argument("--data", type=Path, default=None, help="dataset folder (default: embedded)")
    s.add_argument("--acronym", action="store_true", help="as for `info`")
    s.add_argument("--out", type=Path, default=Path("."), help="folder for OBJECT.rrd/.png")

    u = sub.add_parser("subset", help="write a dataset whose splits all hold the named objects")
    u.add_argument("objects", nargs="+", metavar="OBJECT", help="object ids, e.g. Mug_00_1.0")
    u.add_argument("--out", type=Path, required=True, help="folder for the subset's manifest.json")
    u.add_argument("--data", type=Path, default=None, help="source dataset (default: embedded)")
    u.add_argument("--splits", default="train,id,real",
                   help="comma-separated splits that each list the objects (default train,id,real: "
                        "train on them, sweep them, validate on them)")  # fmt: skip
    parser.set_defaults(func=run, _parser=parser)


def run(args: argparse.Namespace) -> int:
    action = getattr(args, "data_command", None)
    if action is None:
        args._parser.print_help()
        return 2
    return {"build": _build, "restore": _restore, "pack-labels": _pack_labels, "prepare": _prepare,
            "info": _info, "show": _show, "subset": _subset}[action](args)


def _build(args: argparse.Namespace) -> int:
    from grasp_bench.bench.core.atomic import make_out_dir
    from grasp_bench.bench.data.build import build_dataset

    config = _build_config(args)
    out = make_out_dir(args.out) if args.out is not None else _default_out(args.train_set)
    import os

    manifest = build_dataset(out, config, workers=args.workers or os.cpu_count() or 1)
    print(f"wrote {out} (manifest {manifest.hash[:16]})")
    return 0


def _workers(args: argparse.Namespace) -> int:
    import os

    if args.workers is not None and args.workers < 1:
        raise GraspBenchError("--workers must be >= 1")
    return args.workers or os.cpu_count() or 1


def _restore(args: argparse.Namespace) -> int:
    import time

    from grasp_bench.bench.core.atomic import make_out_dir
    from grasp_bench.bench.data.restore import restore_large_set
    from grasp_bench.bench.runner.native_latency import run_under_kernels

    workers = _workers(args)
    # The set was built under this CPU's own kernels (the ray casts of its views round with
    # them), so a restore draws under them too, as `train` runs by default.
    status = run_under_kernels("native", "restores")
    if status is not None:
        return status
    out = make_out_dir(args.out) if args.out is not None else _default_out("large")
    started = time.perf_counter()
    manifest = restore_large_set(out, workers=workers, progress=not args.no_progress, exact=args.exact)
    print(f"wrote {out} (manifest {manifest.hash[:16]}, the full build's) in {time.perf_counter() - started:.0f} s")
    return 0


def _pack_labels(args: argparse.Namespace) -> int:
    from grasp_bench.bench.core.atomic import check_writable
    from grasp_bench.bench.data.restore import pack_labels

    workers = _workers(args)
    check_writable(args.out)
    sha = pack_labels(args.data, args.out, workers=workers)
    print(f"wrote {args.out} ({args.out.stat().st_size / 1e6:.2f} MB), sha256 {sha}")
    return 0


def _build_config(args: argparse.Namespace) -> BuildConfig:
    """The `BuildConfig` that `data build`'s options name.

    Raises:
        GraspBenchError: a count below 1, or an option of the other training set.
    """
    large = args.train_set == "large"
    if large and args.objects_per_category is not None:
        raise GraspBenchError("--objects-per-category is for --train-set embedded (the large set "
                              "takes the embedded id/ood/real objects); use --wide-instances")
    if not large and args.wide_instances is not None:
        raise GraspBenchError("--wide-instances is for --train-set large")
    counts = (args.candidates, args.workers, args.objects_per_category, args.wide_instances)
    if any(c is not None and c < 1 for c in counts):
        raise GraspBenchError("--candidates, --objects-per-category, --wide-instances and --workers must be >= 1")
    k = args.objects_per_category or BuildConfig.objects_per_category
    n = args.wide_instances or LARGE_TRAIN_INSTANCES
    candidates = args.candidates or (LARGE_TRAIN_CANDIDATES if large else BuildConfig.candidates)
    return BuildConfig(seed=args.seed, candidates=candidates, objects_per_category=k,
                       wide_instances=n if large else 0)  # fmt: skip


def _categories(text: str) -> tuple[str, ...]:
    """A comma-separated category list ('' for none), each entry once, in the given order."""
    names = [t.strip() for t in text.split(",") if t.strip()]
    bad = [n for n in names if "_" in n]
    if bad:
        raise argparse.ArgumentTypeError(f"a category name has no '_' (file names are "
                                         f"<Category>_<mesh id>_<scale>.h5), got {bad[0]!r}")
    return tuple(dict.fromkeys(names))


def _prepare(args: argparse.Namespace) -> int:
    import sys

    from tqdm import tqdm

    from grasp_bench.bench.data.prepare import prepare_dataset

    if args.workers < 1 or args.val_meshes < 0 or args.seed < 0:
        raise GraspBenchError("--workers must be >= 1, --val-meshes and --seed >= 0")
    held_out = args.held_out_fraction
    if held_out is not None and not 0.0 <= held_out <= 1.0:
        raise GraspBenchError(f"--held-out-fraction must be in [0, 1], got {held_out}")
    defaults = PrepareConfig()
    config = PrepareConfig(
        seed=args.seed, held_out_fraction=held_out, val_meshes=args.val_meshes,
        id_categories=defaults.id_categories if args.id_categories is None else args.id_categories,
        ood_categories=defaults.ood_categories if args.ood_categories is None else args.ood_categories,
    )  # fmt: skip
    result = prepare_dataset(args.acronym, args.out, config, workers=args.workers,
                             progress=not args.no_progress, test_sources=args.test,
                             on_skip=lambda message: tqdm.write(f"warning: skipped {message}", file=sys.stderr))  # fmt: skip
    m = result.manifest
    sizes = ", ".join(f"{s} {len(v)}" for s, v in m.data["splits"].items())
    print(f"wrote {args.out} (manifest {m.hash[:16]}): {sizes} objects; {result.prepared} prepared now, "
          f"{result.reused} already there")
    if result.skipped:
        counts = ", ".join(f"{n} {reason}" for reason, n in result.skip_counts().items())
        print(f"skipped {len(result.skipped)} objects ({counts}); listed under 'skipped' in the manifest",
              file=sys.stderr)
    if result.unlisted:
        print("left out, in neither category list: "
              + ", ".join(f"{cat} ({n} files)" for cat, n in result.unlisted.items()), file=sys.stderr)
    return 0


def _default_out(train_set: str) -> Path:
    from grasp_bench.bench.data.manifest import default_data_dir, large_data_dir

    return large_data_dir() if train_set == "large" else default_data_dir()


def _manifest(args: argparse.Namespace):  # noqa: ANN202
    from grasp_bench.bench.data.manifest import build_acronym_manifest, load_manifest

    if getattr(args, "acronym", False):
        if args.data is None:
            raise GraspBenchError("--acronym needs --data DIR")
        return build_acronym_manifest(args.data)
    return load_manifest(args.data)


def _info(args: argparse.Namespace) -> int:
    from grasp_bench.bench.data.acronym import parse_acronym_name, read_grasp_file

    m = _manifest(args)
    print(f"dataset {m.name} at {m.root}  manifest sha256 {m.hash}")
    summaries = m.data.get("objects", {})
    for split in m.split_names():
        files = m.data["splits"][split]
        cats = sorted({parse_acronym_name(f).category for f in files})
        print(f"\n[{split}] {len(files)} objects, {len(cats)} categories: {', '.join(cats)}")
        for rel in files:
            s = summaries.get(rel)
            if s is None:  # raw ACRONYM: read the labels
                g = read_grasp_file(m.root / rel, m.mesh_root, load_extras=False)
                s = {"n_positive": int(g.success.sum()), "n_grasps": len(g.success)}
            print(f"  {Path(rel).stem:48s} {s['n_positive']:5d} / {s['n_grasps']:5d} positive")
    return 0


def _show(args: argparse.Namespace) -> int:
    from grasp_bench.bench.data.acronym import read_grasp_file
    from grasp_bench.bench.core.atomic import check_out_file, make_out_dir
    from grasp_bench.bench.data.show import write_png, write_rerun

    m = _manifest(args)
    _, path = m.find(args.object)
    g = read_grasp_file(path, m.mesh_root)
    make_out_dir(args.out)
    for suffix in (".rrd", ".png"):
        check_out_file(args.out / f"{g.object_id}{suffix}")
    rrd = write_rerun(g, args.out / f"{g.object_id}.rrd")
    png = write_png(g, args.out / f"{g.object_id}.png")
    print(f"wrote {rrd} and {png}")
    return 0


def _subset(args: argparse.Namespace) -> int:
    from grasp_bench.bench.core.atomic import make_out_dir
    from grasp_bench.bench.data.manifest import load_manifest, subset_manifest, write_manifest

    splits = [s for s in args.splits.split(",") if s]
    source = load_manifest(args.data)
    data = subset_manifest(source, args.objects, splits)
    _check_subset_out(args.out, source)
    make_out_dir(args.out)
    manifest = write_manifest(args.out, data)
    print(f"wrote {args.out / 'manifest.json'}: {len(data['splits'][splits[0]])} objects in "
          f"{', '.join(splits)} (manifest {manifest.hash[:16]})")
    return 0


def _check_subset_out(out: Path, source: Manifest) -> None:
    """Refuse an --out whose manifest.json is not a subset's: the source dataset's folder, or
    any other dataset (a subset records its `source`; `bench.data.manifest.is_subset`).

    Raises:
        GraspBenchError: naming --out and what it holds.
    """
    from grasp_bench.bench.core.atomic import check_out_dir
    from grasp_bench.bench.data.acronym import DataFileError
    from grasp_bench.bench.data.manifest import MANIFEST_NAME, is_subset, load_manifest

    check_out_dir(out)
    if out.resolve() == source.root.resolve():
        raise GraspBenchError(f"--out {out} is the source dataset's folder: its {MANIFEST_NAME} would be "
                              "replaced; name a folder of its own")
    if not (out / MANIFEST_NAME).exists() and not (out / "grasps").exists():
        return
    try:
        existing = load_manifest(out)
    except DataFileError:
        existing = None
    if existing is None or not is_subset(existing.data):
        raise GraspBenchError(f"--out {out} holds a dataset that `data subset` did not write; refusing to "
                              f"replace its {MANIFEST_NAME}: name a new folder or an earlier subset's")
