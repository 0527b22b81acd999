"""One CLI vocabulary: `--grasps N` counts sampled grasps wherever it appears, a file of poses is
`--poses FILE`, fixed choices are argparse `choices=`, and the old spellings of renamed options
still parse for one release, each with a one-line deprecation warning."""

from __future__ import annotations

import argparse
from pathlib import Path

import pytest

from grasp_bench.bench import cli
from grasp_bench.bench.core.renamed_options import deprecation_message


def _parsers(parser: argparse.ArgumentParser, path: tuple[str, ...] = ()):
    """(command path, parser) for `parser` and every sub-parser below it."""
    yield path, parser
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            for name, sub in action.choices.items():
                yield from _parsers(sub, (*path, name))


def _visible_options() -> dict[tuple[str, ...], dict[str, argparse.Action]]:
    """command path -> {option string: action} of every option `--help` shows."""
    out = {}
    for path, parser in _parsers(cli.build_parser()):
        out[path] = {s: a for a in parser._actions if a.help is not argparse.SUPPRESS for s in a.option_strings}
    return out


def test_grasps_always_counts_grasps():
    commands = {path: options["--grasps"] for path, options in _visible_options().items() if "--grasps" in options}
    assert {("sweep",), ("predict",), ("bench", "sim"), ("bench", "latency"), ("bench", "tolerance"),
            ("bench", "memorisation"), ("bench", "endpoint")} <= set(commands)  # fmt: skip
    for path, action in commands.items():
        assert action.type not in (Path, str) and "grasps" in action.help, path


def test_no_command_shows_an_old_spelling():
    for path, options in _visible_options().items():
        assert not {"--n", "--positives"} & set(options), path
        assert "--grasps" not in options or path != ("evaluate",)


@pytest.mark.parametrize(("argv", "old", "new", "dest", "value"), [
    (["predict", "--method", "prior", "--cloud", "c.npy", "--n", "7"], "--n", "--grasps", "grasps", 7),
    (["evaluate", "--mesh", "m.obj", "--grasps", "g.npy"], "--grasps", "--poses", "poses", Path("g.npy")),
    (["bench", "sim", "--n", "3"], "--n", "--grasps", "grasps", 3),
    (["bench", "endpoint", "--positives", "5"], "--positives", "--grasps", "grasps", 5),
])  # fmt: skip
def test_an_old_spelling_parses_with_one_warning_line(capsys, argv, old, new, dest, value):
    args = cli.build_parser(argv).parse_args(argv)
    assert getattr(args, dest) == value
    err = capsys.readouterr().err
    assert err == f"grasp-bench: warning: {deprecation_message(old, new)}\n"


def test_the_new_spelling_parses_silently_and_defaults_stand(capsys):
    argv = ["predict", "--method", "prior", "--cloud", "c.npy"]
    assert cli.build_parser(argv).parse_args(argv).grasps == 100
    argv = ["evaluate", "--mesh", "m.obj", "--poses", "g.npy"]
    assert cli.build_parser(argv).parse_args(argv).poses == Path("g.npy")
    assert capsys.readouterr().err == ""


@pytest.mark.parametrize("argv", [
    ["train", "graspmf", "--observation", "sideways"],
    ["sweep", "--observation", "sideways"],
    ["sweep", "--orientation", "upright"],
])  # fmt: skip
def test_fixed_choices_are_checked_by_argparse(capsys, argv):
    with pytest.raises(SystemExit) as stop:
        cli.build_parser(argv).parse_args(argv)
    assert stop.value.code == 2 and "invalid choice" in capsys.readouterr().err
