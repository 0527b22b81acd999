"""The sweep's evaluation protocol: each (object, seed) shown to every method in one seeded random
orientation, the grasps mapped back before simulation; the full cloud or single views of it
(`--observation`); and latency timed apart from simulation."""

import json
import multiprocessing
import re
import shutil
import textwrap

import h5py

import numpy as np
import pytest

from grasp_bench.bench import cli
from grasp_bench.bench.runner import metrics, sweep
from grasp_bench.bench.data import load_manifest, read_grasp_file
from grasp_bench.bench.runner.machine_load import LoadMonitor
from grasp_bench.bench.runner.objects import load_bench_object
from grasp_bench.bench.core.observation import surface_observation
from grasp_bench.bench.runner.orientation import grasps_to_object_frame, object_rotation
from grasp_bench.bench.runner.store import ResultsStore
from grasp_bench.bench.runner.plan import SweepConfig
from grasp_bench.bench.runner.sweep import run_sweep
from grasp_bench.reports.report import write_report

RECORDER = '''
"""Throwaway methods that record the cloud they were shown and return one fixed grasp."""
import numpy as np
from grasp_bench.methods.prior import PriorSampler

SEEN = []  # (method, T, seed, object id, cloud) per sampled batch
POSE = np.eye(4)
POSE[:3, 3] = (0.01, 0.02, 0.13)  # in the frame the method is shown


class Recorder(PriorSampler):  # no checkpoint, no network; unlike the prior, it runs at every T
    name = "recorder-a"
    description = "test: records its view"
    is_reference = False
    ignores_budget = False

    def encode(self, observation):
        return observation.object_id, observation.cloud.copy()

    def _sample(self, encoding, n, T, seed):
        SEEN.append((self.name, T, seed, *encoding))
        return np.tile(POSE, (n, 1, 1))


class RecorderB(Recorder):
    name = "recorder-b"
    native_T = 2
'''


@pytest.fixture
def recorders(tmp_path, monkeypatch):
    root = tmp_path / "recorders"
    info = root / "gb_recorders-0.1.dist-info"
    info.mkdir(parents=True)
    (root / "gb_recorders.py").write_text(RECORDER)
    (info / "METADATA").write_text("Metadata-Version: 2.1\nName: gb-recorders\nVersion: 0.1\n")
    (info / "entry_points.txt").write_text(textwrap.dedent("""\
        [grasp_bench.methods]
        recorder-a = gb_recorders:Recorder
        recorder-b = gb_recorders:RecorderB
        """))
    monkeypatch.syspath_prepend(str(root))
    import gb_recorders

    gb_recorders.SEEN.clear()
    yield gb_recorders
    monkeypatch.delitem(__import__("sys").modules, "gb_recorders")


def _config(data, out, **kw):
    base = dict(out=out, budgets=(1,), splits=("ood",), grasps=4, workers=1, data=data,
                latency_warmup=0, latency_repeats=1, seeds=(0, 1))
    return SweepConfig(**{**base, **kw})


def _bench_object(data, object_id):
    manifest = load_manifest(data)
    path = next(p for s in manifest.split_names() for p in manifest.files(s) if p.stem == object_id)
    return load_bench_object(read_grasp_file(path, manifest.mesh_root), "ood")


def _canonical_cloud(data, object_id):
    """The object's stored cloud (what single views are cut from here)."""
    return _bench_object(data, object_id).observation.cloud


def _presented_cloud(data, object_id, seed):
    """The surface sample a full-cloud job of (object, seed) shows, in the object frame."""
    obj = _bench_object(data, object_id)
    return surface_observation(obj.observation, obj.sim_object.trimesh(), seed).cloud


