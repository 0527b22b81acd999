"""`grasp-bench data {build,info,show,subset}`: make, summarise, look at and subset grasp datasets."""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import TYPE_CHECKING

from grasp_bench.bench.data.build import LARGE_TRAIN_CANDIDATES, LARGE_TRAIN_INSTANCES, BuildConfig
from grasp_bench.bench.errors import GraspBenchError

if TYPE_CHECKING:
    from grasp_bench.bench.data.manifest import Manifest

__all__ = ["register", "run"]


def register(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser("data", help="build, summarise or show grasp datasets")
    sub = parser.add_subparsers(dest="data_command", metavar="ACTION")

    b = sub.add_parser("build", help="build (or resume) the embedded dataset or the large training set")
    b.add_argument("--train-set", choices=("embedded", "large"), default="embedded",
                   help="embedded: the shipped dataset; large: N wide-shape train instances per ID "
                        "category plus the embedded id/ood/real objects (default: embedded)")  # fmt: skip
    b.add_argument("--out", type=Path, default=None,
                   help="output folder (default: the packaged embedded dataset folder; for "
                        "--train-set large $GRASP_BENCH_CACHE/data/large)")  # fmt: skip
    b.add_argument("--seed", type=int, default=0)
    b.add_argument("--candidates", type=int, default=None,
                   help=f"grasp candidates per object (default {BuildConfig.candidates}; "
                        f"--train-set large {LARGE_TRAIN_CANDIDATES})")  # fmt: skip
    b.add_argument("--workers", type=int, default=None,
                   help="simulator worker processes (default: CPU count)")  # fmt: skip
    b.add_argument("--objects-per-category", type=int, default=None, metavar="K",
                   help="embedded set: instances per ID category (OOD: min(K, 2); real: min(2K, 10); "
                        "default 5)")  # fmt: skip
    b.add_argument("--wide-instances", type=int, default=None, metavar="N",
                   help=f"large set: wide-shape train instances per ID category "
                        f"(default {LARGE_TRAIN_INSTANCES})")  # fmt: skip

    i = sub.add_parser("info", help="print the splits of a dataset")
    i.add_argument("--data", type=Path, default=None, help="dataset folder (default: embedded)")
    i.add_argument("--acronym", action="store_true",
                   help="DIR is a raw ACRONYM download without manifest: split it by category")  # fmt: skip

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
    return {"build": _build, "info": _info, "show": _show, "subset": _subset}[action](args)


def _build(args: argparse.Namespace) -> int:
    from grasp_bench.bench.atomic import make_out_dir
    from grasp_bench.bench.data.build import build_dataset

    config = _build_config(args)
    out = make_out_dir(args.out) if args.out is not None else _default_out(args.train_set)
    manifest = build_dataset(out, config, workers=args.workers)
    print(f"wrote {out} (manifest {manifest.hash[:16]})")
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
    from grasp_bench.bench.data.acronym import read_grasp_file

    m = _manifest(args)
    print(f"dataset {m.name} at {m.root}  manifest sha256 {m.hash}")
    summaries = m.data.get("objects", {})
    for split in m.split_names():
        files = m.data["splits"][split]
        cats = sorted({Path(f).name.split("_")[0] for f in files})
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
    from grasp_bench.bench.atomic import check_out_file, make_out_dir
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
    from grasp_bench.bench.atomic import make_out_dir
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
    from grasp_bench.bench.atomic import check_out_dir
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
