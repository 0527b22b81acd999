"""The sampler contract as importable checks, for this repo's tests and for third-party methods.

Each check takes a sampler class and raises `AssertionError` with a readable message. It draws
from `cls.for_tests()` instances, or from `make()` when given (e.g. `lambda: cls.load(path)` to
check a trained checkpoint). Every call runs under the sampler's declared `grad_mode()`, as in
the sweep and `bench latency`. A plugin package runs the same checks on itself, either by
parametrising over `CONTRACT_CHECKS` or with the `grasp_bench_contract` pytest fixture
(installed with grasp-bench as a `pytest11` plugin)::

    def test_my_method(grasp_bench_contract):
        grasp_bench_contract(MySampler)          # or the registered name, "my-method"
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from grasp_bench.bench.core.interface import GraspSampler, ObjectObservation

__all__ = ["CONTRACT_CHECKS", "Factory", "contract_observation", "run_contract"]

Factory = Callable[[], GraspSampler]
Check = Callable[..., None]  # check(cls, make: Factory | None = None)


def contract_observation(n_points: int = 1024, seed: int = 0) -> ObjectObservation:
    """A 6 x 4 x 10 cm box: an (n_points, 3) surface cloud and 16 grasps across its 4 cm side."""
    rng = np.random.default_rng(seed)
    half = np.array([0.03, 0.02, 0.05])
    points = rng.uniform(-half, half, size=(n_points, 3))
    face = rng.integers(0, 3, size=n_points)
    sign = rng.choice([-1.0, 1.0], size=n_points)
    points[np.arange(n_points), face] = sign * half[face]
    grasps = np.tile(np.eye(4), (16, 1, 1))
    for i, height in enumerate(np.linspace(-0.04, 0.04, 16)):
        # Approach along -x (hand z), fingers closing along y (hand x) across the 4 cm side,
        # grasp centre (0.10 m along the approach) on the box's vertical axis.
        grasps[i, :3, :3] = np.array([[0.0, 0.0, -1.0], [1.0, 0.0, 0.0], [0.0, -1.0, 0.0]])
        grasps[i, :3, 3] = (0.10, 0.0, height)
    return ObjectObservation("contract-box", points.astype(np.float32), grasps)


def _new(cls: type[GraspSampler], make: Factory | None) -> GraspSampler:
    return cls.for_tests() if make is None else make()


def _draw(cls: type[GraspSampler], make: Factory | None, n: int = 8, T: int = 1, seed: int = 0):
    sampler = _new(cls, make)
    with sampler.grad_mode():
        encoding = sampler.encode(contract_observation())
        return sampler, encoding, sampler.sample(encoding, n=n, T=T, seed=seed)


def _sample(sampler: GraspSampler, encoding, **kwargs):
    with sampler.grad_mode():
        return sampler.sample(encoding, **kwargs)


def check_metadata(cls: type[GraspSampler], make: Factory | None = None) -> None:
    """Name, description, native budget and NFE per step are declared and well-typed."""
    assert isinstance(getattr(cls, "name", None), str) and cls.name, "missing `name`"
    assert isinstance(getattr(cls, "description", None), str) and cls.description, "missing `description`"
    assert isinstance(cls.native_T, int) and cls.native_T >= 1, f"native_T must be >= 1, got {cls.native_T!r}"
    assert isinstance(cls.nfe_per_step, int) and cls.nfe_per_step >= 0, "nfe_per_step must be >= 0"
    for flag in ("needs_grad", "is_reference", "ignores_budget"):
        assert isinstance(getattr(cls, flag), bool), f"`{flag}` must be a bool"
    budgets = cls.report_budgets
    assert isinstance(budgets, tuple) and all(isinstance(T, int) and T >= 1 for T in budgets), (
        f"report_budgets must be a tuple of budgets >= 1, got {budgets!r}"
    )


def check_shapes_and_dtype(cls: type[GraspSampler], make: Factory | None = None) -> None:
    """Poses are (n, 4, 4) float64 and finite, for n = 1 and n = 8, at T = 1 and the native T."""
    for n in (1, 8):
        for T in sorted({1, cls.native_T}):
            _, _, result = _draw(cls, make, n=n, T=T)
            assert result.poses.shape == (n, 4, 4), f"n={n}, T={T}: got shape {result.poses.shape}"
            assert result.poses.dtype == np.float64, f"poses must be float64, got {result.poses.dtype}"
            assert np.isfinite(result.poses).all(), f"n={n}, T={T}: non-finite poses"


def check_rotation_validity(cls: type[GraspSampler], make: Factory | None = None) -> None:
    """Each pose is a rigid transform: orthonormal R with det +1 and last row (0, 0, 0, 1)."""
    _, _, result = _draw(cls, make, n=16, T=cls.native_T)
    R = result.poses[:, :3, :3]
    err = np.abs(R @ np.swapaxes(R, 1, 2) - np.eye(3)).max()
    assert err < 1e-5, f"rotations are not orthonormal (max |R R^T - I| = {err:.2e})"
    assert np.allclose(np.linalg.det(R), 1.0, atol=1e-5), "rotations must have det +1"
    assert np.array_equal(result.poses[:, 3], np.tile([0.0, 0.0, 0.0, 1.0], (16, 1))), "bad last row"


def check_seed_determinism(cls: type[GraspSampler], make: Factory | None = None) -> None:
    """The same seed gives identical grasps, from a fresh instance or the same encoding; another
    seed gives different grasps."""
    sampler, encoding, first = _draw(cls, make, seed=3)
    again = _sample(sampler, encoding, n=8, T=1, seed=3)
    _, _, fresh = _draw(cls, make, seed=3)
    other = _sample(sampler, encoding, n=8, T=1, seed=4)
    assert np.array_equal(first.poses, again.poses), "same seed, same encoding: grasps differ"
    assert np.allclose(first.poses, fresh.poses, atol=1e-6), "same seed, new instance: grasps differ"
    assert not np.allclose(first.poses, other.poses), "different seeds gave the same grasps"


def check_nfe_counting(cls: type[GraspSampler], make: Factory | None = None) -> None:
    """The counted network evaluations equal `expected_nfe(T)`, for several budgets."""
    sampler, encoding, _ = _draw(cls, make, n=1)
    for T in sorted({1, 2, cls.native_T}):
        result = _sample(sampler, encoding, n=4, T=T, seed=0)
        assert result.nfe == sampler.expected_nfe(T), (
            f"T={T}: counted {result.nfe} network evaluations, expected {sampler.expected_nfe(T)}"
        )


def check_rejects_bad_arguments(cls: type[GraspSampler], make: Factory | None = None) -> None:
    """n < 1 or T < 1 raise ValueError instead of returning an empty or odd batch."""
    sampler, encoding, _ = _draw(cls, make, n=1)
    for kwargs in ({"n": 0, "T": 1}, {"n": 4, "T": 0}):
        try:
            _sample(sampler, encoding, **kwargs)
        except ValueError:
            continue
        raise AssertionError(f"sample({kwargs}) did not raise ValueError")


CONTRACT_CHECKS: tuple[Check, ...] = (
    check_metadata,
    check_shapes_and_dtype,
    check_rotation_validity,
    check_seed_determinism,
    check_nfe_counting,
    check_rejects_bad_arguments,
)


def run_contract(method: type[GraspSampler] | str, make: Factory | None = None) -> None:
    """Run every contract check on a sampler class or a registered method name (instances from
    `make()` when given, else `for_tests()`)."""
    if isinstance(method, str):
        from grasp_bench.bench.core.registry import load_class

        method = load_class(method)
    for check in CONTRACT_CHECKS:
        try:
            check(method, make)
        except AssertionError as exc:
            raise AssertionError(f"{method.__name__} fails {check.__name__}: {exc}") from exc
