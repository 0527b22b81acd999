"""`grasp-bench train METHOD`: train a method's weights on a dataset (resumable)."""

from __future__ import annotations

import argparse
from pathlib import Path

from grasp_bench.bench.data.manifest import LARGE_SET_BUILD_MINUTES, LARGE_SET_RESTORE_MINUTES
from grasp_bench.bench.cli.sweep_cmd import comma_separated
from grasp_bench.bench.core.devices import add_device_argument
from grasp_bench.bench.core.errors import GraspBenchError
from grasp_bench.bench.core.observation import OBSERVATIONS


def register(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser(
        "train",
        help="train a method's checkpoint",
        description="Train METHOD on the dataset's train split and write its checkpoint. "
        "Training saves its state as it goes; rerunning the same command resumes it. Options "
        "left out keep the method's shipped training settings.",
    )
    parser.add_argument("method", help="registered method name, e.g. graspmf")
    parser.add_argument("--data", type=Path, default=None,
                        help="dataset folder to train on (default: the large training set)")
    parser.add_argument("--train-set", choices=("embedded", "large"), default=None,
                        help="large (the default, the shipped checkpoints' recipe): the large training "
                             "set, at --data or its default folder, restored from the shipped labels when "
                             f"missing (`grasp-bench data restore`, about {LARGE_SET_RESTORE_MINUTES} min on 2 "
                             f"cores; a full `data build --train-set large` takes {LARGE_SET_BUILD_MINUTES}); "
                             "embedded: the 40 embedded training objects")
    parser.add_argument("--out", type=Path, default=None,
                        help="checkpoint file (default: runs/train/NAME.pt, runs/train/partial/NAME.pt "
                             "with --observation partial; a shipped checkpoint is replaced only "
                             "when --out names it)")
    parser.add_argument("--steps", type=int, default=None, help="optimisation steps")
    parser.add_argument("--lr", type=float, default=None, help="learning rate")
    parser.add_argument("--objects-per-batch", type=int, default=None, help="objects per batch")
    parser.add_argument("--grasps-per-object", type=int, default=None, help="grasps per object per batch")
    parser.add_argument("--threads", type=int, default=None, help="torch threads while training")
    parser.add_argument("--keep-steps", type=comma_separated(int, "step"), default=(), metavar="S1,S2,...",
                        help="also keep the checkpoint at these steps, increasing and none beyond --steps, as "
                             "DIR/steps/STEP/NAME.pt beside --out (a run's weights along the way; they change "
                             "nothing of the training)")
    parser.add_argument("--budget-minutes", type=float, default=None,
                        help="stop after this much training time (resumes count what was spent)")
    parser.add_argument("--validate-every", type=int, default=None,
                        help="steps between rows of CHECKPOINT.validation.csv (0: none)")
    parser.add_argument("--observation", choices=OBSERVATIONS, default="full",
                        help="full: train on each object's surface cloud (the shipped recipe); partial: "
                             "on one stored single view per object and step, with the positives it "
                             "observed as targets (default: full)")
    parser.add_argument("--seed", type=int, default=0, help="training seed (default: 0)")
    parser.add_argument("--kernels", choices=("native", "pinned"), default="native",
                        help="CPU kernels to train under: native, the ones torch picks on this CPU (about twice "
                             "as fast here; a state resumes only under the same kernels), or pinned, the numerics "
                             "pin's (the same bits on every x86-64 CPU, so a run can move to another machine; "
                             "docs/training.md) (default: native)")
    parser.add_argument("--resume-across-kernels", action="store_true",
                        help="resume a state made under other kernels (another CPU) under this one's; the "
                             "state and every later checkpoint record the step where they changed (the same "
                             "recipe, no longer the bits of one machine)")
    add_device_argument(parser)
    parser.add_argument("--data-parallel", type=int, default=1, metavar="W",
                        help="train one run in W processes on this machine, each on 1/W of every batch "
                             "(gloo on the CPU, nccl with --device cuda, one GPU each); under torchrun, leave "
                             "it out (docs/training.md) (default: 1)")
    parser.add_argument("--shards", type=int, default=None, metavar="S",
                        help="cut every batch into S shards with random streams of their own, taken in turn, "
                             "the gradients averaged: in one process the same run as --data-parallel S "
                             "(default: one per process)")
    parser.add_argument("--fresh", action="store_true", help="start over instead of resuming")
    parser.add_argument("--no-progress", action="store_true", help="no progress bar")
    parser.set_defaults(func=run)


def _restore_missing_large_set(args: argparse.Namespace) -> None:
    """The large set, when training wants it and it is not there yet: restored from the shipped
    labels (`grasp-bench data restore`), with progress, into the folder training reads."""
    import os

    from grasp_bench.bench.data.manifest import MANIFEST_NAME, large_set_root

    root = large_set_root(args.train_set, args.data)
    if root is None or (root / MANIFEST_NAME).is_file():
        return
    from grasp_bench.bench.data.restore import restore_large_set

    print(f"no large training set at {root}: restoring it from the shipped labels (about "
          f"{LARGE_SET_RESTORE_MINUTES} min on 2 cores; `grasp-bench data restore`)", flush=True)
    restore_large_set(root, workers=os.cpu_count() or 1, progress=not args.no_progress)


def run(args: argparse.Namespace) -> int:
    from grasp_bench.bench.runner.native_latency import run_under_kernels

    status = run_under_kernels(args.kernels, "trains")
    if status is not None:
        return status
    from grasp_bench.bench.core import registry
    from grasp_bench.bench.core.atomic import check_writable
    from grasp_bench.bench.core.devices import resolve_device
    from grasp_bench.bench.data.manifest import train_data_dir
    from grasp_bench.bench.runner.locks import exclusive_lock
    from grasp_bench.bench.core.interface import TrainOptions
    from grasp_bench.bench.core.paths import default_train_out
    from grasp_bench.methods.common import distributed
    from grasp_bench.methods.common.trainer import check_keep_steps, validation_path

    cls = registry.load_class(args.method)
    cls.check_trainable()
    for flag in ("steps", "objects_per_batch", "grasps_per_object", "threads"):
        if getattr(args, flag) is not None and getattr(args, flag) < 1:
            raise GraspBenchError(f"--{flag.replace('_', '-')} must be positive")
    if (args.lr is not None and not args.lr > 0) or (args.budget_minutes is not None and not args.budget_minutes > 0):
        raise GraspBenchError("--lr and --budget-minutes must be positive")
    if args.validate_every is not None and args.validate_every < 0:
        raise GraspBenchError("--validate-every must be >= 0")
    shipped = getattr(cls, "train_config", None)  # a plugin trainer checks its own list
    if shipped is not None:
        check_keep_steps(args.keep_steps, args.steps or shipped.steps)  # before any restore or training
    partial = args.observation == "partial"
    device = resolve_device(args.device)
    world = _check_layout(args, cls, device)
    # The default output is a runs folder, never the shipped checkpoints; single views get a
    # folder of their own (`grasp-bench sweep --checkpoints runs/train/partial`).
    out = args.out or default_train_out(cls.checkpoint_file or f"{cls.name}.pt", args.observation)
    check_writable(out)  # before training (and before a restore), not after
    if distributed.world_size() == 1:  # torchrun's ranks would all restore at once: they need it made first
        _restore_missing_large_set(args)
    data = train_data_dir(args.train_set, args.data)
    options = TrainOptions(
        out=out, data=data, steps=args.steps, seed=args.seed,
        resume=not args.fresh,
        progress=not args.no_progress, lr=args.lr, objects_per_batch=args.objects_per_batch,
        grasps_per_object=args.grasps_per_object, threads=args.threads,
        budget_minutes=args.budget_minutes, validate_every=args.validate_every,
        observation="partial" if partial else None, device=device,  # None: the shipped full clouds
        shards=args.shards, keep_steps=args.keep_steps, across_kernels=args.resume_across_kernels,
    )  # fmt: skip
    if not distributed.is_main():  # a torchrun rank besides rank 0: trains, writes and says nothing
        cls.train(options)
        return 0
    where = f" in {world} processes" if world > 1 else ""
    print(f"training {cls.name} on {data or 'the embedded dataset'} into {out}{where}", flush=True)
    # One training per output at a time, as one sweep per store: two would write the same
    # state, checkpoint and validation rows.
    with exclusive_lock(Path(f"{out}.lock"), lambda holder: GraspBenchError(
            f"{out} is being trained by another process (pid {holder}); wait for it to finish, or give "
            "this one another --out")):
        if args.data_parallel > 1:
            distributed.launch(_train, (cls.name, options), args.data_parallel)
            path = out
        else:
            path = cls.train(options)
    print(f"checkpoint written: {path}")
    curve = validation_path(path)
    if curve.is_file():
        from grasp_bench.reports.learning_curves import plot_validation_curve

        print(f"validation curve: {curve} and {plot_validation_curve(curve, title=f'{cls.name} validation')}")
    return 0


def _check_layout(args: argparse.Namespace, cls: type, device: str) -> int:
    """The run's world size, after the checks of its layout (one line each, before any work)."""
    from grasp_bench.methods.common import distributed
    from grasp_bench.methods.common.trainer import TrainConfig

    if args.data_parallel < 1 or (args.shards is not None and args.shards < 1):
        raise GraspBenchError("--data-parallel and --shards must be >= 1")
    world = distributed.world_size()
    if args.data_parallel > 1:
        if world > 1:
            raise GraspBenchError("--data-parallel starts its own processes: leave it out under torchrun, "
                                  "whose --nproc-per-node sets the world size")  # fmt: skip
        world = args.data_parallel
    batch = args.objects_per_batch or getattr(cls, "train_config", TrainConfig()).objects_per_batch
    distributed.check_layout(batch, world if args.shards is None else args.shards, world)
    if world > 1:
        distributed.backend(device)  # nccl without CUDA: refused here
        if device.startswith("cuda") and args.data_parallel > 1:
            import torch

            if args.data_parallel > torch.cuda.device_count():
                raise GraspBenchError(f"--data-parallel {args.data_parallel} --device cuda needs as many "
                                      f"GPUs; torch sees {torch.cuda.device_count()}")  # fmt: skip
    return world


def _train(method: str, options: object) -> None:
    """One rank of `--data-parallel` (`distributed.launch`)."""
    from grasp_bench.bench.core import registry

    registry.load_class(method).train(options)
