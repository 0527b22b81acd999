"""Is the machine busy while latency is timed? Other processes' CPU use over the timing window.

On a 2-core machine with one core taken by another process, the encoder timed at 995 ms with 2
torch threads and 74 ms with 1: a latency figure means little without knowing what else ran.
`LoadMonitor` counts the CPU time the whole machine spent busy (`/proc/stat`) minus the time this
process used (`time.process_time`, every thread), over a short idle look just before timing plus
the timing itself: what is left is other processes' load, in cores. Worker processes of this
sweep count as others, as they should. Where `/proc/stat` is missing, the 1-minute load average
stands in (coarser: it lags and includes this process).
"""

from __future__ import annotations

import os
import time
from collections.abc import Callable
from dataclasses import dataclass

__all__ = ["LoadReading", "LoadMonitor", "machine_cores", "is_busy", "busy_warning"]

BUSY_TOLERANCE_CORES = 0.25  # others + timing threads may exceed the cores by this much
PRE_LOOK_S = 0.1  # the idle look before timing starts


@dataclass(frozen=True)
class LoadReading:
    """Other processes' CPU use while timing.

    Attributes:
        others: cores' worth of CPU used by other processes (1.0 = one core fully busy), or None
            when it could not be read.
        cores: the machine's cores the reading is against.
        source: "/proc/stat" or "loadavg".
    """

    others: float | None
    cores: int
    source: str


def machine_cores() -> int:
    """Cores this process may run on (its affinity mask where the OS has one)."""
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # not Linux
        return os.cpu_count() or 1


def _proc_stat() -> tuple[float, int] | None:
    """(seconds of busy CPU summed over the machine's cores, number of cores), or None."""
    try:
        with open("/proc/stat") as f:
            lines = f.read().splitlines()
    except OSError:
        return None
    fields = [float(v) for v in lines[0].split()[1:]]
    idle = fields[3] + (fields[4] if len(fields) > 4 else 0.0)  # idle + iowait
    guest = sum(fields[8:10])  # guest time is already counted in user and nice
    cores = sum(1 for line in lines[1:] if line.startswith("cpu"))
    return (sum(fields) - idle - guest) / os.sysconf("SC_CLK_TCK"), max(cores, 1)


class LoadMonitor:
    """Context manager: `reading` is set on exit to other processes' load over the block.

    Args:
        pre_look_s: sleep this long on entry, so that a short timing still gets a reading
            worth having (nothing of this process runs meanwhile).
        read_stat: injectable `/proc/stat` reader (tests), returns (busy seconds, cores) or None.
    """

    def __init__(self, pre_look_s: float = PRE_LOOK_S,
                 read_stat: Callable[[], tuple[float, int] | None] = _proc_stat) -> None:
        self.pre_look_s, self._read_stat = pre_look_s, read_stat
        self.reading: LoadReading | None = None

    def __enter__(self) -> LoadMonitor:
        self._start = (self._read_stat(), time.process_time(), time.perf_counter())
        if self.pre_look_s > 0:
            time.sleep(self.pre_look_s)
        return self

    def __exit__(self, *exc: object) -> None:
        (stat0, own0, wall0), stat1 = self._start, self._read_stat()
        own, wall = time.process_time() - own0, time.perf_counter() - wall0
        if stat0 is not None and stat1 is not None and wall > 0:
            others = max(0.0, (stat1[0] - stat0[0] - own) / wall)
            self.reading = LoadReading(round(others, 2), stat1[1], "/proc/stat")
            return
        try:
            self.reading = LoadReading(round(max(0.0, os.getloadavg()[0] - own / max(wall, 1e-9)), 2),
                                       machine_cores(), "loadavg")
        except OSError:
            self.reading = LoadReading(None, machine_cores(), "none")


def is_busy(reading: LoadReading | None, threads: int) -> bool:
    """Whether other processes left fewer free cores than the `threads` being timed need.

    One core in use by others while one thread is timed on two cores is not busy; 1.7 cores in
    use is. An unknown reading is not called busy (there is nothing to say).
    """
    if reading is None or reading.others is None:
        return False
    return reading.others + threads > reading.cores + BUSY_TOLERANCE_CORES


def busy_warning(reading: LoadReading, threads: int, what: str = "") -> str:
    """The one warning line printed when `is_busy(reading, threads)`."""
    timed = f" ({what})" if what else ""
    return (f"warning: the machine is busy (other processes' load {reading.others:.1f} on "
            f"{reading.cores} cores, timing with {threads} torch thread{'s' if threads != 1 else ''})"
            f"; latency figures may be inflated{timed}")
