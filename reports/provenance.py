"""Where a report's numbers come from: the sweeps that computed its current jobs.

Every `grasp-bench sweep` invocation is one row of the store's `runs` table (its arguments,
git revision, package versions, checkpoint digests and simulator settings), and every job
records the run that computed it. A report lists those runs, each with the command that
repeats it, so a published table can be regenerated and audited.
"""

from __future__ import annotations

import json
import shlex
from datetime import datetime, timezone

import pandas as pd

from grasp_bench.bench.core.hashing import sha256_json

__all__ = ["sweep_command", "provenance_lines", "numerics_line", "CROSS_CPU_SPREAD"]

# The noise floor of results made without the CPU numerics pin: the largest change of a
# (method, T, split)'s SR, in points, and the share of verdicts flipped, between the main job on
# torch's own kernels of one CPU and on another choice of kernels (docs/determinism.md, measured
# with `grasp-bench report --compare` on two such stores).
CROSS_CPU_SPREAD = {"sr_points": 1.3, "flipped_share": "0.36 %"}


def _joined(values) -> str:
    return ",".join(str(v) for v in values)


def sweep_command(config: dict) -> str:
    """The `grasp-bench sweep` command line that plans the same jobs as a run with `config`
    (its `runs.config`) and times them alike: the methods it ran (those it resolved, when it was
    given none), budgets, splits, objects, grasps, seeds, presentation, observation, cloud filter, device, the
    folders it read and wrote, and the latency settings. Left out: what changes no stored
    figure (workers, backend, progress)."""
    parts = ["grasp-bench", "sweep"]
    resolved = [info.get("series_of", m) for m, info in config.get("method_info", {}).items()
                if not info.get("filter")]  # not METHOD+FILTER; a series row NAME@STEP by its method
    resolved = list(dict.fromkeys(resolved))
    methods = config.get("methods") or resolved or list(config.get("native_T", {}))
    if methods:
        parts += ["--methods", _joined(methods)]
    parts += ["--T", _joined(config.get("budgets", ())), "--split", _joined(config.get("splits", ()))]
    if config.get("objects") is not None:
        parts += ["--objects", str(config["objects"])]
    parts += ["--grasps", str(config.get("grasps", "?")), "--seeds", _joined(config.get("seeds", (0,)))]
    if config.get("orientation", "canonical") != "random":
        parts += ["--orientation", str(config.get("orientation", "canonical"))]
    if config.get("observation", "full") != "full":
        parts += ["--observation", str(config["observation"]), "--views", str(config.get("views"))]
    if [f for f in config.get("filters", ["none"]) if f != "none"]:  # the cloud filter and its settings
        parts += ["--filter", _joined(config["filters"]), "--oversample", str(config["oversample"]),
                  "--filter-margin", repr(1e3 * config["filter_margin"]),
                  "--filter-min-points", str(config["filter_min_points"])]
    if config.get("device", "cpu") != "cpu":
        parts += ["--device", str(config["device"])]
    for flag in ("data", "checkpoints", "series", "out"):
        if config.get(flag) is not None:
            parts += [f"--{flag}", str(config[flag])]
    for key, flag in (("latency_repeats", "--latency-repeats"), ("latency_threads", "--latency-threads")):
        if config.get(key) is not None:
            parts += [flag, str(config[key])]
    return shlex.join(parts)


def _json(column: object) -> dict:
    """A JSON-object column of `runs` as a dict ({} where it is missing or null)."""
    return (json.loads(column) or {}) if isinstance(column, str) else {}


def _started(seconds: float) -> str:
    return datetime.fromtimestamp(float(seconds), tz=timezone.utc).strftime("%Y-%m-%d %H:%M UTC")


def provenance_lines(runs: pd.DataFrame, planned: pd.DataFrame, jobs: pd.DataFrame | None = None) -> list[str]:
    """Markdown lines: one entry per run that computed a current job (`jobs.run_id`), or that
    planned one still without a result, oldest first, with its date, revision, command, job
    counts, checkpoint digests and simulator fingerprint; then the package versions of the
    newest of them. A job keeps the run that computed it even when a later sweep (another
    revision, say) planned it again and found it done."""
    if runs.empty or planned.empty:
        return ["(no runs)"]
    done = jobs[jobs.status == "done"] if jobs is not None and len(jobs) else planned.iloc[:0]
    computed = done.groupby("run_id").size() if len(done) else pd.Series(dtype=int)
    waiting = planned[~planned.job_key.isin(set(jobs.job_key))] if jobs is not None else planned
    pending = waiting.groupby("run_id").size() if len(waiting) else pd.Series(dtype=int)
    used = runs[runs.run_id.isin(set(computed.index) | set(pending.index))].sort_values("run_id")
    if used.empty:
        return ["(no runs)"]
    lines = []
    for _, run in used.iterrows():
        config = json.loads(run.config)
        digests = ", ".join(f"`{m}` {sha[:12]}" for m, sha in sorted(_json(run.checkpoints).items()) if sha)
        sim = _json(run.sim_config)
        revision = run.git_revision[:12] if isinstance(run.git_revision, str) else "unknown"
        counts = f"{int(computed.get(run.run_id, 0))} current jobs computed"
        if pending.get(run.run_id, 0):
            counts += f", {int(pending[run.run_id])} planned without a result yet"
        lines += [
            f"- run {int(run.run_id)}, {_started(run.started)}, revision `{revision}`, {counts}: "
            f"`{sweep_command(config)}`",
            f"  - checkpoints (sha256): {digests or '-'}; simulator {sha256_json(sim)[:8]}",
        ]
    versions = _json(used.versions.iloc[-1])
    lines.append("- versions: " + ", ".join(f"{k} {v}" for k, v in sorted(versions.items())))
    return lines


def numerics_line(runs: pd.DataFrame) -> str:
    """One line on the CPU kernels behind a store's trials (`bench.core.numerics`): pinned, the same
    on every x86-64 CPU; else the machine's own, with the measured cross-CPU noise floor."""
    records = [_json(c).get("numerics") or {} for c in runs.config] if len(runs) else []
    if records and all(r.get("mode") == "pinned" and r.get("cpu_capability") == "DEFAULT" for r in records):
        return ("Numerics: pinned (ATen `default` kernels, MKL `COMPATIBLE`, one sampling thread): the same "
                "trials on every x86-64 CPU for this torch build, so the bootstrap intervals are the only "
                "noise (grasp-bench's docs/determinism.md).")
    cpus = sorted({f"{r.get('cpu')} ({r.get('cpu_capability')}, {r.get('blas')} {r.get('mkl_branch')})"
                   for r in records if r}) or ["not recorded"]
    floor = CROSS_CPU_SPREAD
    return (f"Numerics: this CPU's own kernels ({'; '.join(cpus)}): trials depend on the CPU. Noise floor "
            f"beside the bootstrap intervals: other kernels moved a (method, T, split)'s SR by up to "
            f"{floor['sr_points']} points and flipped {floor['flipped_share']} of the main job's verdicts "
            "(grasp-bench's docs/determinism.md).")
