"""`grasp-bench report`: every table, plot and recording of a run folder, in RUN/report/."""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pandas as pd

from grasp_bench.bench.core.atomic import atomic_dir
from grasp_bench.bench.core.errors import GraspBenchError
from grasp_bench.reports import compute_curve, plots, tables
from grasp_bench.reports.filter_effect import filter_effect_table
from grasp_bench.reports.paper_results import PAPER_SOURCE, paper_table
from grasp_bench.reports.provenance import numerics_line, provenance_lines
from grasp_bench.reports.completeness import (
    completeness_notes,
    failed_jobs,
    mark_partial_rows,
    missing_jobs,
)
from grasp_bench.reports.compute_curve import is_series_row
from grasp_bench.reports.summary import (
    is_main_row,
    load_frames,
    orientations,
    per_budget,
    per_object,
    reference_methods,
    select_observation,
    store_method_info,
)

__all__ = ["ReportResult", "data_label", "write_report"]


@dataclass
class ReportResult:
    """The files written and what the store was missing."""

    folder: Path
    files: list[Path] = field(default_factory=list)
    missing_jobs: int = 0
    failed_jobs: int = 0
    notes: list[str] = field(default_factory=list)


def _latest_config(runs: pd.DataFrame) -> dict:
    return json.loads(runs.sort_values("run_id").config.iloc[-1]) if len(runs) else {}


def _record_grasps(path: Path, trials: pd.DataFrame, data_dir: str | None, max_objects: int = 6,
                   max_grasps: int = 100) -> Path | None:
    """grasps.rrd: each object's mesh, then per budget T (timeline `budget_T`) every method's
    sampled grasps coloured by success."""
    from grasp_bench.bench.data.acronym import read_grasp_file
    from grasp_bench.bench.data.manifest import load_manifest
    from grasp_bench.reports.recording import log_grasps, log_mesh, open_recording

    manifest = load_manifest(data_dir) if data_dir else None
    rec = open_recording(path)
    objects = list(dict.fromkeys(trials.object))[:max_objects]
    for obj in objects:
        if manifest is not None:
            try:
                _, h5 = manifest.find(obj)
                log_mesh(rec, f"objects/{obj}", read_grasp_file(h5, manifest.mesh_root, load_extras=False).mesh())
            except Exception:  # noqa: BLE001 - a moved dataset still gets its grasps drawn
                pass
        rows = trials[(trials.object == obj) & (trials.seed == trials.seed.min())]
        for (method, T), g in rows.groupby(["method", "T"]):
            rec.set_time("budget_T", sequence=int(T))
            g = g.head(max_grasps)
            log_grasps(rec, f"objects/{obj}/{method}", np.stack(g.pose.to_list()), g.success.to_numpy(bool))
    rec.flush()
    return path


def write_report(run_dir: Path, recording: bool = True, out: Path | None = None) -> ReportResult:
    """Write RUN/report/ (or `out`) from RUN/results.sqlite, replacing the folder whole; works on
    a partial store and says what's missing."""
    store = Path(run_dir) / "results.sqlite"
    frames = load_frames(store)
    final = Path(out) if out is not None else Path(run_dir) / "report"
    try:
        with atomic_dir(final) as folder:  # a report that fails half-way leaves the old one in place
            result = _write_into(folder, frames, recording)
    except OSError as exc:  # a full disk, read-only media
        raise GraspBenchError(f"{final}: cannot write the report ({exc.strerror or exc}); an earlier report "
                              "there is left as it was") from None
    result.folder = final
    result.files = [final / p.relative_to(folder) for p in result.files]
    return result


