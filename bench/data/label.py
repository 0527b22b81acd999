"""The one place the dataset builder talks to the simulator (`grasp_bench.sim`)."""

from __future__ import annotations

import numpy as np
import trimesh

from grasp_bench.bench.core.errors import GraspBenchError

__all__ = ["SimulatorUnavailableError", "simulator_fingerprint", "label_grasps"]


class SimulatorUnavailableError(GraspBenchError):
    """`grasp_bench.sim` cannot be imported, so grasps cannot be labelled."""


def _sim():  # noqa: ANN202 - returns the three simulator entry points
    try:
        from grasp_bench.sim.config import SimConfig
        from grasp_bench.sim.evaluate import evaluate_grasps
        from grasp_bench.sim.objects import SimObject
    except ImportError as exc:
        raise SimulatorUnavailableError(f"the grasp simulator is not available: {exc}") from exc
    return SimConfig, SimObject, evaluate_grasps


def simulator_fingerprint() -> str:
    """Verdict fingerprint of the default simulator settings that label the embedded dataset
    (`SimConfig.verdict_fingerprint`: options that only change a trial's cost leave it alone)."""
    SimConfig, _, _ = _sim()
    return SimConfig().verdict_fingerprint()


def label_grasps(
    mesh: trimesh.Trimesh,
    grasps: np.ndarray,
    *,
    name: str,
    mass: float | None = None,
    friction: float | None = None,
    workers: int | None = 1,
) -> tuple[np.ndarray, list[str]]:
    """Simulate each grasp with the default protocol.

    Args:
        mesh: watertight mesh in metres (the grasps' frame).
        grasps: (n, 4, 4) hand poses.
        workers: simulator worker processes (verdicts do not depend on it).
    Returns:
        (success (n,) bool, reasons: n reason strings, e.g. "success", "dropped_during_shake").
    """
    SimConfig, SimObject, evaluate_grasps = _sim()
    obj = SimObject.from_mesh(mesh, mass=mass, friction=friction, name=name)
    verdicts = evaluate_grasps(obj, grasps, config=SimConfig(), workers=workers)
    success = np.array([v.success for v in verdicts], dtype=bool)
    return success, [str(v.reason.value) for v in verdicts]
