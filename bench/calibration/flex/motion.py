"""How far the object moves in a simulated trial, measured as FleX measured it in ACRONYM.

Besides its label, every FleX-labelled ACRONYM grasp records four continuous measures
(`grasps/qualities/flex/object_motion_during_{closing,shaking}_{linear,angular}`): how far the
object moved (m) and turned (rad) while the fingers closed, and while the hand shook it. They
are a far richer calibration signal than the label: a simulator can agree with a label for the
wrong reason, but not with a motion. `MotionWorld` runs the ordinary trial (the same steps,
the same verdict: it only reads poses) and records the same four measures:

* **closing**: from the object's placement to the end of the closing phase, in the world
  (the hand is fixed there), of the object's mesh-frame origin (FleX's displacement matches
  the origin, not the centre of mass: rank correlation 0.69 against 0.57 over the 1000-grasp
  tuning subset, docs/simulator.md) and of its orientation (angle of the relative rotation);
* **shaking**: from the end of the lift to the end of the trial (both shakes and the rest), of
  the same origin and orientation relative to the palm, i.e. how far the object slipped in the
  hand. Only for trials that reach the end (a trial lost earlier has no end pose).

`python -m grasp_bench.bench.calibration.flex.motion --acronym DIR [DIR ...]` simulates a pool
of grasps (`bench.calibration.flex.agreement`'s pools) and prints, per category and pooled, the
simulated and FleX medians, their ratio and Spearman's rank correlation per grasp; `--out` writes every trial's row.
"""

from __future__ import annotations

import argparse
import math
import os
from collections.abc import Sequence
from concurrent.futures import as_completed
from pathlib import Path

import h5py
import numpy as np
import pandas as pd
from scipy.spatial.transform import Rotation
from scipy.stats import spearmanr

from grasp_bench.sim import hand_urdf
from grasp_bench.sim.config import SimConfig, parse_options
from grasp_bench.sim.engine import TrialWorld
from grasp_bench.sim.evaluate import precheck
from grasp_bench.bench.calibration.flex.agreement import (LabelledObject, find_acronym_files, load_labelled_objects,
                                            sample_indices)
from grasp_bench.sim.objects import SimObject
from grasp_bench.sim.pool import WorkerPool
from grasp_bench.sim.verdict import Reason

__all__ = ["MEASURES", "MotionWorld", "read_flex_motion", "simulate_motion", "motion_table"]

MEASURES = ("close_lin", "close_ang", "shake_lin", "shake_ang")
_FLEX_KEYS = {"close_lin": "object_motion_during_closing_linear",
              "close_ang": "object_motion_during_closing_angular",
              "shake_lin": "object_motion_during_shaking_linear",
              "shake_ang": "object_motion_during_shaking_angular"}
_CHUNK = 25  # grasps per worker task


def _angle(a: np.ndarray, b: np.ndarray) -> float:
    """Angle (rad) of the rotation taking (3, 3) orientation a to b."""
    return float(np.linalg.norm(Rotation.from_matrix(b @ a.T).as_rotvec()))


class MotionWorld(TrialWorld):
    """A `TrialWorld` that also records the object's motion during closing and shaking.

    The trial is unchanged (it only adds pose reads, which Bullet does not step on):
    `motion(grasp)` returns the same verdict as `trial(grasp)` and the four `MEASURES` (NaN
    for a phase the trial did not reach).
    """

    def __init__(self, obj: SimObject, config: SimConfig) -> None:
        super().__init__(obj, config)
        self._poses: list[tuple[np.ndarray, np.ndarray]] = []  # (R, origin), one per phase end
        self._start: tuple[np.ndarray, np.ndarray] | None = None

    def _object_pose(self, in_palm: bool) -> tuple[np.ndarray, np.ndarray]:
        """(R, origin) of the object's mesh frame, in the world or in the palm's frame."""
        c = self._client
        com, quat = c.getBasePositionAndOrientation(self._body)  # the inertial frame
        R = Rotation.from_quat(quat).as_matrix() @ Rotation.from_quat(self._inertial_quat).as_matrix().T
        origin = np.asarray(com) - R @ self.obj.com
        if in_palm:
            palm = c.getLinkState(self.hand, hand_urdf.PALM_LINK, computeForwardKinematics=1)
            Rp = Rotation.from_quat(palm[5]).as_matrix()
            R, origin = Rp.T @ R, Rp.T @ (origin - np.asarray(palm[4]))
        return R, origin

    def _reset(self, grasp: np.ndarray) -> None:
        super()._reset(grasp)
        self._start, self._poses = self._object_pose(in_palm=False), []

    def _held(self) -> bool:
        # Called once at the end of each phase: closing, lift, linear shake, the whole trial.
        self._poses.append(self._object_pose(in_palm=bool(self._poses)))
        return super()._held()

    def motion(self, grasp: np.ndarray) -> tuple[Reason, dict[str, float]]:
        """Simulate one (4, 4) grasp (object frame, pre-checked); its verdict and motion."""
        reason = self.trial(grasp)
        out = dict.fromkeys(MEASURES, math.nan)
        if self._poses and self._start is not None:
            (R0, o0), (R1, o1) = self._start, self._poses[0]
            out["close_lin"], out["close_ang"] = float(np.linalg.norm(o1 - o0)), _angle(R0, R1)
        if reason is Reason.SUCCESS and len(self._poses) >= 4:
            (Ra, oa), (Rb, ob) = self._poses[1], self._poses[-1]
            out["shake_lin"], out["shake_ang"] = float(np.linalg.norm(ob - oa)), _angle(Ra, Rb)
        return reason, out


