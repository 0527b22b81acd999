"""`grasp-bench` command line: one module per subcommand, each exposing `register(subparsers)`.

A subcommand module adds its parser with `subparsers.add_parser(...)` and sets
`func=<callable(args) -> int>` as a default. Errors derived from `GraspBenchError` (and any
other exception, unless `--debug`) are printed as one line with a non-zero exit status.
SIGTERM is handled like Ctrl-C (exit status 143 and 130), and a closed stdout (`| head`) ends
the command quietly (141).
"""

from __future__ import annotations

import argparse
import importlib
import os
import signal
import sys
from collections.abc import Sequence

from grasp_bench import __version__
from grasp_bench.bench.errors import GraspBenchError
from grasp_bench.bench.interrupts import Terminated, sigterm_as_interrupt

# Subcommand modules, in the order `--help` lists them. Each arrives with its issue.
COMMANDS: tuple[str, ...] = (
    "grasp_bench.bench.cli.methods_cmd",
    "grasp_bench.bench.cli.evaluate_cmd",
    "grasp_bench.bench.cli.bench_cmd",
    "grasp_bench.bench.cli.data_cmd",
    "grasp_bench.bench.cli.toy_cmd",
    "grasp_bench.bench.cli.train_cmd",
    "grasp_bench.bench.cli.sweep_cmd",
    "grasp_bench.bench.cli.report_cmd",
)


def build_parser() -> argparse.ArgumentParser:
    """The top-level parser with every registered subcommand."""
    parser = argparse.ArgumentParser(
        prog="grasp-bench",
        description="Benchmark generative 6-DoF grasp samplers on one protocol.",
    )
    parser.add_argument("--version", action="version", version=f"grasp-bench {__version__}")
    parser.add_argument(
        "--debug", action="store_true", help="show full tracebacks instead of one-line errors"
    )
    subparsers = parser.add_subparsers(dest="command", metavar="COMMAND")
    for module_name in COMMANDS:
        importlib.import_module(module_name).register(subparsers)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the `grasp-bench` script; returns the process exit status."""
    parser = build_parser()
    args = parser.parse_args(argv)
    if getattr(args, "func", None) is None:
        parser.print_help()
        return 2
    try:
        with sigterm_as_interrupt():
            return int(args.func(args) or 0)
    except KeyboardInterrupt as exc:
        signum = signal.SIGTERM if isinstance(exc, Terminated) else signal.SIGINT
        print(f"grasp-bench: interrupted ({signal.Signals(signum).name})", file=sys.stderr)
        return 128 + signum
    except BrokenPipeError:  # `grasp-bench ... | head`: the reader left; stop quietly
        _discard_stdout()
        return 128 + signal.SIGPIPE
    except GraspBenchError as exc:
        if args.debug:
            raise
        print(f"grasp-bench: error: {exc}", file=sys.stderr)
        return 2
    except Exception as exc:  # noqa: BLE001 - one line for users, traceback with --debug
        if args.debug:
            raise
        print(
            f"grasp-bench: error: {type(exc).__name__}: {exc} (rerun with --debug for a traceback)",
            file=sys.stderr,
        )
        return 1


def _discard_stdout() -> None:
    """Point stdout at /dev/null so that the interpreter's final flush does not fail again."""
    devnull = os.open(os.devnull, os.O_WRONLY)
    os.dup2(devnull, sys.stdout.fileno())
    os.close(devnull)


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
