"""Entry-point registry: built-ins, third-party plugins, duplicate and unknown names."""

import os
import subprocess
import sys

import pytest

from grasp_bench.bench.core import registry
from grasp_bench.bench.testing.contract import run_contract
from grasp_bench.bench.core.errors import DuplicateMethodError, UnknownMethodError


def test_builtin_reference_methods_are_registered():
    entries = registry.discover()
    assert {"oracle", "prior"} <= set(entries)
    assert entries["oracle"].distribution == "grasp-bench"
    assert registry.load_class("prior").name == "prior"


def test_every_entry_name_matches_its_class_name():
    for name, entry in registry.discover().items():
        assert entry.load().name == name


def test_unknown_name_lists_known_and_suggests_closest():
    with pytest.raises(UnknownMethodError) as info:
        registry.get("orcale")
    message = str(info.value)
    assert "Did you mean 'oracle'?" in message and "prior" in message


def test_unknown_name_without_close_match():
    with pytest.raises(UnknownMethodError) as info:
        registry.get("zzzzzz")
    assert "Did you mean" not in str(info.value)


def test_third_party_plugin_is_discovered_and_passes_the_contract(plugin_path):
    entry = registry.get("towards-centroid")
    assert entry.distribution == "gb_fake"
    run_contract("towards-centroid")


def test_two_distributions_claiming_one_name(plugin_path, plugin_factory, tmp_path):
    plugin_factory(tmp_path / "other", "gb_other", "gb_other_method", "towards-centroid")
    with pytest.raises(DuplicateMethodError) as info:
        registry.discover()
    assert "gb_fake" in str(info.value) and "gb_other" in str(info.value)


def test_entry_point_that_is_not_a_sampler(plugin_factory, tmp_path):
    root = plugin_factory(tmp_path / "bad", "gb_bad", "gb_bad_method", "bad-method")
    (root / "gb_bad-0.1.dist-info" / "entry_points.txt").write_text(
        "[grasp_bench.methods]\nbad-method = gb_bad_method:np\n"
    )
    with pytest.raises(TypeError, match="not a GraspSampler"):
        registry.load_class("bad-method")


def test_cli_lists_the_plugin_in_a_fresh_process(plugin_path):
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(plugin_path), os.environ.get("PYTHONPATH", "")])}
    out = subprocess.run(
        [sys.executable, "-m", "grasp_bench.bench", "methods"],
        env=env, capture_output=True, text=True, check=True,
    ).stdout
    row = next(line for line in out.splitlines() if line.startswith("towards-centroid"))
    assert "gb_fake" in row and " 4 " in row and "not needed" in row


def test_variants_run_only_when_asked_for():
    """The default method set leaves GraspMF's ablations out; `all` or their names bring them."""
    variants = [n for n in registry.names() if registry.load_class(n).variant_of is not None]
    assert {"graspmf-gs", "graspmf-nosdf", "graspmf-nosched", "graspmf-plain"} <= set(variants)
    for name in variants:
        assert registry.load_class(name).variant_of in registry.names()
    default = {entry.name for entry, _, _ in registry.runnable(None)[0]}
    found, skipped = registry.runnable((registry.ALL,))
    everything = {entry.name for entry, _, _ in found}
    assert default.isdisjoint(variants) and {"graspmf", "prior", "oracle"} <= default
    # `all` adds every variant that has its checkpoint; the others are named as left out.
    assert everything | set(skipped) == default | set(variants) and set(skipped) <= set(variants)
    assert everything.isdisjoint(skipped)
    assert [entry.name for entry, _, _ in registry.runnable(("graspmf-gs",))[0]] == ["graspmf-gs"]
