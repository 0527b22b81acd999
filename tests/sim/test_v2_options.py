"""Options added after the v2 calibration: at their neutral values they leave the v2 fingerprint
alone (the early exit, on by default, changes only the cost, so the defaults keep v2's verdict
fingerprint), and each does what it says (early exit keeps verdicts, pad contact and pad boxes reject
grasps held below the pad, the shake's lever scaling and fade-in)."""

import numpy as np
import pytest

from grasp_bench.sim import Reason, SimConfig, evaluate_grasps
from grasp_bench.bench.calibration.flex.acronym_h5 import read_acronym_h5
from grasp_bench.sim.config import COST_ONLY_FIELDS, NEUTRAL_DEFAULTS
from grasp_bench.sim.engine import TrialWorld, _fade_in

from .conftest import acronym_dir, acronym_dir_skip, box, centred_grasp

# The fingerprint of the defaults that made the shipped labels, checkpoints and results.
V2_FINGERPRINT = "2a98340bc76fb4c8aecba5fd66a54ef8d95d1b283dcc5fd7630b2fc2e85573e5"
NON_NEUTRAL = {"early_exit": True, "contact_breaking_threshold": 0.005, "coacd_threshold": 0.1,
               "decimation_faces": 500, "decimation_max_distance": 0.002,
               "finger_collision": "pad", "pad_contact": True,
               "pad_half_width": 0.0105, "pad_length": 0.03, "rotation_shake_ramp_time": 0.02,
               "rotation_shake_lever_ref": 0.05, "rotation_shake_lever_exponent": 1.0,
               "pad_sphere_radius": 0.003}


def test_defaults_keep_the_v2_verdicts():
    """The defaults differ from v2 in cost-only options alone (the early exit), so their verdict
    fingerprint, which the embedded dataset's labels are stamped with, is still v2's."""
    defaults = SimConfig()
    assert defaults.verdict_fingerprint() == V2_FINGERPRINT
    assert defaults.fingerprint() != V2_FINGERPRINT
    assert set(NEUTRAL_DEFAULTS) & set(defaults.to_dict()) == set(COST_ONLY_FIELDS)
    assert defaults.replace(early_exit=False).fingerprint() == V2_FINGERPRINT


@pytest.mark.parametrize("name", sorted(NEUTRAL_DEFAULTS))
def test_a_new_option_set_enters_the_fingerprint(name):
    neutral = SimConfig().replace(**{n: NEUTRAL_DEFAULTS[n] for n in COST_ONLY_FIELDS})
    assert neutral.fingerprint() == V2_FINGERPRINT
    assert getattr(neutral, name) == NEUTRAL_DEFAULTS[name]
    changed = neutral.replace(**{name: NON_NEUTRAL[name]})
    assert changed.to_dict()[name] == NON_NEUTRAL[name]
    assert changed.fingerprint() != V2_FINGERPRINT
    assert SimConfig.from_dict(changed.to_dict()) == changed
    # Only cost-only options keep the verdict fingerprint.
    assert (changed.verdict_fingerprint() == V2_FINGERPRINT) == (name in COST_ONLY_FIELDS)


def _reasons(obj, grasps, config):
    return [v.reason for v in evaluate_grasps(obj, np.asarray(grasps), config, workers=1)]


# Mug grasps the full trial fails (dropped in a shake, or nothing held) and two it holds.
_MUG_FAILURES, _MUG_SUCCESSES = [58, 189, 260, 441, 729, 766], [35, 200]


def _trials(obj, grasps, config):
    """(reasons, physics steps, early-exit counts) of `grasps` run in one world."""
    world = TrialWorld(obj, config)
    client, steps = world._client, []
    real_step = client.stepSimulation
    client.stepSimulation = lambda: (steps.append(1), real_step())[1]
    try:
        return [world.trial(g) for g in grasps], len(steps), world.early_exits
    finally:
        world.close()


def test_early_exit_keeps_every_verdict_and_saves_steps(mug):
    grasps = mug.grasps[_MUG_FAILURES + _MUG_SUCCESSES]
    full, full_steps, _ = _trials(mug.obj, grasps, SimConfig(early_exit=False))
    assert full.count(Reason.SUCCESS) == 2 and Reason.SUCCESS not in full[:6]
    early, steps, exits = _trials(mug.obj, grasps, SimConfig())
    assert early == full
    assert exits["fingers_closed"] > 0 and steps < full_steps


