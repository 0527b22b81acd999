"""The shared method layer: config I/O, the checkpoint format and its safe loader, the trainer
(non-finite loss, validation, budget, threads), a throwaway learned method built on it, and the
training contract over every trainable registered method."""

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pytest
import torch

from grasp_bench.bench import cli
from grasp_bench.bench.core import registry
from grasp_bench.bench.testing.contract import CONTRACT_CHECKS, run_contract
from grasp_bench.bench.core.errors import GraspBenchError, TorchFileError
from grasp_bench.bench.core.interface import TrainOptions
from grasp_bench.methods.common.checkpoint import load_torch_file, read_checkpoint, save_checkpoint
from grasp_bench.methods.common.config_io import SerialisableConfig
from grasp_bench.methods.common.torch_sampler import TorchSampler
from grasp_bench.methods.common.validation import nearest_positive_errors
from grasp_bench.methods.common.trainer import (
    NonFiniteLossError,
    TrainConfig,
    state_path,
    validation_path,
)
from grasp_bench.methods.template.config import TemplateConfig
from grasp_bench.methods.template.loss import TemplateLoss
from grasp_bench.methods.template.model import TemplateNet
from grasp_bench.methods.template.sampler import TemplateSampler


# -- a throwaway learned method, written only against the shared layer --------------------------
# The throwaway method of these tests is the method template (`methods/template/`) under a name
# of its own: what a new method's author starts from.
TinyConfig, TinyNet, TinyFlowLoss = TemplateConfig, TemplateNet, TemplateLoss


class TinyFlow(TemplateSampler):
    name = "tiny-flow"
    description = "test method: flow matching with Lie-Euler steps"
    checkpoint_file = "tiny-flow.pt"


def _options(out: Path, data: Path, **kw) -> TrainOptions:
    base = dict(out=out, data=data, steps=2, objects_per_batch=1, grasps_per_object=8, progress=False)
    return TrainOptions(**{**base, **kw})


def test_a_throwaway_method_trains_loads_and_passes_the_contract(train_data, tmp_path):
    ckpt = TinyFlow.train(_options(tmp_path / "tiny-flow.pt", train_data))
    meta = read_checkpoint(ckpt)
    assert (meta.method, meta.step, TinyConfig.from_dict(meta.config)) == ("tiny-flow", 2, TinyConfig())
    run_contract(TinyFlow)  # the seeded untrained instance
    run_contract(TinyFlow, make=lambda: TinyFlow.load(ckpt))  # the trained checkpoint
    with pytest.raises(GraspBenchError, match="holds a 'tiny-flow' model"):
        registry.load_class("graspmf").load(ckpt)


# -- the training contract over every trainable registered method and the method template ------
TRAINABLE = [n for n in registry.names() if registry.load_class(n).is_trainable()] + ["template"]


def _class(method: str):
    """The sampler class of a trainable registered method, or the (unregistered) template."""
    return TemplateSampler if method == "template" else registry.load_class(method)


@pytest.fixture(scope="module")
def trained(train_data, tmp_path_factory):
    """`trained(method)`: its checkpoint after a two-step `train` on the tiny dataset (once)."""
    cache: dict[str, Path] = {}

    def get(method: str) -> Path:
        if method not in cache:
            out = tmp_path_factory.mktemp("trained") / f"{method}.pt"
            cache[method] = _class(method).train(_options(out, train_data))
        return cache[method]

    return get


@pytest.mark.parametrize("check", CONTRACT_CHECKS, ids=lambda c: c.__name__)
@pytest.mark.parametrize("method", TRAINABLE)
def test_trained_checkpoint_meets_the_contract(method, check, trained):
    cls, ckpt = _class(method), trained(method)
    check(cls, lambda: cls.load(ckpt))


@pytest.mark.parametrize("method", TRAINABLE)
def test_trained_checkpoint_round_trips(method, trained, tmp_path):
    cls, ckpt = _class(method), trained(method)
    assert ckpt.is_file()
    if issubclass(cls, TorchSampler):  # re-saving the loaded network changes nothing
        loaded = cls.load(ckpt)
        again = save_checkpoint(tmp_path / "again.pt", method=method, config=loaded.config, net=loaded.net,
                                manifest_hash=None, step=0)  # fmt: skip
        a, b = read_checkpoint(ckpt).weights, read_checkpoint(again).weights
        assert a.keys() == b.keys() and all(torch.equal(a[k], b[k]) for k in a)
        assert loaded.config == type(cls.default_config).from_dict(read_checkpoint(ckpt).config)


