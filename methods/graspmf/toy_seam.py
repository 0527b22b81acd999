"""SO(3) "baseball seam" toy (paper Fig. 2): Flow Matching vs MeanFlow at few steps.

Target: rotations whose z-axis R e3 runs along a closed seam curve on S^2, with the y-axis R e2
tangent to the curve. The seam is the tennis-ball curve
    c(u) = (a cos u + b cos 3u, a sin u - b sin 3u, 2 sqrt(ab) sin 2u),  a + b = 1,
which lies on the unit sphere. Both models share the backbone (6 hidden SiLU layers of width 32,
the times concatenated to every layer's input) and the training data:

* FM: Lie-algebra (body velocity) head, Riemannian CFM (eq. cfm_loss) and Lie-Euler steps
  R <- R exp(dt v(R, t)).
* MeanFlow: 9-D endpoint head projected by SVD, Algorithm 1 restricted to SO(3) (translations
  held at zero) and the flow-map sampler.

Score: angle between a sample's z-axis and the nearest point of the seam (`within10deg`,
`mean_deg`), and how the samples spread along the seam against the data (`coverage`, `ks`).
"""

from __future__ import annotations

import csv
import math
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import torch
from torch import Tensor, nn

from grasp_bench.methods.api import project_to_so3, random_so3, so3_exp, so3_log
from grasp_bench.methods.graspmf.config import LossConfig
from grasp_bench.methods.graspmf.flow import sample_flow_map
from grasp_bench.methods.graspmf.loss import (
    anchor_residual,
    factor_l1,
    semigroup_residual,
    semigroup_weight,
)
from grasp_bench.methods.graspmf.time_sampling import (
    sample_anchor_times,
    sample_semigroup_times,
    tail_weight,
)

__all__ = [
    "STEP_BUDGETS",
    "seam_curve",
    "seam_rotations",
    "seam_distance_deg",
    "seam_coverage",
    "seam_ks",
    "SeamMLP",
    "SeamRow",
    "train_fm",
    "train_meanflow",
    "sample_fm",
    "sample_meanflow",
    "run_seam_experiment",
]

STEP_BUDGETS: tuple[int, ...] = (1, 2, 3, 5, 10, 50)
SEAM_B = 0.3  # b of the tennis-ball curve (a = 1 - b); larger b gives deeper lobes
WITHIN_DEG = 10.0


def seam_curve(u: Tensor, b: float = SEAM_B) -> tuple[Tensor, Tensor]:
    """Points and unit tangents of the seam.

    Args:
        u: (...,) curve parameter in [0, 2 pi).
    Returns:
        points (..., 3) on S^2 and unit tangents (..., 3).
    """
    a, k = 1.0 - b, 2.0 * math.sqrt((1.0 - b) * b)
    points = torch.stack(
        (a * u.cos() + b * (3 * u).cos(), a * u.sin() - b * (3 * u).sin(), k * (2 * u).sin()), -1
    )
    velocity = torch.stack(
        (
            -a * u.sin() - 3 * b * (3 * u).sin(),
            a * u.cos() - 3 * b * (3 * u).cos(),
            2 * k * (2 * u).cos(),
        ),
        -1,
    )
    return points, nn.functional.normalize(velocity, dim=-1)


def seam_rotations(u: Tensor) -> Tensor:
    """Target rotations: columns (y x z, tangent, point) so that R e3 = c(u), R e2 = c'(u)/|c'(u)|.

    Args:
        u: (...,).
    Returns:
        (..., 3, 3).
    """
    z, y = seam_curve(u)  # c . c' = 0 on the sphere, so y is already orthogonal to z
    return torch.stack((torch.linalg.cross(y, z, dim=-1), y, z), dim=-1)


def _nearest_on_seam(R: Tensor, resolution: int = 4096) -> tuple[Tensor, Tensor]:
    u = torch.linspace(0, 2 * math.pi, resolution + 1, dtype=R.dtype)[:-1]
    points, _ = seam_curve(u)
    cos, idx = (R[:, :, 2] @ points.T).max(dim=1)
    return torch.rad2deg(torch.arccos(cos.clamp(-1.0, 1.0))), u[idx]


def seam_distance_deg(R: Tensor) -> Tensor:
    """Angle in degrees between each z-axis R e3 and the nearest point of the seam.

    Args:
        R: (n, 3, 3).
    Returns:
        (n,).
    """
    return _nearest_on_seam(R)[0]


