"""GraspMF's own commands, added to the CLI through the `grasp_bench.commands` entry point:
`grasp-bench toy seam` (the SO(3) seam experiment of the GraspMF paper, Fig. 2) and
`grasp-bench bench encoder` (the VN point encoder at GraspMF's shipped sizes against its plain
reference formulation) and `grasp-bench bench endpoint` (endpoint jumps from the training
interpolant by their start time, `endpoint_probe`). Torch and the experiment code are imported when a command
runs."""

from __future__ import annotations

import argparse
import os
import statistics
import time
from collections.abc import Callable
from pathlib import Path

from grasp_bench.methods.api import CommandExtension, GraspBenchError, add_renamed


def _positive_int(text: str) -> int:
    value = int(text)
    if value < 1:
        raise argparse.ArgumentTypeError(f"must be a positive integer, got {text}")
    return value


def _configure_seam(parser: argparse.ArgumentParser) -> None:
    parser.description = ("Train an FM and a MeanFlow MLP on the SO(3) seam distribution and score "
                          "their samples at each step budget; writes seam.csv and seam.png.")
    parser.add_argument("--out", type=Path, default=Path("runs/toy_seam"), help="output folder")
    parser.add_argument("--steps", type=_positive_int, default=3000, help="training steps per model")
    parser.add_argument("--seed", type=int, default=0, help="random seed")
    parser.add_argument(
        "--samples", type=_positive_int, default=2000, help="samples per model and budget"
    )


def _run_seam(args: argparse.Namespace) -> int:
    """Runs the seam experiment and prints its table."""
    import torch

    from grasp_bench.methods.api import check_out_file, make_out_dir
    from grasp_bench.methods.graspmf.toy_seam import run_seam_experiment

    make_out_dir(args.out)  # before training, not after
    for name in ("seam.csv", "seam.png"):
        check_out_file(args.out / name)
    torch.set_num_threads(1)
    rows = run_seam_experiment(args.out, steps=args.steps, seed=args.seed, num_samples=args.samples)
    print(f"{'model':<9} {'T':>3} {'within10deg':>11} {'mean_deg':>9} {'coverage':>9} {'ks':>7}")
    for r in rows:
        print(f"{r.model:<9} {r.T:>3} {r.within10deg:>11.3f} {r.mean_deg:>9.2f} {r.coverage:>9.2f} {r.ks:>7.3f}")
    print(f"wrote {args.out / 'seam.csv'} and {args.out / 'seam.png'}")
    return 0


def _interleaved_medians(calls: list[Callable[[], object]], warmup: int, repeats: int) -> list[float]:
    """Median ms of each call, timed in turn within every repeat so that a change in the
    machine's load affects them alike."""
    for _ in range(warmup):
        for call in calls:
            call()
    times: list[list[float]] = [[] for _ in calls]
    for _ in range(repeats):
        for call, out in zip(calls, times):
            start = time.perf_counter()
            call()
            out.append((time.perf_counter() - start) * 1e3)
    return [statistics.median(t) for t in times]


