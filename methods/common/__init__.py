"""What the learned samplers share, so that no method copies (or imports) another. Methods import
these names through `grasp_bench.methods.api`; nothing here imports that module.

The method layer (import the modules themselves): `torch_sampler` (the `TorchSampler` base:
load, seeded `for_tests`, NFE counting, device, gradient mode, `train`), `trainer` (the one
training loop), `distributed` (its data-parallel shards and processes), `checkpoint` (the one checkpoint format and the safe torch-file loader),
`config_io` (`SerialisableConfig`), `validation` (the validation curve), `frame` (the x8
normalised frame, cloud resampling), `se3` (prior, geodesic interpolant, Lie-Euler step),
`keypoint_trunk` (the per-point trunk input of keypoint networks) and `object_frame` (the backbone's object code: unit-RMS VN vectors, the cloud's second moment and
the switchable principal object frame).

Network pieces, re-exported here: a Vector-Neuron point-cloud encoder, gripper keypoints and
their embedding, Fourier time features and MLP blocks.
"""

from grasp_bench.methods.common.gripper_keypoints import (
    SE3DIF_KEYPOINTS,
    KeypointEmbedding,
    transform_keypoints,
)
from grasp_bench.methods.common.mlp import MLP
from grasp_bench.methods.common.point_encoder import (
    VNEncoderConfig,
    VNPointEncoder,
    knn_indices,
)
from grasp_bench.methods.common.time_embedding import GaussianFourierFeatures, TimeEmbedding
from grasp_bench.methods.common.vn_layers import (
    VNLeakyReLU,
    VNLinear,
    VNLinearLeakyReLU,
    VNResnetBlock,
    vn_mean_pool,
)

__all__ = [
    "MLP",
    "SE3DIF_KEYPOINTS",
    "GaussianFourierFeatures",
    "KeypointEmbedding",
    "TimeEmbedding",
    "VNEncoderConfig",
    "VNLeakyReLU",
    "VNLinear",
    "VNLinearLeakyReLU",
    "VNPointEncoder",
    "VNResnetBlock",
    "knn_indices",
    "transform_keypoints",
    "vn_mean_pool",
]
