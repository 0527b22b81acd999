"""One-object overfit through the shared trainer, for every base learned method (ablations,
which subclass a method, share its path): a run of well under a minute at the shipped sizes and
learning rate brings the share of samples within 20 degrees and 2 cm of a positive, shown in
random orientations, far above the prior's."""

import json
import shutil

import pytest

from grasp_bench.bench import registry
from grasp_bench.bench.data.manifest import load_manifest
from grasp_bench.bench.interface import ObjectObservation, TrainOptions
from grasp_bench.bench.orientation import grasps_to_object_frame, object_rotation, rotate_observation
from grasp_bench.methods.common.torch_sampler import TorchSampler
from grasp_bench.methods.common.trainer import validation_path
from grasp_bench.methods.common.validation import nearest_positive_errors
from grasp_bench.methods.prior import PriorSampler

OBJECT = "Mug_00_1.0"
STEPS = 300


def _base_methods() -> list[str]:
    out = []
    for name in registry.names():
        cls = registry.load_class(name)
        if issubclass(cls, TorchSampler) and cls.__mro__[1] is TorchSampler:
            out.append(name)
    return out


@pytest.fixture(scope="module")
def one_object(tmp_path_factory):
    """A dataset whose train and validation (`real`) splits are the same embedded object."""
    embedded = load_manifest()
    _, h5 = embedded.find(OBJECT)
    root = tmp_path_factory.mktemp("one_object")
    shutil.copy(h5, root / h5.name)
    manifest = {"format": "grasp-bench/manifest-v1", "name": "one-object", "mesh_root": str(embedded.mesh_root),
                "splits": {"train": [h5.name], "real": [h5.name]}}
    (root / "manifest.json").write_text(json.dumps(manifest))
    return root


def _prior_within(data) -> float:
    g = load_manifest(data).open("real")[0]
    R = object_rotation(g.object_id, 0)
    prior = PriorSampler.load()
    enc = prior.encode(rotate_observation(ObjectObservation(g.object_id, g.extras["cloud/points"]), R))
    poses = grasps_to_object_frame(prior.sample(enc, n=200, T=1, seed=0).poses, R)
    return nearest_positive_errors(poses, g.positives)["within"]


@pytest.mark.parametrize("method", _base_methods())
def test_one_object_overfit_beats_the_prior(method, one_object, tmp_path):
    cls = registry.load_class(method)
    out = tmp_path / f"{method}.pt"
    options = TrainOptions(out=out, data=one_object, steps=STEPS, objects_per_batch=1, validate_every=STEPS,
                           progress=False)
    cls.train(options)
    rows = validation_path(out).read_text().splitlines()
    header, first, last = (r.split(",") for r in (rows[0], rows[1], rows[-1]))
    col = header.index(f"T{cls.native_T}_within")
    prior = _prior_within(one_object)
    assert float(first[col]) <= 0.1 and prior <= 0.05
    assert float(last[col]) >= max(0.3, prior + 0.25), rows