def test_every_method_sees_the_same_seeded_rotation_and_its_grasps_are_mapped_back(tiny_data, tmp_path,
                                                                                     recorders):
    out = tmp_path / "run"
    result = run_sweep(_config(tiny_data, out, methods=("recorder-a", "recorder-b"), budgets=(1, 2)),
                       progress=False)
    assert result.failed == [] and result.done == 2 * 2 * 2  # 2 methods x T in {1, 2} x 2 seeds
    box = "Box_test_1.0"
    clouds = {seed: _presented_cloud(tiny_data, box, seed).astype(np.float64) for seed in (0, 1)}
    assert not np.allclose(clouds[0], clouds[1])  # a fresh surface sample per seed
    views: dict[int, list[np.ndarray]] = {0: [], 1: []}
    for method, T, seed, object_id, seen in recorders.SEEN:
        assert object_id == box
        views[seed].append(seen)
    for seed, seen in views.items():
        R = object_rotation(box, seed)
        assert len(seen) >= 4  # both methods, both budgets (and latency calls, seed 0)
        for view in seen:  # every method at every T saw exactly this view
            assert np.array_equal(view, seen[0])
        np.testing.assert_allclose(seen[0], clouds[seed] @ R.T, atol=1e-6)
    assert not np.allclose(views[0][0], views[1][0], atol=1e-3)  # another seed, another rotation
    with ResultsStore(out / "results.sqlite") as store:
        trials, planned, runs = store.frame("trials"), store.frame("planned"), store.frame("runs")
    for row in trials.itertuples():
        expected = grasps_to_object_frame(recorders.POSE[None], object_rotation(box, row.seed))[0]
        np.testing.assert_allclose(row.pose, expected, atol=1e-15)  # the object-frame grasp is stored
    assert json.loads(runs.config.iloc[0])["orientation"] == "random"

    # Canonical on the same store: new keys (nothing shared), the object as stored, poses as returned.
    recorders.SEEN.clear()
    again = run_sweep(_config(tiny_data, out, methods=("recorder-a",), orientation="canonical"),
                      progress=False)
    assert (again.skipped, again.done) == (0, 2)
    # As stored: each job's cloud is its seed's surface sample, unrotated (a latency call samples
    # with seed 0 whichever job's observation it times).
    shown = [(seed, seen) for _, _, seed, _, seen in recorders.SEEN]
    assert all(any(np.array_equal(seen, c.astype(np.float32)) for c in clouds.values()) for _, seen in shown)
    assert all(any(s == seed and np.array_equal(seen, clouds[seed].astype(np.float32)) for s, seen in shown)
               for seed in clouds)
    with ResultsStore(out / "results.sqlite") as store:
        new = store.frame("planned")
        trials = store.frame("trials")
    assert set(planned.job_key) <= set(new.job_key)  # the random run's plan is still there
    canonical = set(new.job_key) - set(planned.job_key)
    assert len(canonical) == 2
    for row in trials[trials.job_key.isin(canonical)].itertuples():
        assert np.array_equal(row.pose, recorders.POSE)
    report = (write_report(out, recording=False).folder / "report.md").read_text()
    assert "Orientation: mixed (canonical, random)" in report  # recorder-b's current jobs are random


def test_the_oracle_still_returns_positives_and_the_prior_its_centroid_in_random_orientations(
    tiny_data, tmp_path
):
    """The oracle draws the rotated positives: mapped back they are the canonical ones, verdicts
    too. The prior draws around the rotated cloud's centroid: mapped back, its grasps lie as far
    from the object's centroid as the canonical draws of the same seed."""
    runs = {}
    for mode in ("canonical", "random"):
        out = tmp_path / mode
        result = run_sweep(_config(tiny_data, out, methods=("oracle", "prior"), orientation=mode, grasps=6),
                           progress=False)
        assert result.failed == []
        with ResultsStore(out / "results.sqlite") as store:
            runs[mode] = store.frame("trials").sort_values(["method", "seed", "grasp"]).reset_index(drop=True)
    canonical, rotated = runs["canonical"], runs["random"]
    oracle = canonical.method == "oracle"
    assert list(canonical[oracle].reason) == list(rotated[oracle].reason)
    for a, b in zip(canonical[oracle].pose, rotated[oracle].pose):
        np.testing.assert_allclose(b, a, atol=1e-12)
    for a, b, seed in zip(canonical[~oracle].pose, rotated[~oracle].pose, canonical[~oracle].seed):
        centroid = _presented_cloud(tiny_data, "Box_test_1.0", seed).mean(axis=0, dtype=np.float64)
        assert np.linalg.norm(b[:3, 3] - centroid) == pytest.approx(np.linalg.norm(a[:3, 3] - centroid), abs=1e-6)
        R = object_rotation("Box_test_1.0", seed)  # the same draw, seen from the rotated frame
        np.testing.assert_allclose(R @ (b[:3, 3] - centroid), a[:3, 3] - centroid, atol=1e-6)
    assert set(canonical.job_key).isdisjoint(rotated.job_key)


