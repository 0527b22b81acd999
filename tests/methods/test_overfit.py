"""One-object overfit through the shared trainer, for every base learned method (ablations,
which subclass a method, share its path): a run of about a minute at the shipped sizes and
learning rate brings the samples' nearest-positive rotation and centre errors, shown in random
orientations, well below the prior's, and for the methods listed in `MIN_WITHIN` the share of
samples within 20 degrees and 2 cm of a positive far above the prior's."""

import pytest

from grasp_bench.bench.core import registry
from grasp_bench.bench.data.manifest import load_manifest, subset_manifest, write_manifest
from grasp_bench.bench.core.interface import ObjectObservation, TrainOptions
from grasp_bench.bench.runner.orientation import grasps_to_object_frame, object_rotation, rotate_observation
from grasp_bench.methods.common.torch_sampler import TorchSampler
from grasp_bench.methods.common.trainer import validation_path
from grasp_bench.methods.common.validation import nearest_positive_errors
from grasp_bench.methods.prior import PriorSampler

OBJECT = "Mug_00_1.0"
STEPS = 300
# Share within 20 deg / 2 cm that a method reaches in STEPS one-object steps. A flow map gets
# there fast; the score-based methods fit more slowly (SE3Dif: 0.04-0.06 at 300 steps, 0.43 at
# 1500), so they are held to the error criterion alone.
MIN_WITHIN = {"graspmf": 0.3}


def _base_methods() -> list[str]:
    out = []
    for name in registry.names():
        cls = registry.load_class(name)
        if issubclass(cls, TorchSampler) and "build_network" in vars(cls):  # not an ablation
            out.append(name)
    return out


@pytest.fixture(scope="module")
def one_object(tmp_path_factory):
    """A dataset whose train and validation (`real`) splits are the same embedded object."""
    root = tmp_path_factory.mktemp("one_object")
    write_manifest(root, subset_manifest(load_manifest(), [OBJECT], ["train", "real"]))
    return root


def _prior_errors(data) -> dict[str, float]:
    g = load_manifest(data).open("real")[0]
    R = object_rotation(g.object_id, 0)
    prior = PriorSampler.load()
    enc = prior.encode(rotate_observation(ObjectObservation(g.object_id, g.extras["cloud/points"]), R))
    poses = grasps_to_object_frame(prior.sample(enc, n=200, T=1, seed=0).poses, R)
    return nearest_positive_errors(poses, g.positives)


@pytest.mark.parametrize("method", _base_methods())
def test_one_object_overfit_beats_the_prior(method, one_object, tmp_path):
    cls = registry.load_class(method)
    out = tmp_path / f"{method}.pt"
    options = TrainOptions(out=out, data=one_object, steps=STEPS, objects_per_batch=1, validate_every=STEPS,
                           progress=False)
    cls.train(options)
    rows = validation_path(out).read_text().splitlines()
    header, first, last = (r.split(",") for r in (rows[0], rows[1], rows[-1]))
    first, last = ({k: float(v) for k, v in zip(header, row)} for row in (first, last))
    native = f"T{cls.native_T}"
    prior = _prior_errors(one_object)
    assert first[f"{native}_within"] <= 0.1 and prior["within"] <= 0.05
    assert last[f"{native}_rot_deg"] <= 0.8 * prior["rot_deg"], (rows, prior)
    assert last[f"{native}_centre_cm"] <= 0.4 * prior["centre_cm"], (rows, prior)
    if method in MIN_WITHIN:
        assert last[f"{native}_within"] >= max(MIN_WITHIN[method], prior["within"] + 0.25), rows