def seam_coverage(R: Tensor, bins: int = 100) -> float:
    """Share of `bins` equal-mass arcs of the seam (equal steps of u) that hold at least one
    sample within 10 degrees: a mode-collapse check that `within10deg` alone does not make."""
    dist, u = _nearest_on_seam(R)
    hit = torch.floor(u[dist <= WITHIN_DEG] / (2 * math.pi) * bins).long().clamp(0, bins - 1)
    return len(torch.unique(hit)) / bins


def seam_ks(R: Tensor) -> float:
    """Kolmogorov-Smirnov distance between the samples' positions along the seam (the parameter
    u of each z-axis's nearest seam point) and the target's, uniform in u: 0 when the samples
    spread along the seam as the data does, 0.5 when they all sit on one half of it, 1 at one
    point. A coverage measure beside `within10deg`, which a sampler collapsed onto part of the
    seam scores well on (scipy.stats.kstest against U(0, 2 pi))."""
    from scipy.stats import kstest

    _, u = _nearest_on_seam(R)
    return float(kstest(u.double().numpy(), "uniform", args=(0.0, 2 * math.pi)).statistic)


class SeamMLP(nn.Module):
    """MLP on the flattened rotation with the time arguments concatenated to every layer.

    Args:
        out_dim: 3 (FM velocity) or 9 (MeanFlow raw rotation).
        num_times: 1 (t) or 2 (s, t).
        width: hidden width (paper: 32).
        depth: hidden layers (paper: 6).
    """

    def __init__(self, out_dim: int, num_times: int, width: int = 32, depth: int = 6) -> None:
        super().__init__()
        dims = [9] + [width] * depth
        self.hidden = nn.ModuleList(nn.Linear(d + num_times, width) for d in dims[:-1])
        self.out = nn.Linear(width + num_times, out_dim)
        self.act = nn.SiLU()

    def forward(self, R: Tensor, times: Tensor) -> Tensor:
        """(n, 3, 3), (n, num_times) -> (n, out_dim)."""
        h = R.flatten(-2)
        for layer in self.hidden:
            h = self.act(layer(torch.cat((h, times), dim=-1)))
        return self.out(torch.cat((h, times), dim=-1))


def _data(n: int) -> Tensor:
    return seam_rotations(2 * math.pi * torch.rand(n))


def train_fm(steps: int, batch_size: int = 256, lr: float = 1e-3) -> SeamMLP:
    """Riemannian CFM with a body-velocity head (squared metric norm, t ~ U[0, 1])."""
    net = SeamMLP(out_dim=3, num_times=1)
    opt = torch.optim.Adam(net.parameters(), lr=lr)
    for _ in range(steps):
        R0, R1, t = random_so3(batch_size), _data(batch_size), torch.rand(batch_size)
        # Along the geodesic the trivialised target log(R_t^T R1) / (1 - t) is log(R0^T R1).
        target = so3_log(R0.transpose(-1, -2) @ R1)
        Rt = R0 @ so3_exp(t[:, None] * target)
        loss = (net(Rt, t[:, None]) - target).pow(2).sum(-1).mean()
        opt.zero_grad()
        loss.backward()
        opt.step()
    return net.eval()


def _meanflow_predictor(net: SeamMLP):
    def predict(R: Tensor, p: Tensor, s: Tensor, t: Tensor) -> tuple[Tensor, Tensor]:
        raw = net(R, torch.stack((s, t), dim=-1)).unflatten(-1, (3, 3))
        return project_to_so3(raw), torch.zeros_like(p)

    return predict


def train_meanflow(
    steps: int, batch_size: int = 256, lr: float = 1e-3, config: LossConfig = LossConfig()
) -> SeamMLP:
    """Algorithm 1 on SO(3): l1 anchor + semigroup loss with stop-gradient and lambda_semi ramp."""
    net = SeamMLP(out_dim=9, num_times=2)
    predict = _meanflow_predictor(net)
    opt = torch.optim.Adam(net.parameters(), lr=lr)
    zeros = torch.zeros(batch_size, 3)
    for step in range(steps):
        R1 = _data(batch_size)
        t_cfm = sample_anchor_times(
            (batch_size,), config.cfm_beta, config.cfm_uniform_prob, config.time_eps
        )
        R0 = random_so3(batch_size)
        res = anchor_residual(predict, R0, zeros, R1, zeros, t_cfm, config.min_horizon)
        cfm = factor_l1(res).mean()
        s, r, t = sample_semigroup_times((batch_size,), config.semi_beta, config.time_eps)
        res = semigroup_residual(predict, random_so3(batch_size), zeros, R1, zeros, s, r, t)
        semi = (tail_weight(r, config.min_horizon) * factor_l1(res)).mean()
        loss = config.lambda_cfm * cfm + semigroup_weight(step, steps, config) * semi
        opt.zero_grad()
        loss.backward()
        opt.step()
    return net.eval()