def test_oracle_success_is_100_percent_under_random_orientation_on_the_embedded_data(tmp_path):
    out = tmp_path / "run"
    config = SweepConfig(out=out, methods=("oracle",), splits=("id",), objects=1, grasps=8, seeds=(3,),
                         workers=1, latency_warmup=0, latency_repeats=1)
    assert config.orientation == "random"  # the default
    assert run_sweep(config, progress=False).done == 1
    with ResultsStore(out / "results.sqlite") as store:
        trials = store.frame("trials")
    assert len(trials) == 8 and trials.success.all()


def test_latency_is_timed_before_any_worker_and_sampling_never_overlaps_simulation(
    tiny_data, tmp_path, monkeypatch
):
    children_while_timing, in_flight_while_sampling, submitted_before = [], [], []
    executors = []

    class Counting:  # the real executor, counting the chunks still being simulated
        def __init__(self, inner):
            self.inner, self.workers, self.futures = inner, inner.workers, []
            executors.append(self)

        def submit(self, fn, *args):
            self.futures.append(self.inner.submit(fn, *args))
            return self.futures[-1]

        def shutdown(self, abort=False):
            self.inner.shutdown(abort)

    real_make, real_latency, real_sample = sweep.make_executor, metrics.sampler_latency, sweep._sample_job
    monkeypatch.setattr(sweep, "make_executor", lambda *a: Counting(real_make(*a)))

    def timed(*args, **kwargs):
        children_while_timing.append((len(multiprocessing.active_children()), len(executors[0].futures)))
        return real_latency(*args, **kwargs)

    def sampled(*args):
        ex = executors[0]
        in_flight_while_sampling.append(sum(not f.done() for f in ex.futures))
        submitted_before.append(len(ex.futures))
        return real_sample(*args)

    monkeypatch.setattr(metrics, "sampler_latency", timed)
    monkeypatch.setattr(sweep, "_sample_job", sampled)
    # 1 grasp per chunk and one worker: 8 chunks per phase, so 6-grasp jobs make several phases.
    cfg = _config(tiny_data, tmp_path / "run", methods=("oracle", "prior"), grasps=6, chunk=1,
                  splits=("id", "ood"), seeds=(0, 1), latency_threads=1)
    result = run_sweep(cfg, progress=False)
    assert result.failed == [] and result.done == 8
    assert children_while_timing == [(0, 0), (0, 0)]  # oracle and prior, each timed before the pool started
    assert in_flight_while_sampling == [0] * 8
    assert max(submitted_before) > 0  # phases: later jobs are sampled after earlier ones simulated
    with ResultsStore(tmp_path / "run" / "results.sqlite") as store:
        samples = store.frame("samples")
    assert (samples.torch_threads == 1).all() and samples.other_load.notna().all()
    assert set(samples.latency_busy) <= {0, 1}


def test_a_busy_machine_is_flagged_in_the_store_the_report_and_one_warning_line(tiny_data, tmp_path,
                                                                                  monkeypatch, capsys,
                                                                                  fake_load):
    # A look long enough that a few ms of descheduling on a loaded machine barely move the reading.
    monkeypatch.setattr(metrics, "LoadMonitor", lambda: LoadMonitor(pre_look_s=0.2, read_stat=fake_load(1.8)))
    out = tmp_path / "run"
    code = cli.main(["sweep", "--methods", "prior", "--split", "ood", "--grasps", "2", "--workers", "1",
                     "--data", str(tiny_data), "--out", str(out), "--latency-repeats", "1", "--no-progress"])
    assert code == 0
    err = capsys.readouterr().err
    warnings = [line for line in err.splitlines() if line.startswith("warning: the machine is busy")]
    assert len(warnings) == 1 and "prior T=1" in warnings[0]
    # The fake reader's 1.8 cores, give or take the descheduling of this process between its
    # reads on a loaded machine (the suite runs one test process per core).
    load = float(re.search(r"load (\d+\.\d) on 2 cores", warnings[0]).group(1))
    assert 1.6 <= load <= 2.0, warnings[0]
    with ResultsStore(out / "results.sqlite") as store:
        assert store.frame("samples").latency_busy.tolist() == [1]
    latency = (write_report(out, recording=False).folder / "latency_table.csv").read_text()
    assert latency.splitlines()[0].endswith("threads,busy") and latency.splitlines()[1].endswith(",1,yes")


