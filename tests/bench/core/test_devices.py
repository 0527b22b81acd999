"""`--device cpu|cuda|auto`: resolved once, refused clearly, and passed to every method."""

import numpy as np
import pytest
import torch

from grasp_bench.bench import cli
from grasp_bench.bench.core import registry
from grasp_bench.bench.core.devices import resolve_device
from grasp_bench.bench.core.errors import GraspBenchError
from grasp_bench.bench.core.interface import GraspSampler, ObjectObservation
from grasp_bench.methods.prior import PriorSampler


@pytest.fixture
def no_gpu(monkeypatch):
    monkeypatch.setattr(torch.cuda, "is_available", lambda: False)


def test_auto_falls_back_to_the_cpu(no_gpu):
    assert resolve_device("auto") == "cpu"
    assert resolve_device(" CPU ") == "cpu"


def test_auto_picks_a_gpu_when_torch_sees_one(monkeypatch):
    monkeypatch.setattr(torch.cuda, "is_available", lambda: True)
    monkeypatch.setattr(torch.cuda, "device_count", lambda: 2)
    assert resolve_device("auto") == "cuda"
    assert resolve_device("cuda:1") == "cuda:1"
    with pytest.raises(GraspBenchError, match="sees 2 CUDA device"):
        resolve_device("cuda:2")


@pytest.mark.parametrize("spec", ["cuda", "cuda:0"])
def test_cuda_without_a_gpu_is_refused(no_gpu, spec):
    with pytest.raises(GraspBenchError, match="sees no CUDA device; use --device cpu or auto"):
        resolve_device(spec)


@pytest.mark.parametrize("spec", ["gpu", "cuda:x", "", "mps"])
def test_unknown_devices_are_refused(spec):
    with pytest.raises(GraspBenchError, match="--device must be"):
        resolve_device(spec)


@pytest.mark.parametrize("name", registry.names())
def test_every_method_loads_and_samples_on_the_auto_device(name):
    """What `--device auto` resolves to here reaches each registered method's weights."""
    cls = registry.load_class(name)
    checkpoint = registry.find_checkpoint(cls)
    if cls.needs_checkpoint and checkpoint is None:
        pytest.skip(f"{name} has no checkpoint here")
    device = resolve_device("auto")
    sampler = cls.load(checkpoint, device=device)
    net = getattr(sampler, "net", None)
    if net is not None:
        assert str(sampler.device) == device
        assert {p.device.type for p in net.parameters()} == {torch.device(device).type}
    cloud = np.random.default_rng(0).normal(scale=0.03, size=(256, 3)).astype(np.float32)
    observation = ObjectObservation("blob", cloud, reference_grasps=np.tile(np.eye(4), (3, 1, 1)))
    with sampler.grad_mode():
        poses = sampler.sample(sampler.encode(observation), n=4, T=1, seed=0).poses
    assert poses.shape == (4, 4, 4)


class _Spy:
    """Replaces `PriorSampler.load` and records the device each command passes."""

    def __init__(self, monkeypatch):
        self.devices: list[str] = []
        original = PriorSampler.load.__func__

        def load(cls, checkpoint=None, device="cpu") -> GraspSampler:
            self.devices.append(device)
            return original(cls, checkpoint, device)

        monkeypatch.setattr(PriorSampler, "load", classmethod(load))


@pytest.mark.parametrize("command", [
    ["bench", "latency", "--methods", "prior", "--repeats", "1", "--grasps", "4"],
    ["sweep", "--methods", "prior", "--split", "id", "--objects", "1", "--grasps", "2", "--T", "1",
     "--workers", "1", "--no-progress", "--latency-repeats", "1"],
])  # fmt: skip
def test_commands_pass_the_resolved_device_to_the_method(tmp_path, monkeypatch, no_gpu, command):
    spy = _Spy(monkeypatch)
    out = ["--out", str(tmp_path / ("lat.csv" if command[0] == "bench" else "run"))]
    assert cli.main([*command, *out, "--device", "auto"]) == 0
    assert spy.devices and set(spy.devices) == {"cpu"}


def test_train_passes_the_resolved_device(monkeypatch, no_gpu):
    cls = registry.load_class("graspmf")
    seen = []
    monkeypatch.setattr(cls, "train", classmethod(lambda c, options: seen.append(options.device) or options.out))
    assert cli.main(["train", "graspmf", "--train-set", "embedded", "--device", "auto", "--out", "x.pt"]) == 0
    assert seen == ["cpu"]
    assert cli.main(["train", "graspmf", "--device", "cuda"]) == 2
