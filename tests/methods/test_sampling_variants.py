"""Sampling variants (`GraspSampler.weights_of`), parametrised over every registered one: each
reads its parent's checkpoint, changes only sampler settings, counts any extra evaluations in its
NFE, refuses another method's weights, and trains nothing (`grasp-bench train` says which method
to train instead)."""

import numpy as np
import pytest

from grasp_bench.bench import cli
from grasp_bench.bench.core import registry
from grasp_bench.bench.core.errors import GraspBenchError
from grasp_bench.bench.core.interface import ObjectObservation
from grasp_bench.methods.common.checkpoint import save_checkpoint

SAMPLING_VARIANTS = [n for n in registry.names() if registry.load_class(n).weights_of is not None]


def test_the_shipped_sampling_variants_are_registered():
    assert {"se3dif-fit", "vsigd-fit", "bridger-flat"} <= set(SAMPLING_VARIANTS)


@pytest.fixture(scope="module")
def observation() -> ObjectObservation:
    cloud = np.random.default_rng(0).normal(scale=0.05, size=(300, 3)).astype(np.float32)
    return ObjectObservation("blob", cloud)


@pytest.mark.parametrize("name", SAMPLING_VARIANTS)
def test_variant_samples_its_parents_weights_with_its_sampler_changes(name, observation, tmp_path):
    cls = registry.load_class(name)
    parent = registry.load_class(cls.weights_of)
    assert cls.variant_of == cls.weights_of and cls.checkpoint_file == parent.checkpoint_file
    small = parent.for_tests()
    path = save_checkpoint(tmp_path / parent.checkpoint_file, method=parent.name, config=small.config,
                           net=small.net, manifest_hash=None, step=3)  # fmt: skip
    variant, plain = cls.load(path), parent.load(path)
    assert variant.config == plain.config.with_changes(**cls.sampling_changes) != plain.config
    assert all(np.array_equal(a.detach(), b.detach())
               for a, b in zip(variant.net.state_dict().values(), plain.net.state_dict().values()))  # fmt: skip
    with variant.grad_mode():
        out = variant.sample(variant.encode(observation), n=4, T=2, seed=1)
    with plain.grad_mode():
        base = plain.sample(plain.encode(observation), n=4, T=2, seed=1)
    assert out.nfe == variant.expected_nfe(2) >= base.nfe == plain.expected_nfe(2)
    if cls.sampling_changes.get("fit_steps"):  # noise-free fitting steps: extra evaluations, counted
        assert out.nfe > base.nfe
    assert not np.allclose(out.poses, base.poses)  # the changed sampler moves the grasps


@pytest.mark.parametrize("name", SAMPLING_VARIANTS)
def test_variant_refuses_other_weights_and_trains_nothing(name, tmp_path, capsys):
    cls = registry.load_class(name)
    other = next(n for n in registry.names() if n not in (cls.weights_of, name)
                 and registry.load_class(n).is_trainable())  # fmt: skip
    small = registry.load_class(other).for_tests()
    path = save_checkpoint(tmp_path / "other.pt", method=other, config=small.config, net=small.net,
                           manifest_hash=None, step=0)  # fmt: skip
    with pytest.raises(GraspBenchError, match=f"holds a '{other}' model, not '{cls.weights_of}'"):
        cls.load(path)
    assert not cls.is_trainable()
    assert cli.main(["train", name, "--out", str(tmp_path / "x.pt")]) == 2
    assert f"train '{cls.weights_of}' instead" in capsys.readouterr().err
    assert not (tmp_path / "x.pt").exists()
