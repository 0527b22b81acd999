"""Everything a method author needs, from one module.

    from grasp_bench.methods.api import TorchSampler, ObjectObservation, SerialisableConfig, ...

The sampler interface (`GraspSampler`, `ObjectObservation`, `TrainOptions`), the learned-method
base (`TorchSampler`, with the shared trainer, checkpoints and NFE counting), the config base,
the geometry a sampler needs (the normalised frame, the SE(3) prior, interpolant and Lie-Euler
step, pose assembly), and the contract its tests run (`run_contract`, `CONTRACT_CHECKS`).
`methods/template/` is a complete method written against this module alone. The names stay
importable from their home modules too; this module only gathers them.
"""

from grasp_bench.bench.contract import CONTRACT_CHECKS, contract_observation, run_contract
from grasp_bench.bench.errors import CheckpointMissingError, GraspBenchError
from grasp_bench.bench.interface import GraspSampler, ObjectObservation, TrainOptions
from grasp_bench.bench.lie import pose_to_matrix, project_to_so3
from grasp_bench.methods.common.config_io import SerialisableConfig
from grasp_bench.methods.common.frame import from_frame, normalise_batch, resample_cloud, to_frame
from grasp_bench.methods.common.mlp import MLP
from grasp_bench.methods.common.se3 import interpolate, lie_euler_step, relative_log, sample_prior
from grasp_bench.methods.common.torch_sampler import TorchSampler

__all__ = [
    "CONTRACT_CHECKS",
    "CheckpointMissingError",
    "GraspBenchError",
    "GraspSampler",
    "MLP",
    "ObjectObservation",
    "SerialisableConfig",
    "TorchSampler",
    "TrainOptions",
    "contract_observation",
    "from_frame",
    "interpolate",
    "lie_euler_step",
    "normalise_batch",
    "pose_to_matrix",
    "project_to_so3",
    "relative_log",
    "resample_cloud",
    "run_contract",
    "sample_prior",
    "to_frame",
]
