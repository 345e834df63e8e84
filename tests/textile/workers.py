"""Finding and killing the unit worker processes of a process, as the out-of-memory killer would."""

from __future__ import annotations

import os
import signal
import time
from pathlib import Path

CLK_TCK = os.sysconf("SC_CLK_TCK")


def _children(pid: int) -> list[int]:
    try:
        return [int(p) for p in Path(f"/proc/{pid}/task/{pid}/children").read_text().split()]
    except OSError:
        return []


def worker_pids(root: int) -> list[int]:
    """The processes that ``root``'s fork server forked (its unit workers)."""
    out = []
    for child in _children(root):
        try:
            if b"multiprocessing.forkserver" in Path(f"/proc/{child}/cmdline").read_bytes():
                out += _children(child)
        except OSError:
            pass
    return out


def cpu_seconds(pid: int) -> float:
    """User + system CPU time of ``pid`` so far (0 once it is gone)."""
    try:
        fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    except OSError:
        return 0.0
    return (int(fields[11]) + int(fields[12])) / CLK_TCK


def kill_a_busy_worker(root: int, cpu: float = 0.1, timeout: float = 300.0) -> int | None:
    """SIGKILL the first worker of ``root`` seen to spend ``cpu`` seconds (it is making a unit).

    Returns its pid, or None if none did within ``timeout`` seconds.
    """
    seen: dict[int, float] = {}
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        for pid in worker_pids(root):
            used = cpu_seconds(pid)
            if pid not in seen:
                seen[pid] = used
            elif used - seen[pid] >= cpu:
                os.kill(pid, signal.SIGKILL)
                return pid
        time.sleep(0.01)
    return None
