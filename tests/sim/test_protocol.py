"""Hand-made grasps with known outcomes, pose validation, determinism, worker-count invariance."""

import numpy as np
import pytest

from grasp_bench.sim import InvalidGraspsError, Reason, SimConfig, evaluate_grasps
from grasp_bench.sim.engine import TrialWorld, full_trial_steps
from grasp_bench.sim.procedural import cylinder_with_grasps
from grasp_bench.sim.objects import SimObject

from .conftest import box, centred_grasp


def _reasons(obj, grasps, config=SimConfig(), workers=1):
    return [v.reason for v in evaluate_grasps(obj, np.asarray(grasps), config, workers=workers)]


def test_centred_grasp_across_4cm_box_succeeds():
    assert _reasons(box(0.04), [centred_grasp()]) == [Reason.SUCCESS]


def test_fingers_stay_symmetric_while_holding():
    world = TrialWorld(box(0.04), SimConfig())
    try:
        off_centre = centred_grasp((0.01, 0.0, 0.0))  # one finger touches long before the other
        assert world.trial(off_centre) is Reason.SUCCESS
        left, right = world.finger_positions()
        assert abs(left - right) < 1e-3
        assert 0.04 <= left + right < 0.045  # box width plus Bullet's contact skin
    finally:
        world.close()


def _steps_of_a_success(config: SimConfig) -> int:
    world = TrialWorld(box(0.04), config)
    client, steps = world._client, []
    real_step = client.stepSimulation
    client.stepSimulation = lambda: (steps.append(1), real_step())[1]
    try:
        assert world.trial(centred_grasp()) is Reason.SUCCESS
    finally:
        world.close()
    return len(steps)


@pytest.mark.parametrize("time_step", [1 / 240, 1 / 100])
def test_full_trial_steps_counts_the_steps_of_a_success(time_step):
    config = SimConfig().replace(time_step=time_step, close_settle_speed=None)
    assert _steps_of_a_success(config) == full_trial_steps(config)


def test_settled_fingers_end_the_closing_phase_early_with_the_same_verdict():
    """A 4 cm box is gripped after 0.2 s of the 0.5 s closing phase; the rest is skipped."""
    settling = SimConfig().replace(close_settle_speed=0.002)
    steps = _steps_of_a_success(settling)
    assert steps <= full_trial_steps(settling) - int(0.2 / settling.time_step)
    assert steps < _steps_of_a_success(settling.replace(close_settle_speed=None))


@pytest.mark.parametrize("precheck", [True, False])
def test_grasp_15cm_away_has_nothing_between_fingers(precheck):
    config = SimConfig(precheck=precheck)
    grasp = centred_grasp((0.15, 0.0, 0.0))
    assert _reasons(box(0.04), [grasp], config) == [Reason.NOTHING_BETWEEN_FINGERS]


def test_grasp_overlapping_a_large_box_collides_at_start():
    assert _reasons(box(0.3), [centred_grasp()]) == [Reason.COLLISION_AT_START]


def test_grasp_across_12cm_box_fails():
    (reason,) = _reasons(box((0.12, 0.04, 0.04)), [centred_grasp()])
    assert reason is not Reason.SUCCESS


def test_invalid_poses_are_reported_not_simulated():
    good = centred_grasp()
    nan = good.copy()
    nan[0, 3] = np.nan
    scaled = good.copy()
    scaled[:3, :3] *= 1.1
    reflected = good.copy()
    reflected[:3, 0] *= -1
    bad_row = good.copy()
    bad_row[3, 0] = 1.0
    reasons = _reasons(box(0.04), [nan, scaled, reflected, bad_row])
    assert reasons == [Reason.INVALID_POSE] * 4


def test_grasp_array_shape_is_checked():
    with pytest.raises(InvalidGraspsError, match=r"\(n, 4, 4\)"):
        evaluate_grasps(box(0.04), np.eye(4))


def test_verdicts_do_not_depend_on_worker_count_or_order(mug):
    mesh, cylinder_grasps = cylinder_with_grasps(4)
    cylinder = SimObject.from_mesh(mesh, name="cylinder")
    one = _reasons(cylinder, cylinder_grasps, workers=1)
    assert one == [Reason.SUCCESS] * 4
    grasps = mug.grasps[:6]
    serial = _reasons(mug.obj, grasps, workers=1)
    parallel = _reasons(mug.obj, grasps, workers=2)
    reversed_order = _reasons(mug.obj, grasps[::-1], workers=1)[::-1]
    assert serial == parallel == reversed_order
