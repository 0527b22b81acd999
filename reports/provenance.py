"""Where a report's numbers come from: the sweeps that planned its current jobs.

Every `grasp-bench sweep` invocation is one row of the store's `runs` table (its arguments,
git revision, package versions, checkpoint digests and simulator settings). A report lists the
runs its current jobs were last planned by, each with the command that repeats it, so a
published table can be regenerated and audited.
"""

from __future__ import annotations

import json
from datetime import datetime, timezone

import pandas as pd

from grasp_bench.bench.hashing import sha256_json

__all__ = ["sweep_command", "provenance_lines"]


def _joined(values) -> str:
    return ",".join(str(v) for v in values)


def sweep_command(config: dict) -> str:
    """The `grasp-bench sweep` command line that plans the same jobs as a run with `config`
    (its `runs.config`): methods, budgets, splits, objects, grasps, seeds, presentation,
    observation, device and the folders it read; settings that change no result (workers,
    backend, latency repeats) are left out."""
    parts = ["grasp-bench sweep"]
    methods = config.get("methods")
    if methods:
        parts.append(f"--methods {_joined(methods)}")
    parts += [f"--T {_joined(config.get('budgets', ()))}", f"--split {_joined(config.get('splits', ()))}"]
    if config.get("objects") is not None:
        parts.append(f"--objects {config['objects']}")
    parts += [f"--grasps {config.get('grasps', '?')}", f"--seeds {_joined(config.get('seeds', (0,)))}"]
    if config.get("orientation", "canonical") != "random":
        parts.append(f"--orientation {config.get('orientation', 'canonical')}")
    if config.get("observation", "full") != "full":
        parts.append(f"--observation {config['observation']} --views {config.get('views')}")
    if config.get("device", "cpu") != "cpu":
        parts.append(f"--device {config['device']}")
    for flag in ("data", "checkpoints", "out"):
        if config.get(flag) is not None:
            parts.append(f"--{flag} {config[flag]}")
    return " ".join(parts)


def _started(seconds: float) -> str:
    return datetime.fromtimestamp(float(seconds), tz=timezone.utc).strftime("%Y-%m-%d %H:%M UTC")


def provenance_lines(runs: pd.DataFrame, planned: pd.DataFrame) -> list[str]:
    """Markdown lines: one entry per run that planned a current job (oldest first) with its
    date, revision, command, job count, checkpoint digests and simulator fingerprint, then the
    package versions of the newest of them."""
    if runs.empty or planned.empty:
        return ["(no runs)"]
    counts = planned.groupby("run_id").size()
    used = runs[runs.run_id.isin(counts.index)].sort_values("run_id")
    lines = []
    for _, run in used.iterrows():
        config = json.loads(run.config)
        checkpoints = json.loads(run.checkpoints) if isinstance(run.checkpoints, str) else {}
        digests = ", ".join(f"`{m}` {sha[:12]}" for m, sha in sorted(checkpoints.items()) if sha)
        sim = json.loads(run.sim_config) if isinstance(run.sim_config, str) else {}
        revision = run.git_revision[:12] if isinstance(run.git_revision, str) else "unknown"
        lines += [
            f"- run {int(run.run_id)}, {_started(run.started)}, revision `{revision}`, "
            f"{int(counts[run.run_id])} current jobs: `{sweep_command(config)}`",
            f"  - checkpoints (sha256): {digests or '-'}; simulator {sha256_json(sim)[:8]}",
        ]
    versions = json.loads(used.versions.iloc[-1]) if isinstance(used.versions.iloc[-1], str) else {}
    lines.append("- versions: " + ", ".join(f"{k} {v}" for k, v in sorted(versions.items())))
    return lines
