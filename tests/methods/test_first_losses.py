"""A cheaper training step is the same step: the first losses of every trainable method at a
fixed seed match the values the trainer gave before any speed-up (float tolerance: a fused or
reordered sum rounds differently in the last bits)."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
import torch

from grasp_bench.bench.core import registry
from grasp_bench.bench.core.threads import pinned_threads
from grasp_bench.bench.data.torch_dataset import GraspDataset, make_loader
from grasp_bench.methods.common.trainer import training_step

REFERENCE = json.loads((Path(__file__).resolve().parents[1] / "fixtures" / "training" / "first_losses.json").read_text())


def _trainable() -> list[str]:
    names = []
    for name in registry.names():
        cls = registry.load_class(name)
        if cls.weights_of is None and cls.is_trainable():
            names.append(name)
    return names


def test_every_trainable_method_has_reference_losses() -> None:
    assert sorted(REFERENCE["losses"]) == sorted(_trainable())


@pytest.mark.parametrize("name", sorted(REFERENCE["losses"]))
def test_the_first_losses_are_the_reference_ones(name: str) -> None:
    cls = registry.load_class(name)
    config, run = cls.train_config, cls.training_run()
    with pinned_threads(1):
        dataset = GraspDataset(None, "train", n_grasps=config.grasps_per_object, n_points=config.cloud_points,
                               n_sdf=config.sdf_points, rotate=True, seed=0)  # fmt: skip
        torch.manual_seed(0)
        net = run.build_network()
        optimizer = torch.optim.Adam(net.parameters(), lr=config.lr)
        loss_fn = run.build_loss()
        net.train()
        dataset.set_epoch(0)
        losses = []
        for step, batch in enumerate(make_loader(dataset, batch_size=config.objects_per_batch)):
            if step == REFERENCE["steps"]:
                break
            losses.append(training_step(net, optimizer, loss_fn, batch, step, config, method=name)[0])
    assert losses == pytest.approx(REFERENCE["losses"][name], rel=1e-4)