def test_pad_contact_rejects_a_grasp_held_below_the_pad():
    """A 1 cm thick box held 2 cm deeper than the grasp centre touches the fingers only below
    the 18 mm pad: held by the finger mesh, not by the pad test or the pad boxes."""
    obj, grasp = box((0.04, 0.01, 0.04)), centred_grasp((0.0, 0.02, 0.0))
    assert _reasons(obj, [grasp], SimConfig()) == [Reason.SUCCESS]
    assert _reasons(obj, [grasp], SimConfig(pad_contact=True)) == [Reason.NOTHING_BETWEEN_FINGERS]
    assert _reasons(obj, [grasp], SimConfig(finger_collision="pad")) == [
        Reason.NOTHING_BETWEEN_FINGERS]


@pytest.mark.parametrize("config", [SimConfig(pad_contact=True),
                                    SimConfig(finger_collision="pad")])
def test_a_grasp_on_the_pad_still_holds(config):
    assert _reasons(box(0.04), [centred_grasp()], config) == [Reason.SUCCESS]


def test_lever_scaling_of_the_rotational_shake():
    config = SimConfig(rotation_shake_lever_ref=0.05, rotation_shake_lever_exponent=1.0)
    a = config.rotation_shake_amplitude
    assert config.rotation_amplitude(0.05) == pytest.approx(a)
    assert config.rotation_amplitude(0.10) == pytest.approx(a / 2)
    assert config.rotation_amplitude(1.0) == pytest.approx(a / 2)  # clipped at 2 x ref
    assert config.rotation_amplitude(0.0) == pytest.approx(2 * a)  # clipped at ref / 2
    assert SimConfig().rotation_amplitude(0.3) == a


def test_fade_in_velocity_is_the_derivative_and_starts_at_zero():
    t = np.arange(1, 121) / 240.0
    w = 2 * np.pi * 2.0
    pos, vel = _fade_in(t, np.sin(w * t), w * np.cos(w * t), 0.05)
    smooth = np.abs(t - 0.05) > 1.5 / 240.0  # central differences straddle the kink there
    smooth[[0, -1]] = False
    np.testing.assert_allclose(np.gradient(pos, t)[smooth], vel[smooth], atol=0.2)
    assert abs(vel[0]) < 0.2 * w and np.allclose(pos[t >= 0.05], np.sin(w * t[t >= 0.05]))


def test_a_changed_breaking_threshold_does_not_leak_into_default_worlds(mug):
    """Bullet keeps the threshold in a process-wide global: a default world's trial after a
    world with its own threshold ran gives the same finger positions as before it ran."""
    grasp = mug.grasps[_MUG_SUCCESSES[0]]
    default, tight = TrialWorld(mug.obj, SimConfig()), None
    try:
        first = (default.trial(grasp), default.finger_positions())
        tight = TrialWorld(mug.obj, SimConfig(contact_breaking_threshold=0.003))
        tight.trial(grasp)
        assert (default.trial(grasp), default.finger_positions()) == first
    finally:
        default.close()
        if tight is not None:
            tight.close()


_SCISSORS = "Scissors_b25873c9339c3a6396c572c1e884a20d_0.008904836892064285.h5"


@pytest.mark.slow  # about 20 s on a loaded machine; the Mug early-exit test runs by default
@acronym_dir_skip(f"grasps/{_SCISSORS}")
def test_fingers_closed_through_a_thin_object_do_not_end_the_trial():
    """Holdout grasps 213 and 1319 of the 0.4 g scissors: the fingers close *through* the
    blade (penetrating it by 3-9 mm), then the solver pushes them apart and the full trial
    holds. The early exit must wait (closed fingers end a trial only with nothing near)."""
    folder = acronym_dir()
    data = read_acronym_h5(folder / "grasps" / _SCISSORS, folder)
    grasps = data.grasps[[213, 1319]]
    full, _, _ = _trials(data.obj, grasps, SimConfig(early_exit=False))
    assert full == [Reason.SUCCESS, Reason.SUCCESS]
    assert _trials(data.obj, grasps, SimConfig())[0] == full


def test_sphere_pads_touch_a_held_box_in_many_points():
    """`finger_collision="spheres"`: the pad face as a grid of small spheres holds a centred box
    with many contact points per finger, where the convex finger mesh has a few."""
    from grasp_bench.sim import hand_urdf

    counts = {}
    for name, config in {"mesh": SimConfig(),
                         "spheres": SimConfig(finger_collision="spheres", pad_half_width=0.0105,
                                              pad_length=0.0538)}.items():
        world = TrialWorld(box((0.04, 0.04, 0.04)), config)
        try:
            assert world.trial(centred_grasp()) is Reason.SUCCESS
            counts[name] = min(len(world._client.getContactPoints(world._body, world.hand, -1, link))
                               for link in hand_urdf.FINGER_JOINTS)
        finally:
            world.close()
    assert counts["mesh"] <= 4 < 10 <= counts["spheres"], counts
