"""Method-declared commands (`grasp_bench.commands` entry points): GraspMF's are found, and a
malformed, duplicate or clashing declaration is a one-line error."""

from __future__ import annotations

from importlib import metadata

import pytest

from grasp_bench.bench.core import extensions
from grasp_bench.bench.cli import main
from grasp_bench.bench.cli.extend import method_targets
from grasp_bench.bench.core.errors import GraspBenchError
from grasp_bench.bench.core.extensions import CommandExtension


def _noop(*_):
    return 0


def _entry_points(monkeypatch, declared: dict[str, object]) -> None:
    """Make `declared` (entry-point name -> loaded value) the only extensions installed."""
    class _EP:
        def __init__(self, name, value):
            self.name, self.value, self._loaded = name, f"pkg.{name}:COMMANDS", value

        def load(self):
            return self._loaded

    points = [_EP(name, value) for name, value in declared.items()]
    monkeypatch.setattr(extensions.metadata, "entry_points",
                        lambda group: points if group == extensions.GROUP else [])


def test_graspmf_declares_the_seam_toy_and_the_encoder_bench():
    assert list(extensions.command_extensions("toy")) == ["seam"]
    assert "encoder" in extensions.command_extensions("bench")
    names = {ep.name for ep in metadata.entry_points(group=extensions.GROUP)}
    assert "graspmf" in names


def test_a_method_command_runs_through_the_cli(monkeypatch, capsys):
    ran = []
    ext = CommandExtension("toy", "tiny", "a tiny toy", lambda p: p.add_argument("--k", type=int),
                           lambda args: ran.append(args.k) or 0)
    _entry_points(monkeypatch, {"mine": (ext,)})
    assert main(["toy", "tiny", "--k", "3"]) == 0 and ran == [3]


@pytest.mark.parametrize(
    ("declared", "message"),
    [
        ({"a": ("not an extension",)}, "not a sequence of CommandExtension"),
        ({"a": (CommandExtension("sweep", "x", "", _noop, _noop),)}, "takes no extensions"),
        ({"a": (CommandExtension("toy", "x", "one", _noop, _noop),),
          "b": (CommandExtension("toy", "x", "two", _noop, _noop),)}, "declared twice"),
    ],
)
def test_bad_declarations_are_errors(monkeypatch, declared, message):
    _entry_points(monkeypatch, declared)
    with pytest.raises(GraspBenchError, match=message):
        extensions.command_extensions("toy")


def test_a_method_cannot_replace_a_built_in_bench_target(monkeypatch, capsys):
    _entry_points(monkeypatch, {"a": (CommandExtension("bench", "sim", "mine", _noop, _noop),)})
    with pytest.raises(GraspBenchError, match="built in"):
        method_targets("bench", {"sim": None})
