"""The `grasp-bench` command line: help, the methods table, one-line errors."""

import errno
import warnings

import pytest

from grasp_bench.bench import cli
from grasp_bench.bench.cli import methods_cmd
from grasp_bench.bench.core.errors import GraspBenchError


def test_help_lists_methods_subcommand(capsys):
    with pytest.raises(SystemExit) as info:
        cli.main(["--help"])
    assert info.value.code == 0
    assert "methods" in capsys.readouterr().out


def test_no_subcommand_prints_help_and_fails(capsys):
    assert cli.main([]) == 2
    assert "usage: grasp-bench" in capsys.readouterr().out


def test_methods_table(capsys):
    assert cli.main(["methods"]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert lines[0].split()[:3] == ["name", "distribution", "native"]
    oracle = next(line for line in lines if line.startswith("oracle"))
    assert "grasp-bench" in oracle and "not needed" in oracle


def test_user_errors_are_one_line_without_traceback(monkeypatch, capsys):
    def boom(args):
        raise GraspBenchError("the file x.h5 has no key 'grasps/transforms'")

    monkeypatch.setattr(methods_cmd, "run", boom)
    assert cli.main(["methods"]) == 2
    err = capsys.readouterr().err
    assert err == "grasp-bench: error: the file x.h5 has no key 'grasps/transforms'\n"


def test_unexpected_errors_are_one_line_unless_debug(monkeypatch, capsys):
    def boom(args):
        raise RuntimeError("kaput")

    monkeypatch.setattr(methods_cmd, "run", boom)
    assert cli.main(["methods"]) == 1
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "RuntimeError: kaput" in err and "--debug" in err
    with pytest.raises(RuntimeError):
        cli.main(["--debug", "methods"])


def test_warnings_are_one_line_unless_debug(monkeypatch, capsys):
    def warns(args):
        warnings.warn("no val split; the curve uses train objects", UserWarning, stacklevel=1)
        return 0
    monkeypatch.setattr(methods_cmd, "run", warns)
    assert cli.main(["methods"]) == 0
    assert capsys.readouterr().err == "grasp-bench: warning: no val split; the curve uses train objects\n"
    with pytest.warns(UserWarning, match="no val split"):  # --debug: Python's own handling
        assert cli.main(["--debug", "methods"]) == 0
    assert "grasp-bench: warning" not in capsys.readouterr().err


def test_an_os_error_no_command_explained_names_the_file_and_the_reason(monkeypatch, capsys):
    def full_disk(args):
        raise OSError(errno.ENOSPC, "No space left on device", "runs/x/report.md")

    monkeypatch.setattr(methods_cmd, "run", full_disk)
    assert cli.main(["methods"]) == 1
    err = capsys.readouterr().err
    assert err.startswith("grasp-bench: error: runs/x/report.md: No space left on device") and "OSError" not in err
    assert err.count("\n") == 1


def test_help_imports_neither_the_simulator_nor_torch():
    import subprocess
    import sys

    code = ("import sys\nfrom grasp_bench.bench.cli import main\ntry:\n    main(['--help'])\nexcept SystemExit:\n"
            "    pass\nprint(sorted(m for m in ('grasp_bench.sim', 'torch', 'trimesh') if m in sys.modules))")  # fmt: skip
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert out.strip().splitlines()[-1] == "[]"


def test_each_command_registers_with_its_summary():
    for name, (_, summary) in cli.COMMANDS.items():
        parser = cli.build_parser([name])
        (action,) = [a for a in parser._actions if a.dest == "command"]
        registered = {c.dest: c.help for c in action._choices_actions}
        assert registered[name] == summary, name
        assert set(registered) == set(cli.COMMANDS)
