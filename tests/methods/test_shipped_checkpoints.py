"""Every checkpoint the repository ships (`checkpoints/` and its `acronym/` and `large/` folders)
loads strictly into the registered method it names and samples valid grasps at the object, so a
stale or broken artifact fails here rather than in a user's sweep; and every registered method
that needs weights has its shipped default."""

from pathlib import Path

import numpy as np
import pytest

from grasp_bench.bench import registry
from grasp_bench.bench.data.manifest import load_manifest
from grasp_bench.bench.interface import ObjectObservation
from grasp_bench.bench.paths import checkpoint_dir
from grasp_bench.methods.common.checkpoint import read_checkpoint

SHIPPED_ROOT = checkpoint_dir()
# Training states (`*.state.pt`, resumable runs) are not shipped; only finished checkpoints are.
SHIPPED = sorted(p for p in SHIPPED_ROOT.rglob("*.pt") if not p.name.endswith(".state.pt"))


def test_every_method_that_needs_weights_has_its_shipped_checkpoint():
    missing = [name for name in registry.names()
               if (cls := registry.load_class(name)).needs_checkpoint and registry.find_checkpoint(cls) is None]
    assert not missing, f"no shipped checkpoint in {SHIPPED_ROOT} for {missing}"


@pytest.fixture(scope="module")
def observation() -> ObjectObservation:
    """The first embedded `id` object's stored cloud, in metres about its centroid."""
    grasps = load_manifest().open("id")[0]
    cloud = np.asarray(grasps.extras["cloud/points"], dtype=np.float64)
    return ObjectObservation(grasps.object_id, (cloud - cloud.mean(0)).astype(np.float32))


@pytest.mark.parametrize("path", SHIPPED, ids=lambda p: str(p.relative_to(SHIPPED_ROOT)))
def test_shipped_checkpoint_loads_and_samples_grasps_at_the_object(path: Path, observation: ObjectObservation):
    method = read_checkpoint(path).method
    assert method in registry.names(), f"{path} names {method!r}, which is not a registered method"
    sampler = registry.load_class(method).load(path)  # strict: every weight fits the config's network
    with sampler.grad_mode():
        poses = sampler.sample(sampler.encode(observation), n=8, T=1, seed=0).poses
    assert poses.shape == (8, 4, 4) and np.isfinite(poses).all()
    R = poses[:, :3, :3]
    np.testing.assert_allclose(R @ R.transpose(0, 2, 1), np.broadcast_to(np.eye(3), R.shape), atol=1e-4)
    np.testing.assert_allclose(np.linalg.det(R), 1.0, atol=1e-4)
    np.testing.assert_array_equal(poses[:, 3], np.broadcast_to([0.0, 0.0, 0.0, 1.0], (8, 4)))
    # The grasp centre (10 cm along the approach axis from the hand base) lies within half a metre
    # of an object a few centimetres across; an untrained prior draw is about 12.5 cm wide.
    centres = poses[:, :3, 3] + 0.1 * poses[:, :3, 2]
    assert np.linalg.norm(centres, axis=1).max() < 0.5
