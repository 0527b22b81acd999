"""Every checkpoint the repository ships (`checkpoints/` and its `partial/` and `acronym/` folders)
loads strictly into the registered method it names, meets the sampler contract's pose checks
(`bench.testing.contract`) and samples grasps at the object, so a
stale or broken artifact fails here rather than in a user's sweep; and every registered method
that needs weights has its shipped default."""

from pathlib import Path

import numpy as np
import pytest

from grasp_bench.bench.core import registry
from grasp_bench.bench.testing.contract import check_rotation_validity, check_shapes_and_dtype
from grasp_bench.bench.data.manifest import load_manifest
from grasp_bench.bench.core.interface import ObjectObservation
from grasp_bench.bench.core.paths import checkpoint_dir
from grasp_bench.methods.common.checkpoint import read_checkpoint
from grasp_bench.sim.gripper import GRASP_CENTER_Z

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
    cls = registry.load_class(method)
    sampler = cls.load(path)  # strict: every weight fits the config's network
    check_shapes_and_dtype(cls, lambda: sampler)
    check_rotation_validity(cls, lambda: sampler)
    with sampler.grad_mode():
        poses = sampler.sample(sampler.encode(observation), n=8, T=1, seed=0).poses
    # The grasp centre (GRASP_CENTER_Z along the approach axis from the hand base) lies within half
    # a metre of an object a few centimetres across; an untrained prior draw is about 12.5 cm wide.
    centres = poses[:, :3, 3] + GRASP_CENTER_Z * poses[:, :3, 2]
    assert np.linalg.norm(centres, axis=1).max() < 0.5
