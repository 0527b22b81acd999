"""`bench latency --breakdown`: phases of a sampling call, the network's multiply-adds and a
bare chain of its matmuls (`bench.runner.sampling_breakdown`)."""

import contextlib
import sys
import time

import numpy as np
import pandas as pd
import pytest
import torch
from torch import nn

from grasp_bench.bench.core import registry
from grasp_bench.bench.core.interface import GraspSampler
from grasp_bench.bench.runner import sampling_breakdown as sb
from grasp_bench.bench.runner.phase_clock import PhaseClock
from grasp_bench.bench.testing.contract import contract_observation


@pytest.mark.parametrize("method", ["graspmf", "se3dif", "egf", "bridger"])
def test_phases_are_non_negative_fit_in_the_call_and_leave_the_grasps_alone(method):
    sampler, observation = registry.load_class(method).for_tests(), contract_observation(n_points=256)
    net_forward, autograd_grad = type(sampler.net).forward, torch.autograd.grad
    lie = sys.modules["grasp_bench.bench.core.lie"].so3_exp
    with sampler.grad_mode():
        plain = sampler.sample(sampler.encode(observation), n=10, T=2, seed=0)
        clock = PhaseClock()
        with sb.instrumented(sampler, clock):
            start = time.perf_counter()
            timed = sampler.sample(sampler.encode(observation), n=10, T=2, seed=0)
            wall = time.perf_counter() - start
            totals = clock.reset()
    assert torch.equal(torch.from_numpy(plain.poses), torch.from_numpy(timed.poses)) and plain.nfe == timed.nfe
    assert set(totals) == {"encoder", "network", "lie"} and min(totals.values()) > 0
    assert sum(totals.values()) <= wall  # exclusive phases: nothing is counted twice
    # Everything wrapped is put back.
    assert "forward" not in vars(sampler.net) and "encode" not in vars(sampler)
    assert type(sampler.net).forward is net_forward and torch.autograd.grad is autograd_grad
    assert sys.modules["grasp_bench.bench.core.lie"].so3_exp is lie
    assert all(vars(m).get("so3_exp", lie) is lie for name, m in list(sys.modules.items())
               if name.startswith("grasp_bench.") and m is not None)  # fmt: skip

    times = sb.time_phases(sampler, observation, n=10, T=2, warmup=1, repeats=3)
    assert all(v >= 0 for v in times.phase_ms.values()) and set(times.phase_ms) == set(sb.PHASES)
    assert sum(times.phase_ms.values()) <= times.call_ms * (1 + 1e-9)  # means over the same calls: they add up
    assert 0 < times.step_ms <= times.call_ms


class _RecordingClock(PhaseClock):
    """A `PhaseClock` that also records each phase entered with the phases open around it."""

    def __init__(self) -> None:
        super().__init__()
        self.entered, self.open = [], []

    @contextlib.contextmanager
    def phase(self, name):
        self.entered.append((name, tuple(self.open)))
        self.open.append(name)
        try:
            with super().phase(name):
                yield
        finally:
            self.open.pop()


def test_the_flow_map_and_the_svd_head_count_as_lie_and_the_encoder_whole():
    sampler = registry.load_class("graspmf").for_tests()
    assert {"flow_map", "project_to_so3", "so3_log", "relative_log"} <= {n for _, n, _ in sb._lie_targets("x")}
    flow = sys.modules["grasp_bench.methods.graspmf.flow"]
    original, clock = flow.flow_map, _RecordingClock()
    with sampler.grad_mode(), sb.instrumented(sampler, clock):
        assert flow.flow_map is not original  # patched in its own module, where the sampling loop finds it
        sampler.sample(sampler.encode(contract_observation(n_points=256)), n=4, T=2, seed=0)
    assert flow.flow_map is original
    # encode (whole); the prior's quaternion map; per step the network, its SVD head (lie inside the
    # network); the one flow-map step between them; the last projection to SO(3) in float64.
    network = [("network", ()), ("lie", ("network",))]
    assert clock.entered == [("encoder", ()), ("lie", ()), *network, ("lie", ()), *network, ("lie", ())]