def test_the_training_contract_covers_graspmf_its_ablations_and_the_template():
    assert {"graspmf", "graspmf-gs", "graspmf-nosdf", "graspmf-nosched", "template"} <= set(TRAINABLE)
    assert "oracle" not in TRAINABLE and "prior" not in TRAINABLE


# -- the trainer ---------------------------------------------------------------------------------
class _NaNAtStep2(TinyFlowLoss):
    def __call__(self, net, batch, step, total_steps):
        loss = super().__call__(net, batch, step, total_steps)
        return loss * float("nan") if step == 2 else loss


class _Exploding(TinyFlow):
    name = "exploding"

    @classmethod
    def build_loss(cls, config):
        return _NaNAtStep2(config)


class _SVDFailsAtStep2(TinyFlowLoss):
    def __call__(self, net, batch, step, total_steps):
        if step == 2:  # what an SVD of non-finite network outputs raises
            raise torch.linalg.LinAlgError("linalg.svd: The algorithm failed to converge")
        return super().__call__(net, batch, step, total_steps)


class _SVDFailing(TinyFlow):
    name = "svd-failing"

    @classmethod
    def build_loss(cls, config):
        return _SVDFailsAtStep2(config)


@pytest.mark.parametrize("method", [_Exploding, _SVDFailing])
def test_a_non_finite_loss_stops_training_and_keeps_the_last_good_state(method, train_data, tmp_path):
    out = tmp_path / "exploding.pt"
    with pytest.raises(NonFiniteLossError, match=r"step 3 .*last good state \(step 2\)"):
        method.train(_options(out, train_data, steps=5))
    state = load_torch_file(state_path(out), "training state")
    assert state["step"] == 2 and not out.exists()
    assert all(torch.isfinite(v).all() for v in state["weights"].values())


def test_validation_rows_budget_and_thread_pinning(train_data, tmp_path, monkeypatch):
    seen = []

    def training_run(cls, config=None, data=None):
        run = TorchSampler.training_run.__func__(cls, config, data)
        return type(run)(**{**run.__dict__, "validate": lambda net: seen.append(net.training) or {"metric": 1.5}})

    monkeypatch.setattr(TinyFlow, "training_run", classmethod(training_run))
    before = torch.get_num_threads()
    out = tmp_path / "tiny-flow.pt"
    TinyFlow.train(_options(out, train_data, steps=4, validate_every=2, threads=1))
    assert torch.get_num_threads() == before
    rows = validation_path(out).read_text().splitlines()
    assert rows[0] == "step,train_seconds,metric" and [r.split(",")[0] for r in rows[1:]] == ["0", "2", "4"]
    assert seen == [False, False, False]  # validation runs in eval mode (step 0 included)
    budget = TinyFlow.train(_options(tmp_path / "b.pt", train_data, steps=1000, budget_minutes=1e-9))
    assert read_checkpoint(budget).step == 1


def test_validation_never_changes_the_weights(train_data, tmp_path, monkeypatch):
    plain = read_checkpoint(TinyFlow.train(_options(tmp_path / "a.pt", train_data, steps=3))).weights

    def training_run(cls, config=None, data=None):
        run = TorchSampler.training_run.__func__(cls, config, data)
        validate = run.validate  # the shared curve, plus a draw from the global generator
        return type(run)(**{**run.__dict__, "validate": lambda net: {**validate(net), "draw": float(torch.rand(()))}})

    monkeypatch.setattr(TinyFlow, "training_run", classmethod(training_run))
    out = tmp_path / "b.pt"
    validated = TinyFlow.train(_options(out, train_data, steps=3, validate_every=1))
    assert all(torch.equal(plain[k], read_checkpoint(validated).weights[k]) for k in plain)
    rows = validation_path(out).read_text().splitlines()
    assert rows[0].split(",")[:5] == ["step", "train_seconds", "T1_rot_deg", "T1_centre_cm", "T1_within"]
    assert len(rows) == 5 and "T3_within" in rows[0]  # steps 0 (untrained), 1, 2, 3


