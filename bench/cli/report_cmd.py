"""`grasp-bench report`: tables, plots and a rerun recording from a sweep's results store."""

from __future__ import annotations

import argparse
from pathlib import Path

from grasp_bench.bench.core.atomic import check_out_dir
from grasp_bench.bench.core.errors import GraspBenchError


def register(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser(
        "report",
        help="write the tables, plots and recording of a run",
        description="Read RUN/results.sqlite and write RUN/report/ (or --out): main_table.{md,csv,tex}, "
        "variants_table and the tables against the paper when the store has those rows, "
        "latency_table.{md,csv}, budget_table.csv, per_object.csv, failures.csv, the budget and "
        "Pareto plots, grasps.rrd and report.md (with the commands and revisions behind the numbers); "
        "with series rows (sweep --series), compute_curve.{md,csv,png}, compute_trend.{md,csv} and "
        "compute_fastest.csv: success rate against training steps and core-hours. "
        "Works on a partial store and says what is missing. With --compare A B, nothing is written: "
        "the job-by-job differences of two stores are printed, exit status 0 when identical, 1 otherwise.",
    )
    parser.add_argument("--run", type=Path, default=Path("runs/default"), help="run folder (default: runs/default)")
    parser.add_argument("--out", type=Path, default=None,
                        help="report folder, replaced whole (default: RUN/report)")
    parser.add_argument("--no-recording", action="store_true", help="skip grasps.rrd")
    parser.add_argument("--compare", nargs=2, type=Path, metavar=("A", "B"), default=None,
                        help="compare two stores (run folders or results.sqlite files) job by job: jobs only "
                        "in one, jobs whose trials differ (verdicts, failure reasons, poses, EMD), the "
                        "largest difference, whether their machines differ; exit 0 when identical, else 1")
    parser.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    if args.compare is not None:
        return compare(*args.compare)
    from grasp_bench.reports.report import write_report

    if not (args.run / "results.sqlite").is_file():
        raise GraspBenchError(f"{args.run}: no results.sqlite (run `grasp-bench sweep --out {args.run}` first)")
    if args.out is not None:
        _check_out(args.out, args.run)
    result = write_report(args.run, recording=not args.no_recording, out=args.out)
    for note in result.notes:
        print(note)
    print(f"wrote {len(result.files)} files to {result.folder}")
    return 0


def compare(a: Path, b: Path) -> int:
    """`report --compare A B`: print the differences; 0 when the stores hold identical trials."""
    from grasp_bench.reports.compare import compare_stores

    comparison = compare_stores(a, b)
    for line in comparison.lines():
        print(line)
    return 0 if comparison.identical else 1


def _check_out(out: Path, run: Path) -> None:
    """Refuse an --out that replacing whole would destroy something that is not a report: the
    run folder or a folder above it, a file, or a folder holding anything but a report."""
    check_out_dir(out)  # a file, a FIFO, a link loop
    resolved = out.resolve()
    if resolved in (run.resolve(), *run.resolve().parents):
        raise GraspBenchError(f"--out {out} would replace the run folder it reads; name a folder of its own")
    if resolved.exists() and not resolved.is_dir():
        raise GraspBenchError(f"--out {out} is a file; name a folder for the report")
    if resolved.is_dir() and any(resolved.iterdir()) and not (resolved / "report.md").is_file():
        raise GraspBenchError(f"--out {out} holds files that are not a report (it would be replaced whole); "
                              "name a new folder or an earlier report's")
