"""PyBullet grasp evaluator (ACRONYM protocol). Knows nothing about methods: input is an
object and a batch of 4x4 grasp poses, output is one verdict per grasp.

    from grasp_bench.sim import SimObject, SimConfig, evaluate_grasps
    obj = SimObject.from_mesh("mug.obj", scale=0.00027, mass=0.013)
    verdicts = evaluate_grasps(obj, grasps)          # grasps: (n, 4, 4) in the mesh frame
    [v.success for v in verdicts], [v.reason.value for v in verdicts]
    evaluate_objects([(obj, grasps), (other, more)])  # many objects, one worker pool

The simulator reads no dataset: `grasp_bench.bench.calibration.flex` scores it against FleX
labels over ACRONYM folders and searches its settings jointly over them (docs/simulator.md).

Scripts that call `evaluate_grasps` with several workers need the usual
`if __name__ == "__main__":` guard (workers are spawned, not forked).
"""

from grasp_bench.sim.config import SimConfig
from grasp_bench.sim.errors import InvalidGraspsError, InvalidMeshError
from grasp_bench.sim.evaluate import evaluate_grasps, evaluate_objects
from grasp_bench.sim.objects import SimObject
from grasp_bench.sim.verdict import Reason, Verdict

__all__ = [
    "SimConfig",
    "SimObject",
    "Verdict",
    "Reason",
    "evaluate_grasps",
    "evaluate_objects",
    "InvalidMeshError",
    "InvalidGraspsError",
]
