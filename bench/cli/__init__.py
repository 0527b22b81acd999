"""`grasp-bench` command line: one module per subcommand, each exposing `register(subparsers)`.

A subcommand module adds its parser with `subparsers.add_parser(...)` and sets
`func=<callable(args) -> int>` as a default. Only the module of the command being run is
imported (the simulator and torch take a second to import; `grasp-bench --help` and commands
that do not simulate should not wait for them); the others appear in `--help` with their
one-line summary from `COMMANDS`. Errors derived from `GraspBenchError` (and any other
exception, unless `--debug`) are printed as one line with a non-zero exit status.
SIGTERM and SIGHUP are handled like Ctrl-C (exit status 143, 129 and 130, each with an
`interrupted` line), and a closed stdout (`| head`) ends the command quietly (141). An `OSError`
that no command turned into its own line (a full disk, read-only media) is printed as the file
and the system's reason. Warnings are one line too (`grasp-bench: warning: …`), without the
source line Python would print; `--debug` keeps Python's format. Run as a command, it pins the CPU
kernels before anything imports torch (`bench.core.numerics`), so that a job's result is the same
on any CPU; `main(argv)` called from a running program leaves that program's kernels alone.
"""

from __future__ import annotations

import argparse
import contextlib
import importlib
import os
import signal
import sys
import warnings
from collections.abc import Sequence

from grasp_bench import __version__
from grasp_bench.bench.core.errors import GraspBenchError
from grasp_bench.bench.runner.interrupts import Terminated, sigterm_as_interrupt
from grasp_bench.bench.core.numerics import numerics_mode, pin_cpu_numerics, restart_pinned

# Subcommand modules and their one-line summaries, in the order `--help` lists them (a test
# checks that each module registers its command with this summary).
COMMANDS: dict[str, tuple[str, str]] = {
    "methods": ("grasp_bench.bench.cli.methods_cmd", "list registered methods"),
    "evaluate": ("grasp_bench.bench.cli.evaluate_cmd", "simulate grasps on an object and report the success rate"),
    "bench": ("grasp_bench.bench.cli.bench_cmd", "benchmarks of the harness itself"),
    "data": ("grasp_bench.bench.cli.data_cmd", "build, summarise or show grasp datasets"),
    "toy": ("grasp_bench.bench.cli.toy_cmd", "run a small toy experiment"),
    "train": ("grasp_bench.bench.cli.train_cmd", "train a method's checkpoint"),
    "predict": ("grasp_bench.bench.cli.predict_cmd", "sample grasps for your own point cloud"),
    "sweep": ("grasp_bench.bench.cli.sweep_cmd", "run methods x budgets x objects x seeds (resumable)"),
    "report": ("grasp_bench.bench.cli.report_cmd", "write the tables, plots and recording of a run"),
}


def _requested(argv: Sequence[str]) -> str | None:
    """The subcommand named on the command line (the first argument that is not an option)."""
    return next((a for a in argv if not a.startswith("-")), None)


def build_parser(argv: Sequence[str] | None = None) -> argparse.ArgumentParser:
    """The top-level parser; only the subcommand `argv` names is imported and fully registered
    (every one of them when `argv` is None)."""
    parser = argparse.ArgumentParser(
        prog="grasp-bench",
        description="Benchmark generative 6-DoF grasp samplers on one protocol.",
    )
    parser.add_argument("--version", action="version", version=f"grasp-bench {__version__}")
    parser.add_argument(
        "--debug", action="store_true", help="show full tracebacks instead of one-line errors"
    )
    subparsers = parser.add_subparsers(dest="command", metavar="COMMAND")
    wanted = None if argv is None else _requested(argv)
    for name, (module_name, summary) in COMMANDS.items():
        if argv is None or name == wanted:
            importlib.import_module(module_name).register(subparsers)
        else:
            subparsers.add_parser(name, help=summary)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the `grasp-bench` script; returns the process exit status."""
    entry_point = argv is None  # the process's own command, not a call from a running program
    argv = sys.argv[1:] if argv is None else list(argv)
    try:
        numerics_mode()  # a bad GRASP_BENCH_NUMERICS is refused however main is called
        if entry_point:  # before any subcommand imports torch: kernels are chosen when it starts
            restart_pinned()  # returns unless glibc must choose its libm under the pin
            pin_cpu_numerics()
    except ValueError as exc:
        print(f"grasp-bench: error: {exc}", file=sys.stderr)
        return 2
    parser = build_parser(argv)
    args = parser.parse_args(argv)
    if getattr(args, "func", None) is None:
        parser.print_help()
        return 2
    try:
        with sigterm_as_interrupt(), warnings.catch_warnings():
            if not args.debug:
                warnings.showwarning = _show_warning_in_one_line
            status = int(args.func(args) or 0)
            # Flush here, not at exit: output smaller than the pipe's buffer would otherwise
            # meet a closed reader in the interpreter's final flush (exit status 120).
            sys.stdout.flush()
            return status
    except KeyboardInterrupt as exc:
        signum = exc.signum if isinstance(exc, Terminated) else signal.SIGINT
        with contextlib.suppress(OSError):  # after SIGHUP the terminal may be gone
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
    except OSError as exc:  # a full disk, read-only media, a permission: say which file and what
        if args.debug:
            raise
        where = f"{exc.filename}: " if exc.filename is not None else ""
        print(f"grasp-bench: error: {where}{exc.strerror or exc} (rerun with --debug for a traceback)",
              file=sys.stderr)
        return 1
    except Exception as exc:  # noqa: BLE001 - one line for users, traceback with --debug
        if args.debug:
            raise
        print(
            f"grasp-bench: error: {type(exc).__name__}: {exc} (rerun with --debug for a traceback)",
            file=sys.stderr,
        )
        return 1


def _show_warning_in_one_line(message: Warning | str, category: type[Warning], filename: str,
                              lineno: int, file=None, line: str | None = None) -> None:
    """`warnings.showwarning` for users: the message alone, on stderr (or `file`)."""
    with contextlib.suppress(OSError):  # as Python's own: a closed stderr loses the warning
        print(f"grasp-bench: warning: {message}", file=sys.stderr if file is None else file)


def _discard_stdout() -> None:
    """Point stdout at /dev/null so that the interpreter's final flush does not fail again."""
    devnull = os.open(os.devnull, os.O_WRONLY)
    os.dup2(devnull, sys.stdout.fileno())
    os.close(devnull)


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
