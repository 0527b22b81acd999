"""The fast VN encoder against its plain definition: outputs, gradients, equivariance, checkpoint.

`vn_reference` is the oracle for the whole encoder; the oracle itself is checked here against a
loop over points and neighbours in numpy (float64), written from the definitions alone.
"""

import numpy as np
import pytest
import torch
from scipy.spatial.transform import Rotation

from grasp_bench.bench.cli import main
from grasp_bench.bench.core.paths import checkpoint_dir
from grasp_bench.methods.common import VNEncoderConfig, VNLeakyReLU, VNPointEncoder, knn_indices
from grasp_bench.methods.common.checkpoint import read_checkpoint
from grasp_bench.methods.common.vn_layers import vn_relu_ratio
from grasp_bench.methods.common.vn_reference import edge_features, edge_layer, reference_encoder

CONFIG = VNEncoderConfig(hidden_channels=8, out_channels=5, k=6, num_blocks=3)


def _encoder(config: VNEncoderConfig = CONFIG, seed: int = 0) -> VNPointEncoder:
    torch.manual_seed(seed)
    enc = VNPointEncoder(config).double()
    for block in enc.blocks:  # leave the zero init so the residual branches matter in the test
        torch.nn.init.normal_(block.fc1.map.weight, std=0.3)
    return enc


def _cloud(b: int, n: int, seed: int = 0) -> torch.Tensor:
    return torch.randn(b, n, 3, generator=torch.Generator().manual_seed(seed), dtype=torch.float64)


def _numpy_edge_layer(points: np.ndarray, w: np.ndarray, u: np.ndarray, k: int) -> np.ndarray:
    """Edge layer of one cloud (N, 3) by loops: (N, h, 3). VN-ReLU: keep q_c if <q_c, d_c> >= 0,
    else subtract its projection on d_c (with the layers' 1e-6 in the denominator)."""
    out = []
    for x_i in points:
        near = np.argsort(np.linalg.norm(points - x_i, axis=1), kind="stable")[:k]
        acc = 0.0
        for x_j in points[near]:
            q = w @ np.stack((x_j - x_i, x_i, np.cross(x_j, x_i)))  # (h, 3)
            d = u @ q
            for c in range(len(q)):
                dot = q[c] @ d[c]
                if dot < 0:
                    q[c] = q[c] - dot / (d[c] @ d[c] + 1e-6) * d[c]
            acc = acc + q
        out.append(acc / len(near))
    return np.stack(out)


def test_oracle_edge_layer_matches_a_loop_over_edges():
    enc, cloud = _encoder(), _cloud(2, 9)
    params = dict(enc.named_parameters())
    w, u = (params[f"edge.{n}.map.weight"].detach().numpy() for n in ("linear", "act.direction"))
    for k in (4, 20):  # 20 > N: every point is a neighbour
        expected = np.stack([_numpy_edge_layer(c, w, u, k) for c in cloud.numpy()])  # (B, N, h, 3)
        got = edge_layer(params, cloud, k).permute(0, 3, 1, 2)
        np.testing.assert_allclose(got.detach().numpy(), expected, rtol=1e-10, atol=1e-12)
    fast = VNPointEncoder(VNEncoderConfig(8, 5, k=4, num_blocks=3)).double()
    fast.load_state_dict(enc.state_dict())
    expected = np.stack([_numpy_edge_layer(c, w, u, 4) for c in cloud.numpy()])
    np.testing.assert_allclose(fast.edge_layer(cloud).detach().numpy().transpose(0, 1, 3, 2),
                               expected, rtol=1e-10, atol=1e-12)  # fmt: skip


def test_vn_leaky_relu_matches_its_definition_and_gradcheck():
    torch.manual_seed(0)
    layer = VNLeakyReLU(6, negative_slope=0.2).double()
    x = torch.randn(5, 3, 6, dtype=torch.float64, requires_grad=True)  # channels last
    y = layer(x).detach().numpy()
    xn, un = x.detach().numpy(), layer.direction.map.weight.detach().numpy()
    for p in range(5):
        for c in range(6):
            q, d = xn[p, :, c], (xn[p] @ un.T)[:, c]
            relu = q if q @ d >= 0 else q - (q @ d) / (d @ d + 1e-6) * d
            np.testing.assert_allclose(y[p, :, c], 0.2 * q + 0.8 * relu, rtol=1e-12)
    assert (xn[..., None, :] * (xn @ un.T)[..., None]).sum(1).min() < 0  # both branches ran
    assert torch.autograd.gradcheck(layer, (x,))
    dot = torch.randn(4, 7, dtype=torch.float64, requires_grad=True)
    d_sq = torch.rand(4, 7, dtype=torch.float64).add(0.1).requires_grad_()
    assert torch.autograd.gradcheck(vn_relu_ratio, (dot, d_sq))


def test_vn_leaky_relu_with_one_shared_direction_matches_its_definition_and_gradcheck():
    torch.manual_seed(1)
    layer = VNLeakyReLU(6, negative_slope=0.2, share_direction=True).double()
    x = torch.randn(5, 3, 6, dtype=torch.float64, requires_grad=True)
    y = layer(x).detach().numpy()
    xn, un = x.detach().numpy(), layer.direction.map.weight.detach().numpy()  # (1, 6)
    for p in range(5):
        d = (xn[p] @ un.T)[:, 0]
        for c in range(6):
            q = xn[p, :, c]
            relu = q if q @ d >= 0 else q - (q @ d) / (d @ d + 1e-6) * d
            np.testing.assert_allclose(y[p, :, c], 0.2 * q + 0.8 * relu, rtol=1e-12)
    weight = layer.direction.map.weight.detach().clone().requires_grad_()
    shared = lambda x_, w_: torch.func.functional_call(layer, {"direction.map.weight": w_}, (x_,))  # noqa: E731
    assert torch.autograd.gradcheck(shared, (x, weight))  # both the input and the direction's weight