def _write_into(folder: Path, every: dict[str, pd.DataFrame], recording: bool) -> ReportResult:
    """Every file of the report, into `folder`.

    The main tables, plots and recording cover the full-cloud jobs; single-view jobs
    (`--observation partial`) get the partial-observation table of their own.
    """
    result = ReportResult(folder)
    config = _latest_config(every["runs"])
    info = store_method_info(every["runs"])
    whole = every
    every, series = _split_series(whole, info)  # the series rows (`sweep --series`) have their own page
    compute_lines = _write_compute(folder, series, info, result) if series is not None else []
    frames = select_observation(every, "full")
    objects = per_object(frames["trials"], frames["samples"])
    budgets = per_budget(objects)

    main = mark_partial_rows(tables.main_table(budgets, info), budgets, frames["planned"], frames["jobs"])
    variants = mark_partial_rows(tables.variants_table(budgets, info), budgets, frames["planned"], frames["jobs"])
    if not variants.empty:
        result.files += tables.write_table(variants, folder / "variants_table")
    against_paper = {name: paper_table(budgets, name) for name in ("main", "ablation")}
    for name, table in against_paper.items():
        if not table.empty:
            result.files += tables.write_table(table, folder / f"paper_{name}_table", ("md", "csv"))
    partial = _partial_table(select_observation(every, "partial"), info)
    if partial is not None:
        result.files += tables.write_table(partial, folder / "partial_table")
    latency = tables.latency_table(budgets)
    failures = tables.failure_table(frames["trials"])
    filtered = tables.filter_table(every["trials"], every["samples"])
    if not filtered.empty:
        result.files += tables.write_table(filtered, folder / "filter_table", ("md", "csv"))
    effect = filter_effect_table(budgets, frames["trials"])  # full clouds: each filtered row beside its raw row
    if not effect.empty:
        result.files += tables.write_table(effect, folder / "filter_effect", ("md", "csv"))
    result.files += tables.write_table(main, folder / "main_table")
    result.files += tables.write_table(latency, folder / "latency_table", ("md", "csv"))
    result.files += tables.write_table(budgets, folder / "budget_table", ("csv",))
    result.files += tables.write_table(objects, folder / "per_object", ("csv",))
    failed = failed_jobs(whole["jobs"])  # the series rows' failed jobs too
    failures_out = pd.concat(
        [failures.assign(kind="reasons"),
         failed[["method", "T", "split", "object", "seed", "message"]].assign(kind="failed_job")],
        ignore_index=True,
    )  # fmt: skip
    failures_out.to_csv(folder / "failures.csv", index=False)
    result.files.append(folder / "failures.csv")

    figures = []
    counts = sorted({int(n) for n in frames["trials"].groupby("job_key").size()}) if len(frames["trials"]) else []
    grasps = counts[0] if len(counts) == 1 else config.get("grasps", "?")
    if len(counts) > 1:  # grasps per job is part of the job key, so one store can hold several
        result.notes.append(f"the jobs sampled different numbers of grasps ({', '.join(map(str, counts))}): "
                            "latencies, and EMDs above all, compare only within one count")
        grasps = "/".join(map(str, counts))
    config = {**config, "grasps": grasps}
    # The plots draw the main table's methods; the other variants have their table (a plot of
    # every ablation beside every method would be unreadable).
    plotted = budgets[[is_main_row(info, m) for m in budgets.method]]
    if not plotted.empty:
        figures = [
            plots.budget_plot(plotted, "sr_mean", "success rate (%)", folder / "budget_sr.png", scale=100,
                              band=("sr_ci_low", "sr_ci_high")),
            plots.budget_plot(plotted, "emd_mean", "EMD to ground truth", folder / "budget_emd.png", err="emd_std"),
            plots.budget_plot(plotted, "latency_ms", f"latency for {grasps} grasps (ms)",
                              folder / "budget_latency.png", log_y=True),
            plots.pareto_plot(plotted, folder / "pareto.png", grasps, reference_methods(info)),
        ]  # fmt: skip
        result.files += figures
    if recording and not frames["trials"].empty:
        result.files.append(_record_grasps(folder / "grasps.rrd", frames["trials"], config.get("data_dir")))

    missing = missing_jobs(whole["planned"], whole["jobs"])  # the series rows' too
    result.missing_jobs, result.failed_jobs = len(missing), len(failed)
    result.notes += completeness_notes(missing, failed)
    modes = orientations(whole["runs"], whole["planned"])
    sections = _MarkdownSections(variants, against_paper, provenance_lines(whole["runs"], whole["planned"], whole["jobs"]),
                                 filtered, compute_lines, effect)
    _write_markdown(folder, main, latency, failures, figures, result.notes, config, modes, partial, sections,
                    numerics=numerics_line(every["runs"]))
    result.files.append(folder / "report.md")
    return result


