"""Shared network pieces: VN equivariance, shapes, determinism, keypoints, time features."""

import pytest
import torch

from grasp_bench.bench.core.lie import random_so3
from grasp_bench.methods.common import (
    MLP,
    SE3DIF_KEYPOINTS,
    KeypointEmbedding,
    TimeEmbedding,
    VNEncoderConfig,
    VNLeakyReLU,
    VNLinearLeakyReLU,
    VNPointEncoder,
    VNResnetBlock,
    transform_keypoints,
)

CONFIG = VNEncoderConfig(hidden_channels=8, out_channels=5, k=6, num_blocks=2)


def _encoder(seed: int = 0) -> VNPointEncoder:
    torch.manual_seed(seed)
    enc = VNPointEncoder(CONFIG).double()
    for block in enc.blocks:  # leave the zero init so the residual branches matter in the test
        torch.nn.init.normal_(block.fc1.map.weight, std=0.3)
    return enc


def _cloud(b: int = 2, n: int = 64, seed: int = 0) -> torch.Tensor:
    return torch.randn(b, n, 3, generator=torch.Generator().manual_seed(seed), dtype=torch.float64)


def test_encoder_shapes_and_descriptor():
    enc = _encoder()
    out = enc(_cloud())
    assert out.shape == (2, 5, 3)
    assert enc.descriptor(_cloud()).shape == (2, enc.descriptor_dim) == (2, 15)
    torch.testing.assert_close(enc.descriptor(_cloud()), out.flatten(1))


def test_encoder_is_rotation_equivariant_and_permutation_invariant():
    enc, cloud = _encoder(), _cloud()
    R = random_so3(2, generator=torch.Generator().manual_seed(1), dtype=torch.float64)
    rotated = enc(cloud @ R.transpose(-1, -2))
    torch.testing.assert_close(rotated, enc(cloud) @ R.transpose(-1, -2))
    perm = torch.randperm(cloud.shape[1])
    torch.testing.assert_close(enc(cloud[:, perm]), enc(cloud))
    # The output is not trivially zero or rotation-invariant.
    assert (rotated - enc(cloud)).abs().max() > 1e-3


def test_encoder_is_deterministic_for_seed():
    a, b, c = _encoder(0), _encoder(0), _encoder(1)
    torch.testing.assert_close(a(_cloud()), b(_cloud()))
    assert not torch.allclose(a(_cloud()), c(_cloud()))


def test_vn_layers_are_equivariant():
    x = torch.randn(4, 10, 3, 6, dtype=torch.float64)  # channels last: (..., 3, C)
    R = random_so3(1, dtype=torch.float64)[0]
    torch.manual_seed(0)
    for layer in (VNLeakyReLU(6, 0.2), VNLinearLeakyReLU(6, 7, 0.0), VNResnetBlock(6, 4, 5)):
        layer = layer.double()
        rot = lambda v: torch.einsum("ij,...jc->...ic", R, v)  # noqa: E731
        torch.testing.assert_close(layer(rot(x)), rot(layer(x)))


def test_vn_relu_removes_the_negative_component():
    layer = VNLeakyReLU(1, negative_slope=0.0).double()
    torch.nn.init.ones_(layer.direction.map.weight)
    x = torch.tensor([1.0, 2.0, 0.0], dtype=torch.float64).view(1, 3, 1)  # d = q
    torch.testing.assert_close(layer(x), x)
    torch.nn.init.constant_(layer.direction.map.weight, -1.0)  # d = -q: q projects to zero
    torch.testing.assert_close(layer(x), torch.zeros_like(x), atol=1e-5, rtol=0)


def test_keypoints_in_metres_and_rigid_transform():
    assert SE3DIF_KEYPOINTS.shape == (30, 3)
    z = SE3DIF_KEYPOINTS[:, 2]
    assert -0.03 < z.min() < 0 and 0.13 < z.max() < 0.15
    R = random_so3(5, dtype=torch.float64)
    p = torch.randn(5, 3, dtype=torch.float64)
    pts = transform_keypoints(R, p, SE3DIF_KEYPOINTS)
    assert pts.shape == (5, 30, 3)
    torch.testing.assert_close(pts[2, 7], R[2] @ SE3DIF_KEYPOINTS[7] + p[2])
    emb = KeypointEmbedding(16, SE3DIF_KEYPOINTS)
    assert emb(R.float(), p.float()).shape == (5, 30, 16) and emb.num_keypoints == 30


def test_time_embedding_fixed_frequencies_and_shapes():
    a, b = TimeEmbedding(12, fourier_dim=8), TimeEmbedding(12, fourier_dim=8)
    torch.testing.assert_close(a.features.weights, b.features.weights)
    assert not any(p is a.features.weights for p in a.parameters())
    assert a(torch.rand(3, 4)).shape == (3, 4, 12)
    feats = a.features(torch.rand(7))
    torch.testing.assert_close(feats[:, :4] ** 2 + feats[:, 4:] ** 2, torch.ones(7, 4))
    with pytest.raises(ValueError):
        TimeEmbedding(4, fourier_dim=7)


def test_mlp_shapes_and_zero_last():
    mlp = MLP(5, [8, 8], 3, zero_last=True)
    assert len([m for m in mlp.modules() if isinstance(m, torch.nn.Linear)]) == 3
    out = mlp(torch.randn(2, 4, 5))
    assert out.shape == (2, 4, 3) and torch.count_nonzero(out) == 0