@torch.no_grad()
def sample_fm(net: SeamMLP, R0: Tensor, T: int) -> Tensor:
    """T Lie-Euler steps of the learned body velocity from R0 (n, 3, 3)."""
    R = R0
    for k in range(T):
        t = torch.full((len(R), 1), k / T)
        R = R @ so3_exp(net(R, t) / T)
    return R


@torch.no_grad()
def sample_meanflow(net: SeamMLP, R0: Tensor, T: int) -> Tensor:
    """T flow-map steps (uniform partition) from R0 (n, 3, 3)."""
    R, _ = sample_flow_map(_meanflow_predictor(net), R0, torch.zeros(len(R0), 3), T)
    return R


@dataclass(frozen=True)
class SeamRow:
    """One line of seam.csv.

    Attributes:
        within10deg: share of samples whose z-axis is within 10 degrees of the seam.
        mean_deg: their mean angle to the seam.
        coverage: share of 100 equal arcs of the seam holding a sample within 10 degrees
            (`seam_coverage`).
        ks: distance of the samples' spread along the seam from the target's (`seam_ks`).
    """

    model: str
    T: int
    within10deg: float
    mean_deg: float
    coverage: float
    ks: float


def _plot(samples: dict[tuple[str, int], Tensor], budgets: Sequence[int], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    curve, _ = seam_curve(torch.linspace(0, 2 * math.pi, 400))
    models = ("fm", "meanflow")
    fig = plt.figure(figsize=(2.6 * len(budgets), 5.6))
    for i, model in enumerate(models):
        for j, T in enumerate(budgets):
            R = samples[(model, T)][:400]
            z, y = R[:, :, 2].numpy(), R[:, :, 1].numpy()
            dist = seam_distance_deg(R).numpy()
            index = i * len(budgets) + j + 1
            ax = fig.add_subplot(len(models), len(budgets), index, projection="3d")
            ax.plot(*curve.T.numpy(), color="0.6", lw=0.8)
            ax.quiver(*z.T, *y.T, length=0.12, normalize=True, color="0.3", lw=0.4)
            ax.scatter(*z.T, c=dist, cmap="viridis_r", vmin=0, vmax=30, s=4, depthshade=False)
            ax.set_title(f"{'FM' if model == 'fm' else 'MeanFlow'}  T={T}", fontsize=9)
            ax.set_box_aspect((1, 1, 1))
            ax.set_axis_off()
    fig.suptitle("z-axes of samples (colour: degrees to the seam, yellow 0 to dark 30+); grey: seam", fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def run_seam_experiment(
    out_dir: Path | str,
    steps: int = 3000,
    seed: int = 0,
    num_samples: int = 2000,
    budgets: Sequence[int] = STEP_BUDGETS,
) -> list[SeamRow]:
    """Trains both models (`steps` Adam steps each), scores them at every budget, writes
    `seam.csv` (model,T,within10deg,mean_deg,coverage,ks) and `seam.png` into `out_dir`.

    Returns:
        The rows of seam.csv, FM first.
    """
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    torch.manual_seed(seed)
    nets = {"fm": train_fm(steps), "meanflow": train_meanflow(steps)}
    samplers = {"fm": sample_fm, "meanflow": sample_meanflow}
    R0 = random_so3(num_samples, generator=torch.Generator().manual_seed(seed + 1))
    rows, samples = [], {}
    for model, net in nets.items():  # the same prior draws for every model and budget
        for T in budgets:
            R = samplers[model](net, R0, T)
            dist = seam_distance_deg(R)
            samples[(model, T)] = R
            within = float((dist <= WITHIN_DEG).double().mean())
            rows.append(SeamRow(model, T, within, float(dist.mean()), seam_coverage(R), seam_ks(R)))
    with open(out_dir / "seam.csv", "w", newline="") as f:
        writer = csv.writer(f)
        writer.writerow(["model", "T", "within10deg", "mean_deg", "coverage", "ks"])
        writer.writerows((r.model, r.T, f"{r.within10deg:.4f}", f"{r.mean_deg:.3f}", f"{r.coverage:.2f}",
                          f"{r.ks:.4f}") for r in rows)  # fmt: skip
    _plot(samples, budgets, out_dir / "seam.png")
    return rows