def test_bad_orientation_and_gravity_are_refused_before_any_work(tiny_data, tmp_path, capsys):
    with pytest.raises(SystemExit) as stop:  # argparse's choices
        cli.main(["sweep", "--orientation", "upright", "--data", str(tiny_data), "--out", str(tmp_path)])
    err = capsys.readouterr().err
    assert stop.value.code == 2 and "argument --orientation: invalid choice: 'upright'" in err
    with pytest.raises(Exception, match="--orientation must be one of random, canonical, got 'upright'"):
        SweepConfig(orientation="upright")  # the library checks it as well
    falling = SweepConfig().sim.replace(gravity=(0.0, 0.0, -9.81))
    with pytest.raises(Exception, match="gravity-free"):
        SweepConfig(sim=falling)
    SweepConfig(sim=falling, orientation="canonical")  # canonical needs no mapping
    with pytest.raises(Exception, match="--latency-threads must be an integer >= 1"):
        SweepConfig(latency_threads=0)


@pytest.fixture
def viewed_data(tiny_data, tmp_path):
    """tiny_data with two stored single views of the box (its cloud's +z and -z halves)."""
    root = tmp_path / "viewed"
    shutil.copytree(tiny_data, root)
    cloud = _canonical_cloud(tiny_data, "Box_test_1.0")
    top, bottom = cloud[cloud[:, 2] > cloud[:, 2].mean()], cloud[cloud[:, 2] <= cloud[:, 2].mean()]
    n = min(len(top), len(bottom))
    with h5py.File(root / "grasps" / "Box_test_1.0.h5", "a") as f:
        f["views/points"] = np.stack([top[:n], bottom[:n]]).astype(np.float32)
        candidates = len(f["grasps/transforms"])
        observed = np.zeros((2, candidates), dtype=bool)
        observed[0, ::2] = True  # view 0 "observed" every other candidate, view 1 all of them
        observed[1] = True
        f["views/observed"] = observed
    return root


def test_a_single_views_emd_is_measured_against_the_positives_it_observed(viewed_data):
    manifest = load_manifest(viewed_data)
    path = next(p for p in manifest.files("ood") if p.stem == "Box_test_1.0")
    record = read_grasp_file(path, manifest.mesh_root)
    obj = load_bench_object(record, "ood")
    every = np.flatnonzero(record.success)
    np.testing.assert_array_equal(obj.reference_grasps(None), obj.positives)
    np.testing.assert_array_equal(obj.reference_grasps(1), obj.positives)
    np.testing.assert_array_equal(obj.reference_grasps(0), record.transforms[every[every % 2 == 0]])


