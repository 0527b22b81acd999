"""`grasp-bench bench memorisation / endpoint / tolerance / encoder / labels / train-step`: every bad argument
(a zero or negative count, an unknown method or split, a missing checkpoint or dataset) stops
before any work with exit status 2 and one error line naming the argument."""

from __future__ import annotations

import pytest

from grasp_bench.bench import cli

MISSING = "/nonexistent/grasp-bench-test"

PARSER = [  # refused by argparse: `usage: ...` and one `error: argument --X: ...` line
    (["memorisation", "graspmf", "--samples", "0"], "argument --samples: must be an integer >= 1, got 0"),
    (["memorisation", "graspmf", "--grasps", "-1"], "argument --grasps: must be an integer >= 1, got -1"),
    (["memorisation", "graspmf", "--T", "0"], "argument --T: must be an integer >= 1, got 0"),
    (["memorisation", "graspmf", "--threads", "0"], "argument --threads: must be an integer >= 1, got 0"),
    (["endpoint", "--objects", "0"], "argument --objects: must be a positive integer, got 0"),
    (["endpoint", "--threads", "-2"], "argument --threads: must be a positive integer, got -2"),
    (["tolerance", "--objects", "0"], "argument --objects: must be an integer >= 1, got 0"),
    (["tolerance", "--grasps", "-3"], "argument --grasps: must be an integer >= 1, got -3"),
    (["tolerance", "--workers", "0"], "argument --workers: must be an integer >= 1, got 0"),
    (["encoder", "--points", "0"], "argument --points: must be a positive integer, got 0"),
    (["encoder", "--batch", "0"], "argument --batch: must be a positive integer, got 0"),
    (["encoder", "--repeats", "-1"], "argument --repeats: must be a positive integer, got -1"),
    (["encoder", "--threads", "0"], "argument --threads: must be a positive integer, got 0"),
    (["labels", "--workers", "0"], "argument --workers: must be an integer >= 1, got 0"),
    (["labels", "--workers", "two"], "argument --workers: expected an integer, got 'two'"),
]

COMMAND = [  # refused by the command before it loads, samples or simulates anything
    (["memorisation", "nosuch"], "unknown method 'nosuch'. Known methods: "),
    (["memorisation", "oracle"], "'oracle' is not a learned method; nothing to memorise"),
    (["memorisation", "graspmf", "--checkpoint", f"{MISSING}.pt"], f"{MISSING}.pt: no such checkpoint file"),
    (["memorisation", "graspmf", "--data", MISSING], f"{MISSING}/manifest.json: manifest not found"),
    (["memorisation", "graspmf", "--objects", "nosuch"], "--objects 'nosuch' names 0 train objects with positives"),
    (["endpoint", "--method", "nosuch"], "unknown method 'nosuch'"),
    (["endpoint", "--method", "se3dif"], "--method must be one of graspmf and its variants, got 'se3dif'"),
    (["endpoint", "--checkpoint", f"{MISSING}.pt"], f"{MISSING}.pt: no such checkpoint file"),
    (["endpoint", "--split", "nosuch"], "has no split 'nosuch' (it has id, ood, real, train)"),
    (["endpoint", "--times", "2"], "--times must be numbers in [0, 1], got '2'"),
    (["tolerance", "--split", "nosuch"], "no split 'nosuch' (splits: id, ood, real, train)"),
    (["tolerance", "--data", MISSING], f"{MISSING}/manifest.json: manifest not found"),
    (["tolerance", "--levels", "abc"], "bad level 'abc': expected CM:DEG, e.g. 1:5"),
    (["tolerance", "--levels=-1:2"], "pose errors must be finite and >= 0"),
    (["labels", "--split", "nosuch"], "no split 'nosuch' (splits: id, ood, real, train)"),
    (["labels", "--data", MISSING], f"{MISSING}/manifest.json: manifest not found"),
    (["latency", "--kernels", "pinned"], "--kernels pinned times under the numerics pin, which this process runs"),
    (["train-step", "nosuch"], "unknown method 'nosuch'"),
    (["train-step", "oracle"], "method 'oracle' has no trainer (it needs no weights)"),
    (["train-step", "vsigd", "--warmup", "-1"], "--warmup and --data-workers must be >= 0"),
    (["train-step", "vsigd", "--kernels", "pinned"], "--kernels pinned times the steps under the numerics pin"),
]


@pytest.mark.parametrize(("argv", "message"), PARSER, ids=[" ".join(a) for a, _ in PARSER])
def test_a_bad_count_is_refused_when_the_arguments_are_parsed(argv, message, capsys):
    with pytest.raises(SystemExit) as exit_:
        cli.main(["bench", *argv])
    assert exit_.value.code == 2
    out, err = capsys.readouterr()
    assert out == "" and err.startswith("usage: grasp-bench bench ")
    assert err.strip().splitlines()[-1] == f"grasp-bench bench {argv[0]}: error: {message}"


@pytest.mark.parametrize(("argv", "message"), COMMAND, ids=[" ".join(a) for a, _ in COMMAND])
def test_a_bad_name_or_file_is_one_line_before_any_work(argv, message, capsys):
    assert cli.main(["bench", *argv]) == 2
    out, err = capsys.readouterr()
    assert err.count("\n") == 1 and err.startswith("grasp-bench: error: ") and message in err, err
    assert out == ""