@pytest.mark.parametrize("b, n, k", [(1, 40, 6), (3, 17, 6), (2, 4, 6), (2, 1, 3)])
def test_fast_encoder_matches_the_reference_with_gradients(b, n, k):
    config = VNEncoderConfig(hidden_channels=8, out_channels=5, k=k, num_blocks=3)
    enc, cloud = _encoder(config), _cloud(b, n, seed=n).requires_grad_()
    params = dict(enc.named_parameters())
    inputs = [*params.values(), cloud]  # the cloud's gradient too
    weights = torch.randn(b, 5, 3, generator=torch.Generator().manual_seed(1), dtype=torch.float64)
    fast = enc(cloud)
    fast_grads = torch.autograd.grad((fast * weights).sum(), inputs)
    ref = reference_encoder(params, cloud, config)
    ref_grads = torch.autograd.grad((ref * weights).sum(), inputs)
    assert fast.shape == (b, 5, 3) and ref.abs().max() > 1e-2
    torch.testing.assert_close(fast, ref, rtol=1e-10, atol=1e-12)
    for name, got, expected in zip([*params, "cloud"], fast_grads, ref_grads):
        torch.testing.assert_close(got, expected, rtol=1e-9, atol=1e-11, msg=name)
    torch.testing.assert_close(enc.descriptor(cloud), ref.flatten(1))


def test_fast_encoder_float32_at_shipped_sizes():
    from grasp_bench.methods.graspmf.config import ModelConfig

    config = ModelConfig().encoder
    enc = _encoder(config).float()
    cloud = _cloud(2, 300).float()
    fast, ref = enc(cloud), reference_encoder(dict(enc.named_parameters()), cloud, config)
    scale = ref.abs().max().item()
    assert scale > 1e-3
    torch.testing.assert_close(fast, ref, rtol=0, atol=1e-5 * scale)
    ref.square().sum().backward()
    ref_grads = {name: p.grad.clone() for name, p in enc.named_parameters()}
    enc.zero_grad()
    fast.square().sum().backward()
    for name, p in enc.named_parameters():
        scale = ref_grads[name].abs().max().item()
        torch.testing.assert_close(p.grad, ref_grads[name], rtol=0, atol=1e-4 * scale, msg=name)


def test_equivariant_under_scipy_rotation_and_permutation_invariant():
    enc, cloud = _encoder(), _cloud(2, 30)
    R = torch.from_numpy(Rotation.random(random_state=3).as_matrix())
    out = enc(cloud)
    torch.testing.assert_close(enc(cloud @ R.T), out @ R.T)
    torch.testing.assert_close(enc(cloud[:, torch.randperm(30)]), out)
    assert (out @ R.T - out).abs().max() > 1e-3  # not trivially invariant


def test_bad_cloud_shape_is_one_clear_error():
    with pytest.raises(ValueError, match=r"points must be \(B, N, 3\), got shape \(5, 3\)"):
        _encoder()(torch.zeros(5, 3, dtype=torch.float64))


def test_knn_and_edge_features():
    pts = torch.tensor([[[0.0, 0, 0], [1, 0, 0], [0, 3, 0]]])
    assert sorted(knn_indices(pts, 2)[0, 0].tolist()) == [0, 1]  # itself, then point 1
    assert knn_indices(pts, 10).shape == (1, 3, 3)
    edges = edge_features(pts, 2)
    assert edges.shape == (1, 3, 3, 3, 2)
    torch.testing.assert_close(edges[0, 0, :, 0, 1], torch.tensor([1.0, 0, 0]))  # x_j - x_i
    torch.testing.assert_close(edges[0, 1, :, 0, 1], torch.zeros(3))  # x_i = origin


def test_shipped_checkpoint_loads_strictly_and_gives_the_reference_descriptor():
    path = checkpoint_dir() / "graspmf.pt"
    if not path.exists():
        pytest.skip(f"{path} is not shipped in this install")
    ckpt = read_checkpoint(path)
    weights = {k.removeprefix("encoder."): v for k, v in ckpt.weights.items() if k.startswith("encoder.")}
    enc = VNPointEncoder(VNEncoderConfig(**ckpt.config["model"]["encoder"]))
    enc.load_state_dict(weights, strict=True)
    cloud = _cloud(2, 1024, seed=5).float()
    with torch.no_grad():
        got = enc.descriptor(cloud)
        weights64 = {k: v.double() for k, v in weights.items()}
        ref = reference_encoder(weights64, cloud.double(), enc.config).flatten(1)
    torch.testing.assert_close(got.double(), ref, rtol=0, atol=1e-5 * ref.abs().max().item())


def test_bench_encoder_reports_both_timings_and_the_speed_up(capsys):
    assert main(["bench", "encoder", "--points", "48", "--batch", "2", "--repeats", "2"]) == 0
    out = capsys.readouterr().out
    assert "torch threads 1" in out and "max |fast - reference| output" in out
    rows = [line.split() for line in out.splitlines() if line.startswith(("forward,", "forward+"))]
    assert len(rows) == 2 and all(row[-1].endswith("x") and float(row[-1][:-1]) > 0 for row in rows)
    with pytest.raises(SystemExit) as refused:  # argparse refuses the count: usage, exit status 2
        main(["bench", "encoder", "--repeats", "0"])
    assert refused.value.code == 2 and "--repeats: must be a positive integer, got 0" in capsys.readouterr().err