def test_nearest_positive_errors():
    pose = np.eye(4)
    flipped = pose.copy()
    flipped[:3, :3] = np.diag([-1.0, -1.0, 1.0])
    shifted = pose.copy()
    shifted[:3, 3] = (0.0, 0.03, 0.0)
    errors = nearest_positive_errors(np.stack([flipped, shifted]), pose[None])
    assert errors["rot_deg"] == pytest.approx(0.0, abs=1e-6)  # the flip is the same grasp
    assert errors["centre_cm"] == pytest.approx(1.5) and errors["within"] == 0.5


def test_train_config_overrides_and_identity():
    config = TrainConfig().with_options(TrainOptions(out=Path("x"), lr=3e-4, threads=2, budget_minutes=5))
    assert (config.lr, config.threads, config.budget_minutes, config.steps) == (3e-4, 2, 5, TrainConfig().steps)
    assert "budget_minutes" not in config.identity() and config.identity()["lr"] == 3e-4
    assert "observation" not in config.identity()  # full-cloud runs keep their old identity
    partial = config.with_options(TrainOptions(out=Path("x"), observation="partial"))
    assert partial.observation == "partial" and partial.identity()["observation"] == "partial"
    with pytest.raises(GraspBenchError, match="observation must be one of full, partial"):
        TrainConfig(observation="sideways")
    with pytest.raises(GraspBenchError, match="steps"):
        TrainConfig(steps=0)
    for bad in (dict(lr_schedule="step"), dict(warmup_fraction=1.0), dict(grad_clip=0.0)):
        with pytest.raises(GraspBenchError):
            TrainConfig(**bad)


def test_learning_rate_schedule():
    cosine = TrainConfig(steps=100, lr=1e-3, warmup_fraction=0.1, lr_schedule="cosine")
    assert cosine.lr_at(0) == pytest.approx(1e-4) and cosine.lr_at(9) == pytest.approx(1e-3)
    assert cosine.lr_at(55) == pytest.approx(5e-4) and cosine.lr_at(100) == pytest.approx(0.0, abs=1e-12)
    assert TrainConfig(steps=100, lr=1e-3, warmup_fraction=0, lr_schedule="constant").lr_at(77) == 1e-3


# -- config I/O ------------------------------------------------------------------------------------
@dataclass(frozen=True)
class _Inner(SerialisableConfig):
    pair: tuple[float, float] = (1.0, 2.0)


@dataclass(frozen=True)
class _Outer(SerialisableConfig):
    inner: _Inner = field(default_factory=_Inner)
    dims: tuple[int, ...] = (3,)
    maybe: _Inner | None = None
    name: str = "x"


def test_config_round_trip_restores_tuples_and_nested_dataclasses():
    config = _Outer(_Inner((3.0, 4.0)), (5, 6), _Inner(), "y")
    data = config.to_dict()
    listed = {**data, "dims": list(data["dims"]), "inner": {"pair": [3.0, 4.0]}}
    assert _Outer.from_dict(listed) == config
    assert _Outer.from_dict({"name": "z"}) == _Outer(name="z")  # absent fields keep defaults
    with pytest.raises(ValueError, match="no field"):
        _Outer.from_dict({**data, "extra": 1})


# -- the torch-file loader ------------------------------------------------------------------------
class _Payload:
    """Unpickling this runs `Path.touch(marker)`: what a hostile state file would do."""

    def __init__(self, marker: Path) -> None:
        self.marker = marker

    def __reduce__(self):
        return (Path.touch, (self.marker,))


def _saved(tmp_path: Path) -> Path:
    net = TinyNet(TinyConfig())
    return save_checkpoint(tmp_path / "ok.pt", method="tiny-flow", config=TinyConfig(), net=net,
                           manifest_hash=None, step=1)  # fmt: skip


def test_checkpoint_bytes_depend_on_content_only(tmp_path):
    torch.manual_seed(0)
    a = _saved(tmp_path).read_bytes()
    torch.manual_seed(0)
    (tmp_path / "other").mkdir()
    b = _saved(tmp_path / "other").read_bytes()
    assert a == b


