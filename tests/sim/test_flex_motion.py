"""The FleX-style motion measures: they leave the trial as it was and read what FleX recorded."""

import math

import numpy as np
import pytest

from grasp_bench.sim import SimConfig
from grasp_bench.sim.engine import TrialWorld
from grasp_bench.bench.calibration.flex.agreement import LabelledObject
from grasp_bench.bench.calibration.flex.motion import MEASURES, MotionWorld, motion_table, read_flex_motion, simulate_motion
from grasp_bench.sim.precheck import PreChecker

from .conftest import MUG_H5, box, centred_grasp

MUG_GRASPS = 12


def test_motion_world_keeps_every_verdict_and_measures_each_phase(mug):
    grasps = mug.grasps[:40]
    ok = [r is None for r in PreChecker(mug.obj.vertices, mug.obj.faces).check(grasps, 0.0025)]
    grasps = grasps[np.array(ok)][:MUG_GRASPS]
    plain, measured = TrialWorld(mug.obj, SimConfig()), MotionWorld(mug.obj, SimConfig())
    try:
        results = [measured.motion(g) for g in grasps]
        assert [r for r, _ in results] == [plain.trial(g) for g in grasps]  # reading poses changes nothing
    finally:
        plain.close()
        measured.close()
    reasons = {r.value for r, _ in results}
    assert "success" in reasons and len(reasons) > 1  # the subset covers a held and a lost grasp
    for reason, motion in results:
        assert set(motion) == set(MEASURES)
        assert math.isfinite(motion["close_lin"]) and 0 <= motion["close_ang"] <= math.pi
        held = reason.value == "success"
        assert math.isfinite(motion["shake_lin"]) == held and math.isfinite(motion["shake_ang"]) == held


def test_a_centred_box_barely_moves_and_an_offset_one_is_pushed_to_the_centre():
    """Symmetric fingers close on the box: centred, it stays put; 1 cm off along the closing axis,
    the first finger pushes it about 1 cm before the second one meets it. Held, it slips about
    5 mm in the hand: the rotational shake starts abruptly (its angular velocity jumps to its
    peak), and friction needs ~10 ms to bring the box up to the hand's speed (without that
    shake it slips 0.1 mm; docs/simulator.md)."""
    world = MotionWorld(box((0.04, 0.04, 0.04)), SimConfig())
    try:
        reason, still = world.motion(centred_grasp())
        _, pushed = world.motion(centred_grasp((0.01, 0.0, 0.0)))
    finally:
        world.close()
    assert reason.value == "success"
    assert still["close_lin"] < 1e-3 and still["close_ang"] < 0.01  # measured in the world frame
    assert 1e-3 < still["shake_lin"] < 1e-2
    assert pushed["close_lin"] == pytest.approx(0.01, abs=2.5e-3) and pushed["close_ang"] < 0.05


def test_flex_motion_is_read_from_the_file_and_compared_per_category(mug, tmp_path):
    flex = read_flex_motion(MUG_H5)
    assert set(flex) == set(MEASURES) and all(v.shape == (len(mug.grasps),) for v in flex.values())
    assert 0.005 < np.median(flex["close_lin"]) < 0.05  # FleX moved the Mug ~2 cm while closing
    obj = LabelledObject("Mug_test", "Mug", mug)
    indices = [np.arange(6)]
    trials = simulate_motion([obj], indices, [flex], SimConfig(), workers=1)
    assert list(trials["index"]) == list(range(6))
    assert np.allclose(trials.flex_close_lin, flex["close_lin"][:6])
    table = motion_table(trials)
    assert set(table.category) == {"Mug", "pooled"} and set(table.measure) == set(MEASURES)
    close = table[(table.category == "pooled") & (table.measure == "close_lin")].iloc[0]
    assert close.n == (trials.close_lin.notna()).sum()
    assert 0.3 < close.ratio < 3  # the same scale as FleX's (the 20 objects: 0.85, docs/simulator.md)


def test_a_file_without_flex_motion_reads_as_none(tmp_path):
    import h5py

    path = tmp_path / "labels_only.h5"
    with h5py.File(path, "w") as f:
        f["grasps/qualities/flex/object_in_gripper"] = np.ones(3, dtype=np.int8)
    assert read_flex_motion(path) is None


def test_no_grasps_give_an_empty_table_with_every_column(mug):
    obj = LabelledObject("Mug_test", "Mug", mug)
    trials = simulate_motion([obj], [np.arange(0)], [None], SimConfig(), workers=1)
    assert trials.empty and {"label", "success", *MEASURES, *(f"flex_{m}" for m in MEASURES)} <= set(trials.columns)
