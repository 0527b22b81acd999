"""Fixtures of the runner's tests."""

from __future__ import annotations

import pytest

from grasp_bench.bench.testing.contract import contract_observation


@pytest.fixture
def contract_box_as_dataset(monkeypatch) -> None:
    """`bench latency` reads the contract box instead of the dataset's first `id` object, for
    tests about the command rather than the data."""
    from grasp_bench.bench.runner import objects

    class _Obj:
        object_id, observation = "box", contract_observation()

    class _Manifest:
        mesh_root = "."

        def files(self, split):
            return ["box.h5"]

    monkeypatch.setattr(objects, "load_bench_object", lambda *a, **k: _Obj())
    monkeypatch.setattr("grasp_bench.bench.data.load_manifest", lambda data: _Manifest())
    monkeypatch.setattr("grasp_bench.bench.data.read_grasp_file", lambda *a, **k: None)
