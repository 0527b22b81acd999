"""Network pieces shared by the learned samplers: a Vector-Neuron point-cloud encoder, gripper
keypoints and their embedding, Fourier time features and MLP blocks."""

from grasp_bench.methods.common.gripper_keypoints import (
    SE3DIF_KEYPOINTS,
    KeypointEmbedding,
    transform_keypoints,
)
from grasp_bench.methods.common.mlp import MLP
from grasp_bench.methods.common.point_encoder import (
    VNEncoderConfig,
    VNPointEncoder,
    knn_edge_features,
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
    "knn_edge_features",
    "transform_keypoints",
    "vn_mean_pool",
]