@pytest.mark.parametrize("kind", ["corrupt", "truncated", "empty", "text", "foreign", "old-format"])
def test_bad_checkpoints_give_one_line_errors(kind, tmp_path):
    path = tmp_path / "bad.pt"
    good = _saved(tmp_path).read_bytes()
    if kind == "corrupt":
        path.write_bytes(bytes(range(256)) * 8)
    elif kind == "truncated":
        path.write_bytes(good[: len(good) // 2])
    elif kind == "empty":
        path.write_bytes(b"")
    elif kind == "text":
        path.write_text("not a checkpoint\n")
    elif kind == "foreign":
        torch.save([torch.zeros(2)], path)
    else:
        torch.save({"weights": {}, "config": {}, "manifest_hash": None, "step": 3}, path)
    with pytest.raises(TorchFileError) as info:
        TinyFlow.load(path)
    message = str(info.value)
    assert "\n" not in message and str(path) in message and "weights_only" not in message


def test_a_pickle_payload_is_refused_and_never_runs(train_data, tmp_path, capsys):
    marker = tmp_path / "payload-ran"
    payload = {"identity": _Payload(marker)}
    probe = tmp_path / "probe.pt"
    torch.save(payload, probe)
    torch.load(probe, weights_only=False)  # the test is not vacuous: unpickling runs it
    assert marker.exists()
    marker.unlink()

    out = tmp_path / "tiny-flow.pt"
    torch.save(payload, state_path(out))
    with pytest.raises(TorchFileError, match="refused without running it"):
        TinyFlow.train(_options(out, train_data))
    torch.save({"format": "grasp-bench-checkpoint/1", "weights": _Payload(marker)}, out)
    with pytest.raises(TorchFileError, match="refused"):
        TinyFlow.load(out)
    assert not marker.exists()

    # The CLI prints it as one line (GraspMF's state file, through `grasp-bench train`).
    ckpt = tmp_path / "graspmf.pt"
    torch.save(payload, state_path(ckpt))
    assert cli.main(["train", "graspmf", "--data", str(train_data), "--out", str(ckpt), "--steps", "1",
                     "--no-progress"]) == 2  # fmt: skip
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "refused without running it" in err and not marker.exists()


def test_single_view_training_needs_no_stored_views(train_data, tmp_path):
    """`observation="partial"` reaches the dataset, which cuts a fresh single view from the mesh for
    every item: a copy without stored views trains on single views all the same."""
    import shutil

    import h5py

    data = tmp_path / "no_views"
    shutil.copytree(train_data, data)
    for h5 in (data / "grasps").glob("*.h5"):
        with h5py.File(h5, "a") as f:
            del f["views"]
    out = TinyFlow.train(_options(tmp_path / "p.pt", data, observation="partial"))
    state = load_torch_file(state_path(out))
    assert state["identity"]["train"]["observation"] == "partial"  # a full-cloud state never resumes it


def test_a_state_saved_under_the_old_single_view_flag_keeps_its_identity():
    from grasp_bench.methods.common.train_state import current_identity

    old = {"method": "m", "train": {"steps": 3, "partial_views": True}}
    assert current_identity(old) == {"method": "m", "train": {"steps": 3, "observation": "partial"}}
    assert current_identity({"train": {"steps": 3, "partial_views": False}}) == {"train": {"steps": 3}}
    today = {"train": {"steps": 3}}
    assert current_identity(today) is today


def test_train_observation_partial_writes_beside_not_over_the_shipped_checkpoints(train_data, tmp_path,
                                                                                  monkeypatch, capsys):
    from grasp_bench.bench.core import paths

    monkeypatch.setattr(paths, "checkpoint_dir", lambda: tmp_path / "checkpoints")
    monkeypatch.chdir(tmp_path)
    assert cli.main(["train", "graspmf", "--data", str(train_data), "--observation", "partial",
                     "--steps", "1", "--grasps-per-object", "4", "--no-progress"]) == 0
    assert (tmp_path / "runs" / "train" / "partial" / "graspmf.pt").is_file()
    assert not (tmp_path / "checkpoints").exists() and not (tmp_path / "runs" / "train" / "graspmf.pt").exists()
    capsys.readouterr()
    with pytest.raises(SystemExit) as stop:  # argparse's choices
        cli.main(["train", "graspmf", "--observation", "sideways", "--no-progress"])
    assert stop.value.code == 2 and "argument --observation: invalid choice: 'sideways'" in capsys.readouterr().err
