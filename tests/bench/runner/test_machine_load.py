"""Latency that can be trusted: pinned torch threads, and the busy-machine reading and verdict."""

import pytest
import torch

from grasp_bench.bench.runner import metrics
from grasp_bench.bench.runner.machine_load import LoadMonitor, LoadReading, busy_warning, is_busy


@pytest.mark.parametrize("others, cores, threads, busy", [
    (0.0, 2, 1, False), (1.0, 2, 1, False),  # one core taken, one left for the one timed thread
    (1.7, 2, 1, True), (1.0, 2, 2, True),    # the case: 2 threads, one core busy
    (0.2, 2, 2, False), (6.0, 8, 1, False), (7.5, 8, 1, True), (None, 2, 1, False),
])  # fmt: skip
def test_busy_when_others_leave_fewer_free_cores_than_the_timed_threads(others, cores, threads, busy):
    assert is_busy(LoadReading(others, cores, "test"), threads) is busy


def test_the_monitor_reads_other_processes_load_net_of_this_process(fake_load):
    with LoadMonitor(pre_look_s=0.2, read_stat=fake_load(1.5)) as monitor:  # long: robust to descheduling
        sum(i * i for i in range(300_000))  # this process's own work must not count
    assert monitor.reading.source == "/proc/stat" and monitor.reading.cores == 2
    assert monitor.reading.others == pytest.approx(1.5, abs=0.05)
    with LoadMonitor(pre_look_s=0, read_stat=lambda: None) as monitor:  # no /proc/stat
        pass
    assert monitor.reading.source in {"loadavg", "none"}


def test_the_real_monitor_gives_a_reading_on_linux():
    with LoadMonitor(pre_look_s=0.05) as monitor:
        pass
    assert monitor.reading.others is not None and monitor.reading.others >= 0


def test_warning_line():
    line = busy_warning(LoadReading(1.74, 2, "/proc/stat"), 1, "graspmf T=1")
    assert line == ("warning: the machine is busy (other processes' load 1.7 on 2 cores, timing with 1 "
                    "torch thread); latency figures may be inflated (graspmf T=1)")
    assert "\n" not in line


def test_timing_pins_the_threads_restores_them_and_flags_a_busy_machine(monkeypatch, fake_load):
    before = torch.get_num_threads()
    seen = []
    monkeypatch.setattr(metrics, "LoadMonitor", lambda: LoadMonitor(pre_look_s=0.2, read_stat=fake_load(1.9)))
    stats = metrics.measure_latency(lambda: seen.append(torch.get_num_threads()), warmup=1, repeats=2, threads=1)
    assert seen == [1, 1, 1] and stats.torch_threads == 1 and torch.get_num_threads() == before
    assert stats.busy and stats.other_load == pytest.approx(1.9, abs=0.1)
    monkeypatch.setattr(metrics, "LoadMonitor", lambda: LoadMonitor(pre_look_s=0.03, read_stat=fake_load(0.3)))
    assert not metrics.measure_latency(lambda: None, warmup=0, repeats=1, threads=1).busy
    unpinned = metrics.measure_latency(lambda: None, warmup=0, repeats=1)  # as before: no reading
    assert unpinned.load is None and not unpinned.busy