def test_partial_observation_shows_each_stored_view_in_a_job_of_its_own(viewed_data, tmp_path, recorders):
    out = tmp_path / "run"
    full = run_sweep(_config(viewed_data, out, methods=("recorder-a",), seeds=(0,)), progress=False)
    assert full.done == 1
    recorders.SEEN.clear()
    partial = run_sweep(_config(viewed_data, out, methods=("recorder-a",), seeds=(0,), observation="partial",
                                views=2), progress=False)
    assert partial.failed == [] and (partial.skipped, partial.done) == (0, 2)  # one job per view
    with h5py.File(viewed_data / "grasps" / "Box_test_1.0.h5") as f:
        stored = f["views/points"][()].astype(np.float64)
    R = object_rotation("Box_test_1.0", 0)
    seen = [cloud for *_, cloud in recorders.SEEN]
    for view in stored:  # each view, rotated like the full cloud of that (object, seed)
        assert any(c.shape == view.shape and np.allclose(c, view @ R.T, atol=1e-6) for c in seen)
    assert all(any(c.shape == v.shape and np.allclose(c, v @ R.T, atol=1e-6) for v in stored) for c in seen)
    with ResultsStore(out / "results.sqlite") as store:
        planned, trials = store.frame("planned"), store.frame("trials")
    assert planned.job_key.nunique() == 3 and sorted(planned.view.dropna()) == [0, 1]
    assert sorted(trials.drop_duplicates("job_key").view.fillna(-1)) == [-1, 0, 1]
    # The full-cloud job is still found: the same full command resumes without rerunning it.
    again = run_sweep(_config(viewed_data, out, methods=("recorder-a",), seeds=(0,)), progress=False)
    assert (again.skipped, again.done) == (1, 0)

    report = write_report(out, recording=False).folder
    text = (report / "report.md").read_text()
    assert "## Partial observation" in text and (report / "partial_table.md").exists()
    table = (report / "partial_table.csv").read_text().splitlines()
    assert table[0].startswith("method,T,views") and table[1].startswith("recorder-a,1,2,")
    main = (report / "main_table.csv").read_text()
    assert "recorder-a" in main and "objects]" not in main  # the main table: the full-cloud job, complete


def test_partial_observation_without_stored_views_fails_each_job_with_the_reason(viewed_data, tiny_data,
                                                                              tmp_path, recorders, capsys):
    result = run_sweep(_config(tiny_data, tmp_path / "a", methods=("recorder-a",), seeds=(0,),
                               observation="partial", views=1), progress=False)
    assert result.done == 0 and len(result.failed) == 1
    assert "stores no partial views (views/points)" in result.failed[0][1]
    result = run_sweep(_config(viewed_data, tmp_path / "b", methods=("recorder-a",), seeds=(0,),
                               observation="partial", views=3), progress=False)
    assert result.done == 2 and len(result.failed) == 1  # views 0 and 1 exist, view 2 does not
    assert "view 2 asked for, but the dataset stores 2 views per object; use --views 2" in result.failed[0][1]
    capsys.readouterr()
    with pytest.raises(SystemExit) as stop:  # argparse's choices
        cli.main(["sweep", "--observation", "sideways", "--data", str(tiny_data), "--out", str(tmp_path)])
    err = capsys.readouterr().err
    assert stop.value.code == 2 and "argument --observation: invalid choice: 'sideways'" in err
    with pytest.raises(Exception, match="--observation must be one of full, partial"):
        SweepConfig(observation="sideways")
    with pytest.raises(Exception, match="--views must be an integer >= 1"):
        SweepConfig(observation="partial", views=0)


def test_the_cloud_filter_sees_only_the_single_view_its_method_was_shown(viewed_data, tmp_path, recorders,
                                                                         monkeypatch):
    filtered = []

    def recording(sampler, encoding, cloud, *args, **kwargs):
        filtered.append(np.asarray(cloud, np.float64))
        return sweep_filtered_sample(sampler, encoding, cloud, *args, **kwargs)

    sweep_filtered_sample = sweep.filtered_sample
    monkeypatch.setattr(sweep, "filtered_sample", recording)
    result = run_sweep(_config(viewed_data, tmp_path / "run", methods=("recorder-a",), seeds=(0,),
                               observation="partial", views=2, filters=("cloud",)), progress=False)
    assert result.failed == [] and result.done == 2
    shown = [np.asarray(cloud, np.float64) for *_, cloud in recorders.SEEN]
    with h5py.File(viewed_data / "grasps" / "Box_test_1.0.h5") as f:
        views = f["views/points"][()]
    assert len(filtered) == 2 and all(len(c) == views.shape[1] for c in filtered)  # a view, not the full cloud
    for cloud in filtered:  # the very points its method was shown, rotated as it was shown them
        assert any(c.shape == cloud.shape and np.array_equal(c, cloud) for c in shown)
