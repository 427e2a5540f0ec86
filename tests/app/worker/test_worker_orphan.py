"""A worker started by `vbt serve` does not outlive it, even when serve is killed with -9."""

import os
import signal
import time

from tests.conftest import start_server


def alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    with open(f"/proc/{pid}/stat") as f:
        return f.read().split()[2] != "Z"


def test_worker_stops_when_serve_is_killed(tmp_path):
    server = start_server(tmp_path)
    log = (tmp_path / "serve.log").read_text()
    worker_pid = int(log.split("worker         pid ")[1].split()[0])
    assert alive(worker_pid)
    server.process.send_signal(signal.SIGKILL)
    server.process.wait()
    deadline = time.monotonic() + 30
    while alive(worker_pid) and time.monotonic() < deadline:
        time.sleep(0.2)
    assert not alive(worker_pid), "the worker outlived vbt serve"