def test_the_mac_count_of_a_tiny_mlp_is_the_hand_count():
    mlp = nn.Sequential(nn.Linear(3, 4), nn.SiLU(), nn.Linear(4, 2))
    x = torch.randn(5, 3)
    hand = 5 * 3 * 4 + 5 * 4 * 2
    for mode in (torch.enable_grad, torch.no_grad, torch.inference_mode):  # inference mode hands linear over whole
        with mode():
            macs, matmuls = sb.count_arithmetic(lambda: mlp(x))
        assert macs == hand and [m.op for m in matmuls] == ["addmm", "addmm"]
        assert sum(m.macs for m in matmuls) == hand and matmuls[0].shapes == ((4,), (5, 3), (3, 4))
        assert matmuls[0].transposed == (False, False, True)  # x @ W^T reads W transposed
    sb.matmul_chain(matmuls)()  # the bare chain runs on random tensors of those shapes and layouts


class _EnergySampler(GraspSampler):
    """A gradient sampler on a tiny MLP energy: one forward and its backward to the pose per call."""

    name, native_T, nfe_per_step, needs_grad = "tiny-energy", 1, 1, True

    def __init__(self) -> None:
        super().__init__()
        torch.manual_seed(0)
        self.net = self.nfe.attach(nn.Sequential(nn.Linear(3, 4), nn.SiLU(), nn.Linear(4, 1)))

    @classmethod
    def load(cls, checkpoint=None, device="cpu"):
        return cls()

    def encode(self, observation):
        return None

    def _sample(self, encoding, n, T, seed):
        x = torch.zeros(n, 3)
        for _ in range(T):
            leaf = x.detach().requires_grad_(True)
            (g,) = torch.autograd.grad(self.net(leaf).sum(), leaf)
            x = x - 0.1 * g
        return np.tile(np.eye(4), (n, 1, 1))


def test_a_gradient_sampler_counts_forward_and_backward_to_the_pose():
    sampler = _EnergySampler()
    arithmetic = sb.network_arithmetic(sampler, sampler.encode(None), n=5)
    forward, backward = 5 * 3 * 4 + 5 * 4 * 1, 5 * 1 * 4 + 5 * 4 * 3  # no weight gradients: not asked for
    assert arithmetic.backward and arithmetic.macs == forward + backward
    clock = PhaseClock()
    with sampler.grad_mode(), sb.instrumented(sampler, clock):
        sampler.sample(None, n=5, T=3)
    assert "network" in clock.reset() and torch.autograd.grad is not None


def test_cli_breakdown_end_to_end(plugin_path, tmp_path, capsys, contract_box_as_dataset):
    from grasp_bench.bench.cli import main

    out = tmp_path / "lat.csv"
    # Without the option: the output as before, no breakdown file.
    assert main(["bench", "latency", "--methods", "towards-centroid", "--T", "1", "--repeats", "1",
                 "--out", str(out)]) == 0
    assert "breakdown" not in capsys.readouterr().out and not sb.breakdown_path(out).exists()
    assert main(["bench", "latency", "--methods", "graspmf", "--T", "1", "--repeats", "2", "--breakdown",
                 "--out", str(out)]) == 0
    printed = capsys.readouterr().out
    assert "breakdown of one call" in printed and "graspmf T=5: step " in printed and "x_bare at each" in printed
    parts = pd.read_csv(sb.breakdown_path(out))
    assert sb.breakdown_path(out).name == "lat.breakdown.csv" and list(parts.columns) == sb.BREAKDOWN_COLUMNS
    assert list(zip(parts.method, parts["T"])) == [("graspmf", 1), ("graspmf", 5)]
    phases = parts[[f"{p}_ms" for p in sb.PHASES]]
    assert (phases >= 0).all().all() and (phases.sum(axis=1) <= parts.call_ms * (1 + 1e-9)).all()
    assert (parts.network_ms > 0).all() and (parts.x_bare > 0).all() and not parts.backward.any()
    assert parts.mmacs_per_step.nunique() == 1 and parts.mmacs_per_step[0] > 1  # one evaluation per step
    assert list(pd.read_csv(out).method) == ["graspmf", "graspmf"]  # the latency CSV as before
    assert main(["bench", "latency", "--breakdown", "--numerics-cost"]) == 2