@dataclass
class _MarkdownSections:
    """The report's optional sections: variants, the paper's numbers, where the numbers come from."""

    variants: pd.DataFrame
    against_paper: dict[str, pd.DataFrame]
    provenance: list[str]
    filtered: pd.DataFrame | None = None  # `tables.filter_table`
    compute: list[str] = field(default_factory=list)  # `_write_compute`'s section
    effect: pd.DataFrame | None = None  # `filter_effect.filter_effect_table`

    def table_lines(self) -> list[str]:
        """The variants' and the paper's tables, for after the main table."""
        out = []
        if not self.variants.empty:
            out += ["## Variants (each method with variants, then its ablations and sampling variants)", "",
                    self.variants.to_markdown(index=False), ""]
        titles = {"main": "Against the paper: main table", "ablation": "Against the paper: ablations (T = 5)"}
        for name, table in self.against_paper.items():
            if not table.empty:
                out += [f"## {titles[name]}", "",
                        f"`paper` columns: {PAPER_SOURCE}; copied, not measured here. The others: this "
                        "store (SR mean across objects).", "", table.to_markdown(index=False), ""]
        if self.filtered is not None and not self.filtered.empty:
            out += ["## Cloud filter (rows `METHOD+FILTER`: K x N grasps drawn, the first N the filter kept "
                    "simulated, a shortfall counted as failures; docs/filter.md)", "",
                    self.filtered.to_markdown(index=False), ""]
        if self.effect is not None and not self.effect.empty:
            out += ["### What the filter changes (full clouds: each filtered row beside its raw row; failure "
                    "shares in % of each row's failed trials, `filtered out` the grasps no survivor filled)", "",
                    self.effect.to_markdown(index=False), ""]
        return out + self.compute

    def provenance_lines(self) -> list[str]:
        return ["## Provenance (the sweeps that planned the current jobs)", "", *self.provenance, ""]


_ROW_TABLES = ("trials", "samples", "jobs", "planned")


def _split_series(every: dict[str, pd.DataFrame], info: dict[str, dict]
                  ) -> tuple[dict[str, pd.DataFrame], dict[str, pd.DataFrame] | None]:
    """`every` without its series rows, and the series rows' frames (None when there are none)."""
    rows = {m for m in info if is_series_row(info, m)}
    if not rows:
        return every, None
    inside = {t: every[t].method.isin(rows) for t in _ROW_TABLES}
    rest = {**every, **{t: every[t][~inside[t]].reset_index(drop=True) for t in _ROW_TABLES}}
    series = {**every, **{t: every[t][inside[t]].reset_index(drop=True) for t in _ROW_TABLES}}
    return rest, series


def _write_compute(folder: Path, series: dict[str, pd.DataFrame], info: dict[str, dict],
                   result: ReportResult) -> list[str]:
    """The compute curve's files (full-cloud series jobs) into `folder`; its report.md section."""
    compute_curve.check_one_recipe(series["jobs"], series["runs"])
    frames = select_observation(series, "full")
    curve = compute_curve.curve_table(per_budget(per_object(frames["trials"], frames["samples"])), info)
    if curve.empty:
        return []
    native = {i["series_of"]: i.get("native_T") for i in info.values() if i.get("series_of")}
    trend = compute_curve.trend_table(curve)
    fastest = compute_curve.fastest_table(compute_curve.native_lines(curve, native))
    result.files += tables.write_table(curve, folder / "compute_curve", ("md", "csv"))
    result.files += tables.write_table(trend, folder / "compute_trend", ("md", "csv"))
    result.files += tables.write_table(fastest, folder / "compute_fastest", ("csv",))
    result.files.append(compute_curve.compute_plot(curve, folder / "compute_curve.png"))
    lines = ["## Success rate against training compute (series rows `NAME@STEP`: one training run's kept "
             "checkpoints; SR in %, 95 % bootstrap interval over objects)", "",
             curve.round(3).to_markdown(index=False), "",
             "Trend: SR = a + b log2(step) per line, over its steps after its last 0 % (three at least); "
             f"`extrapolated` carries it to {compute_curve.PAPER_STEPS:,} "
             "steps (the GraspMF paper's), an extrapolation with its 95 % prediction interval, not a measurement.",
             "", trend.round(3).to_markdown(index=False) if not trend.empty else "(no line has 3 such steps)", ""]
    if not fastest.empty:
        pivot = fastest.assign(line=fastest.method + " T=" + fastest["T"].astype(str)).pivot_table(
            index=["split", "core_hours"], columns="line", values="sr").round(1)
        lines += ["Native budgets at equal compute (SR interpolated in log core-hours):", "",
                  pivot.reset_index().to_markdown(index=False), ""]
    return lines + ["![compute_curve](compute_curve.png)", ""]