def _configure_encoder(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--points", type=_positive_int, default=1024, help="points per cloud (default 1024)")
    parser.add_argument("--batch", type=_positive_int, default=2, help="clouds in the forward+backward batch (default 2)")
    parser.add_argument("--repeats", type=_positive_int, default=20, help="timed calls after 3 warm-ups (default 20)")
    parser.add_argument("--threads", type=_positive_int, default=1, help="torch threads, pinned (default 1)")


def _run_encoder(args: argparse.Namespace) -> int:
    """The VN encoder at GraspMF's shipped sizes against its plain reference, in one run: the
    forward of one cloud without gradients and forward+backward of a batch, median ms."""
    import torch

    from grasp_bench.methods.api import (
        VNPointEncoder,
        checkpoint_dir,
        pinned_threads,
        read_checkpoint,
        reference_encoder,
    )
    from grasp_bench.methods.graspmf.config import ModelConfig

    if min(args.points, args.batch, args.repeats, args.threads) < 1:
        raise GraspBenchError("--points, --batch, --repeats and --threads must be positive")
    config = ModelConfig().encoder
    torch.manual_seed(0)
    encoder = VNPointEncoder(config)
    shipped = checkpoint_dir() / "graspmf.pt"
    if shipped.exists():  # trained weights give outputs of a realistic size for the difference
        weights = read_checkpoint(shipped).weights
        encoder.load_state_dict({k.removeprefix("encoder."): v for k, v in weights.items()
                                 if k.startswith("encoder.")})  # fmt: skip
    params = dict(encoder.named_parameters())
    clouds = torch.randn(args.batch, args.points, 3)
    variants = {"fast": encoder, "reference": lambda x: reference_encoder(params, x, config)}

    def forward(fn: Callable) -> Callable[[], object]:
        def call() -> None:
            with torch.no_grad():
                fn(clouds[:1])
        return call

    def forward_backward(fn: Callable) -> Callable[[], object]:
        def call() -> None:
            encoder.zero_grad(set_to_none=True)
            fn(clouds).square().sum().backward()
        return call

    with pinned_threads(args.threads) as threads, torch.no_grad():
        reference = variants["reference"](clouds)
        difference = (encoder(clouds) - reference).abs().max().item()
    load = os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")
    print(f"VN encoder {config} ({'shipped' if shipped.exists() else 'random'} weights), "
          f"torch threads {threads}, load average {load:.2f}, "
          f"median of {args.repeats} interleaved calls after 3 warm-ups")
    if load > 0.5:
        print("warning: the machine is busy; timings and ratios may be off")
    print(f"max |fast - reference| output: {difference:.2e} (outputs up to {reference.abs().max():.2e})")
    print(f"{'':<34} {'fast ms':>9} {'reference ms':>13} {'speed-up':>9}")
    with pinned_threads(args.threads):
        for label, make in ((f"forward, 1 x {args.points} points, no grad", forward),
                            (f"forward+backward, batch {args.batch}", forward_backward)):
            fast, ref = _interleaved_medians([make(fn) for fn in variants.values()], 3, args.repeats)
            print(f"{label:<34} {fast:9.2f} {ref:13.2f} {ref / fast:8.2f}x")
    return 0


def _configure_endpoint(parser: argparse.ArgumentParser) -> None:
    parser.description = ("From poses on the training interpolant at each start time t, one jump "
                          "X(H_t, t, 1) of a trained GraspMF network, and the anchor's endpoint X(H_t, t, t): "
                          "nearest-positive errors of the start and of both, averaged over objects.")
    parser.add_argument("--method", default="graspmf", help="graspmf or one of its variants (default graspmf)")
    parser.add_argument("--checkpoint", type=Path, default=None,
                        help="checkpoint file (default: the method's shipped checkpoint)")
    parser.add_argument("--data", type=Path, default=None, help="dataset (default: embedded)")
    parser.add_argument("--split", default=None,
                        help="split of the probed objects (default: the validation curve's, val or real)")
    parser.add_argument("--objects", type=_positive_int, default=3,
                        help="first K objects of the split with a positive (default 3)")
    grasps = parser.add_argument("--grasps", type=_positive_int, default=100, metavar="N",
                                 help="grasps drawn per object from its positives and probed (default 100)")
    add_renamed(parser, "--positives", grasps)
    parser.add_argument("--times", default="0,0.5,0.8,0.9,0.95,0.99",
                        help="comma-separated start times in [0, 1] (default 0,0.5,0.8,0.9,0.95,0.99)")
    parser.add_argument("--seed", type=int, default=0, help="draws the positives and the prior poses")
    parser.add_argument("--threads", type=_positive_int, default=1, help="torch threads (default 1)")
    parser.add_argument("--out", type=Path, default=None, help="CSV of the per-object rows")


def _graspmf_class(name: str) -> type:
    """The registered sampler class `name`, refused unless it is GraspMF or one of its variants."""
    from grasp_bench.methods.api import registry
    from grasp_bench.methods.graspmf.sampler import GraspMFSampler

    cls = registry.load_class(name)
    if not issubclass(cls, GraspMFSampler):
        raise GraspBenchError(f"--method must be one of graspmf and its variants, got {name!r}")
    return cls


def _run_endpoint(args: argparse.Namespace) -> int:
    """Per object and start time, the errors of H_t, X(H_t, t, 1) and X(H_t, t, t); prints the means."""
    import csv
    from dataclasses import asdict

    from grasp_bench.methods.api import (
        ObjectObservation,
        atomic_path,
        check_writable,
        load_manifest,
        pinned_threads,
        registry,
        validation_split,
    )
    from grasp_bench.methods.graspmf.endpoint_probe import jump_errors

    try:
        times = [float(t) for t in args.times.split(",") if t.strip()]
    except ValueError:
        raise GraspBenchError(f"--times must be comma-separated numbers, got {args.times!r}") from None
    if not times or any(not 0.0 <= t <= 1.0 for t in times):
        raise GraspBenchError(f"--times must be numbers in [0, 1], got {args.times!r}")
    if args.out is not None:
        check_writable(args.out)
    cls = _graspmf_class(args.method)
    checkpoint = registry.checkpoint_for(cls, args.checkpoint)
    sampler = cls.load(checkpoint)
    manifest = load_manifest(args.data)
    split = args.split or validation_split(manifest)
    if split not in manifest.split_names():
        raise GraspBenchError(f"{manifest.root} has no split {split!r} (it has {', '.join(manifest.split_names())})")
    files = [g for g in manifest.open(split) if g.success.any()][: args.objects]
    if not files:
        raise GraspBenchError(f"split {split!r} has no object with a successful grasp")
    rows = []
    with pinned_threads(args.threads):
        for g in files:
            observation = ObjectObservation(g.object_id, g.extras["cloud/points"])
            for row in jump_errors(sampler, observation, g.positives, times, args.grasps, args.seed):
                rows.append({"object": g.object_id, **asdict(row)})
    print(f"{args.method} ({checkpoint}): {len(files)} {split} objects x {args.grasps} positives; "
          "nearest-positive errors of the start H_t, the jump X(H_t, t, 1) and the anchor's endpoint X(H_t, t, t)")
    groups = ("start", "jump", "anchor")
    print(f"{'':>5} | " + " | ".join(f"{g:<23}" for g in groups))
    print(f"{'t':>5} | " + " | ".join(f"{'deg':>7} {'cm':>6} {'within':>8}" for _ in groups))
    for t in times:
        at = [r for r in rows if r["t"] == t]
        means = [[sum(r[f"{g}_{k}"] for r in at) / len(at) for k in ("rot_deg", "centre_cm", "within")] for g in groups]
        print(f"{t:5.2f} | " + " | ".join(f"{m[0]:7.1f} {m[1]:6.2f} {m[2]:8.2f}" for m in means))
    if args.out is not None:
        with atomic_path(args.out) as tmp, open(tmp, "w", newline="") as f:
            writer = csv.DictWriter(f, fieldnames=list(rows[0]))
            writer.writeheader()
            writer.writerows(rows)
    return 0


COMMANDS = (
    CommandExtension("toy", "seam",
                     "SO(3) baseball-seam toy: Flow Matching vs MeanFlow at T in {1,2,3,5,10,50}",
                     _configure_seam, _run_seam),
    CommandExtension("bench", "encoder",
                     "VN point encoder vs its reference formulation: ms and speed-up",
                     _configure_encoder, _run_encoder),
    CommandExtension("bench", "endpoint",
                     "GraspMF: endpoint jumps from the training interpolant, errors by start time",
                     _configure_endpoint, _run_endpoint),
)
