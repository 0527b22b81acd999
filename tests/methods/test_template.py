"""The method template: written against `grasp_bench.methods.api` alone, and not registered
(a copy registers itself). The contract and the training contract run over it in
tests/bench/testing/test_contract.py and tests/methods/test_method_layer.py."""

from __future__ import annotations

import ast
from pathlib import Path

from grasp_bench.bench.core import registry
from grasp_bench.methods import api
from grasp_bench.methods.template.sampler import TemplateSampler

TEMPLATE = Path(__file__).resolve().parents[2] / "methods" / "template"


def _imports(path: Path) -> set[str]:
    found = set()
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
        if isinstance(node, ast.ImportFrom) and node.module:
            found.add(node.module)
        elif isinstance(node, ast.Import):
            found |= {a.name for a in node.names}
    return found


def test_the_template_imports_grasp_bench_only_through_the_author_module():
    files = sorted(TEMPLATE.glob("*.py"))
    assert {f.name for f in files} == {"__init__.py", "config.py", "model.py", "loss.py", "sampler.py"}
    for path in files:
        ours = {m for m in _imports(path) if m.startswith("grasp_bench")}
        assert all(m == "grasp_bench.methods.api" or m.startswith("grasp_bench.methods.template.")
                   for m in ours), (path.name, ours)


def test_the_author_module_exports_what_a_method_needs():
    assert {"GraspSampler", "TorchSampler", "ObjectObservation", "run_contract",
            "CONTRACT_CHECKS", "SerialisableConfig", "TrainOptions"} <= set(api.__all__)
    assert all(hasattr(api, name) for name in api.__all__)


def test_the_template_is_not_registered_until_copied():
    assert TemplateSampler.name not in registry.names()
    assert TemplateSampler.is_trainable() and TemplateSampler.needs_checkpoint