def _partial_table(frames: dict[str, pd.DataFrame], info: dict[str, dict]) -> pd.DataFrame | None:
    """The main table's rows over the single-view jobs (each object's SR averaged over its
    views and seeds), with a `views` column; None when the store has no such job."""
    if frames["trials"].empty:
        return None
    budgets = per_budget(per_object(frames["trials"], frames["samples"]))
    table = mark_partial_rows(tables.main_table(budgets, info), budgets, frames["planned"], frames["jobs"])
    views = frames["trials"].groupby(["method", "T"])["view"].nunique()
    table.insert(2, "views", [int(views.get((m, T), 0)) for m, T in zip(table.method, table["T"])])
    return table


_ORIENTATION_TEXT = {
    "random": "random (each object and seed shown to every method in one seeded random rotation; "
              "grasps mapped back to the object frame before simulation)",
    "canonical": "canonical (objects as stored)",
}


def orientation_line(modes: list[str]) -> str:
    """The report's line on how objects were presented (`--orientation` of the current jobs)."""
    if not modes:
        return "Orientation: - (no jobs)."
    if len(modes) > 1:
        return f"Orientation: mixed ({', '.join(modes)}): the current jobs come from runs of both modes."
    return f"Orientation: {_ORIENTATION_TEXT.get(modes[0], modes[0])}."


def data_label(data_dir: str) -> str:
    """How the report names the swept dataset. The embedded one by its place in the package, the
    same on every clone and install (the sweep records the absolute folder); any other folder as
    recorded."""
    from grasp_bench.bench.data.manifest import default_data_dir

    in_package = default_data_dir().parts[-3:]  # ("bench", "data", "embedded")
    if Path(data_dir).parts[-3:] == in_package:
        return f"the embedded dataset (`{'/'.join(in_package)}`)"
    return f"`{data_dir}`"


def _write_markdown(folder: Path, main, latency, failures, figures, notes, config, modes,
                    partial=None, sections: _MarkdownSections | None = None, numerics: str | None = None) -> None:
    lines = ["# grasp-bench report", ""]
    if notes:
        lines += ["**Incomplete:**", "", *[f"- {n.strip()}" for n in notes], ""]
    lines += [
        f"Grasps per job: {config.get('grasps', '?')}; seeds: {config.get('seeds', '?')}; "
        f"data: {data_label(config.get('data_dir', '?'))}.",
        "",
        orientation_line(modes),
        "",
        *([numerics, ""] if numerics else []),
        f"## Main table (SR over sampled grasps per object, mean ± std across objects; orientation: "
        f"{'/'.join(modes) or '-'})",
        "",
        main.to_markdown(index=False) if not main.empty else
        "(no full-cloud jobs in this store" + ("; see Partial observation below)" if partial is not None else ")"),
        "",
        *(sections.table_lines() if sections is not None else []),
        f"## Latency ({config.get('grasps', '?')} grasps per call, median after warm-up; `threads`: "
        "torch threads while timing; `busy`: other processes loaded the machine meanwhile)",
        "",
        latency.to_markdown(index=False),
        "",
        *([] if partial is None else [
            "## Partial observation (each method shown single-view clouds, one job per view; SR per "
            "object averaged over its views and seeds, then mean ± std across objects)",
            "",
            partial.to_markdown(index=False),
            "",
        ]),
        "## Failure reasons (fraction of trials)",
        "",
        failures.to_markdown(index=False),
        "",
    ]
    for fig in figures:
        lines += [f"![{fig.stem}]({fig.name})", ""]
    if sections is not None:
        lines += sections.provenance_lines()
    (folder / "report.md").write_text("\n".join(lines))