def run_motion_trials(payload: dict[str, object], config: dict[str, object], indices: np.ndarray,
                      grasps: np.ndarray) -> list[dict[str, object]]:
    """Worker task: one row (index, reason, the four measures) per pre-checked grasp."""
    world = MotionWorld(SimObject.from_payload(payload), SimConfig.from_dict(config))
    try:
        rows = []
        for i, g in zip(indices, grasps):
            reason, motion = world.motion(g)
            rows.append({"index": int(i), "reason": reason.value, **motion})
        return rows
    finally:
        world.close()


def read_flex_motion(path: str | Path) -> dict[str, np.ndarray] | None:
    """FleX's four motion arrays of an ACRONYM file (by `MEASURES` name), or None when absent."""
    with h5py.File(path, "r") as f:
        group = f.get("grasps/qualities/flex")
        if group is None or any(k not in group for k in _FLEX_KEYS.values()):
            return None
        return {name: np.asarray(group[key][()], dtype=np.float64) for name, key in _FLEX_KEYS.items()}


def simulate_motion(objects: Sequence[LabelledObject], indices: Sequence[np.ndarray],
                    flex: Sequence[dict[str, np.ndarray] | None], config: SimConfig = SimConfig(),
                    workers: int | None = None) -> pd.DataFrame:
    """Simulate the chosen grasps of every object, recording motion; one row per grasp.

    Returns:
        Columns `object, category, index, label, success, reason`, the simulated `MEASURES`
        and FleX's as `flex_<measure>` (NaN where the file has none). Grasps the pre-check
        rejects get their reason and no motion.
    """
    tasks, rows = [], []
    cfg = config.to_dict()
    for o, idx in zip(objects, indices):
        checked = precheck(o.data.obj, o.data.grasps[idx], config)
        rows += [{"object": o.name, "index": int(i), "reason": r.value}
                 for i, r in zip(idx, checked) if r is not None]
        todo = np.array([i for i, r in zip(idx, checked) if r is None], dtype=np.int64)
        payload = o.data.obj.to_payload()
        tasks += [(o.name, payload, todo[s:s + _CHUNK]) for s in range(0, len(todo), _CHUNK)]
    workers = max(1, min(workers or os.cpu_count() or 1, len(tasks) or 1))
    grasps = {o.name: o.data.grasps for o in objects}
    with WorkerPool(workers) as pool:
        futures = {pool.submit(run_motion_trials, payload, cfg, chunk, grasps[name][chunk]): name
                   for name, payload, chunk in tasks}
        for future in as_completed(futures):
            rows += [{"object": futures[future], **row} for row in future.result()]
    columns = ["object", "category", "index", "label", "success", "reason", *MEASURES,
               *(f"flex_{m}" for m in MEASURES)]
    if not rows:
        return pd.DataFrame(columns=columns)
    df = pd.DataFrame(rows)
    meta = {o.name: (o.category, o.data.labels, f) for o, f in zip(objects, flex)}
    df["category"] = [meta[n][0] for n in df.object]
    df["label"] = [bool(meta[n][1][i]) for n, i in zip(df.object, df["index"])]
    df["success"] = df.reason == Reason.SUCCESS.value
    for m in MEASURES:
        if m not in df:
            df[m] = math.nan
        df[f"flex_{m}"] = [meta[n][2][m][i] if meta[n][2] is not None else math.nan
                           for n, i in zip(df.object, df["index"])]
    return df.sort_values(["object", "index"]).reset_index(drop=True)[columns]


def motion_table(trials: pd.DataFrame) -> pd.DataFrame:
    """Per category and pooled, per measure: grasps compared, the simulated and FleX medians,
    their ratio and Spearman's rank correlation over grasps.

    Closing measures compare every trial that reached the end of closing; shaking measures
    only the grasps that both the simulator and FleX hold (a lost object's motion says how far
    it flew, not how it was held).
    """
    records = []
    groups = [*trials.groupby("category", sort=True), ("pooled", trials)]
    for name, g in groups:
        for m in MEASURES:
            d = g if m.startswith("close") else g[g.success & g.label]
            d = d[d[m].notna() & d[f"flex_{m}"].notna()]
            sim, flex = d[m].median(), d[f"flex_{m}"].median()
            rho = spearmanr(d[m], d[f"flex_{m}"]).statistic if len(d) > 2 else math.nan
            records.append({"category": name, "measure": m, "n": len(d), "sim_median": sim,
                            "flex_median": flex, "ratio": sim / flex if flex else math.nan,
                            "spearman": rho})
    return pd.DataFrame(records)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--acronym", type=Path, nargs="+", required=True, metavar="DIR")
    parser.add_argument("--pool", default="tuning", choices=("tuning", "holdout", "all"))
    parser.add_argument("--per-object", type=int, default=0,
                        help="grasps drawn per object from the pool (0: the whole pool)")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--workers", type=int, default=None)
    parser.add_argument("--sim", action="append", default=[], metavar="FIELD=VALUE",
                        help="a SimConfig field to change (repeatable)")
    parser.add_argument("--out", type=Path, default=None, help="CSV of every trial's row")
    args = parser.parse_args(argv)
    config = SimConfig().replace(**parse_options(args.sim))
    objects = load_labelled_objects(args.acronym)
    indices = [sample_indices(o.data.labels, args.per_object or None, args.pool, args.seed)
               for o in objects]
    files = {p.stem: p for folder in args.acronym for p in find_acronym_files(folder)}
    flex = [read_flex_motion(files[o.name]) for o in objects]
    trials = simulate_motion(objects, indices, flex, config, args.workers)
    if args.out:
        args.out.parent.mkdir(parents=True, exist_ok=True)
        trials.to_csv(args.out, index=False)
    print(f"config: {config.fingerprint()[:8]}  pool: {args.pool}  grasps: {len(trials)}")
    print(motion_table(trials).to_string(index=False, float_format=lambda v: f"{v:.4g}"))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
