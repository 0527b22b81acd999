"""Agreement with ACRONYM's FleX labels on a fixed stratified subset of the Mug (a test that can
fail: the threshold sits a little below the measured value, see docs/simulator.md)."""

import dataclasses

import numpy as np
import pytest

from grasp_bench.sim import SimConfig, evaluate_grasps
from grasp_bench.sim.agreement import Agreement, stratified_subset

SUBSET_PER_CLASS = 20
SUBSET_SEED = 1  # the calibration tuned on 25 per class (seed 0); this subset measured 0.95
MIN_BALANCED = 0.85  # the Mug target; naive replays score 0.46-0.64, all 2000 grasps 0.858
MIN_BALANCED_400 = 0.82  # all 2000 grasps measured 0.858 (0.8625 on these 400 at the v1 settings)
MASS_SUBSET_PER_CLASS = 10
MIN_SAME_VERDICT = 0.85


def _agreement(mug, per_class: int, seed: int) -> Agreement:
    subset = stratified_subset(mug.labels, per_class, seed)
    verdicts = evaluate_grasps(mug.obj, mug.grasps[subset], SimConfig(), workers=2)
    return Agreement.of(np.array([v.success for v in verdicts]), mug.labels[subset])


def test_mug_agreement_on_40_grasps(mug):
    agreement = _agreement(mug, SUBSET_PER_CLASS, SUBSET_SEED)
    assert agreement.n == 2 * SUBSET_PER_CLASS
    assert agreement.balanced_accuracy >= MIN_BALANCED, agreement


@pytest.mark.slow
def test_mug_agreement_on_400_grasps(mug):
    assert _agreement(mug, 200, SUBSET_SEED).balanced_accuracy >= MIN_BALANCED_400


@pytest.mark.parametrize("simulated_mass", [SimConfig().simulated_mass, None])
def test_verdicts_carry_over_to_an_8x_heavier_mug(mug, simulated_mass):
    """Every object is simulated at one mass by default, so the same geometry 8x heavier keeps
    every verdict; with its own mass and a grip proportional to it, it keeps most of them (0.94
    on the 200-grasp tuning subset; docs/simulator.md)."""
    config = SimConfig(simulated_mass=simulated_mass)
    subset = stratified_subset(mug.labels, MASS_SUBSET_PER_CLASS, SUBSET_SEED)
    heavy = dataclasses.replace(mug.obj, mass=8 * mug.obj.mass, inertia=8 * mug.obj.inertia)
    verdicts = [
        np.array([v.success for v in evaluate_grasps(obj, mug.grasps[subset], config, workers=2)])
        for obj in (mug.obj, heavy)
    ]
    assert config.finger_force(heavy.mass) < config.finger_force_max  # not clamped
    same = (verdicts[0] == verdicts[1]).mean()
    assert same == 1.0 if simulated_mass is not None else same >= MIN_SAME_VERDICT


def test_agreement_counts():
    agreement = Agreement.of(np.array([1, 1, 0, 0, 1], bool), np.array([1, 0, 0, 1, 1], bool))
    assert (agreement.tp, agreement.fn, agreement.fp, agreement.tn) == (2, 1, 1, 1)
    assert agreement.balanced_accuracy == pytest.approx((2 / 3 + 1 / 2) / 2)
    subset = stratified_subset(np.array([1] * 5 + [0] * 5, bool), 3, seed=0)
    assert len(subset) == 6 and list(subset) == sorted(subset)
