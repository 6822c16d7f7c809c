"""A Dask cluster that goes away mid-sweep: a clear error after a bounded wait, the finished
rows kept for ``--resume`` (never a hang, never exit 2/3 with a distributed traceback).

An external scheduler and one worker without a nanny (``dask worker --no-nanny``: nothing
restarts it) run as subprocesses; ``workbench sweep --scheduler tcp://...`` runs against them;
the test kills the worker (or the scheduler) once the sweep has written its first rows.
``WORKBENCH_CLUSTER_WAIT_S=5`` shortens the wait for a lost cluster (default 60 s).
"""
from __future__ import annotations

import os
import pathlib
import signal
import socket
import subprocess
import sys
import threading
import time

import pytest

from .conftest import BIN, CLI_ENV, time_limit

#: the ``dask`` command of the dask package (a runtime dependency: every install has it)
DASK = pathlib.Path(sys.executable).with_name("dask")
ARM = "thesis-6.5-rotating-arm"
ENV = CLI_ENV | {"WORKBENCH_CLUSTER_WAIT_S": "5"}


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _start(*args: str, cwd: pathlib.Path) -> subprocess.Popen:
    return subprocess.Popen([str(DASK), *args], cwd=cwd, env=ENV, stdout=subprocess.DEVNULL,
                            stderr=subprocess.DEVNULL)


def _wait_for_rows(path: pathlib.Path, proc: subprocess.Popen, timeout: float) -> None:
    t0 = time.monotonic()
    while not path.exists():
        assert proc.poll() is None, "the sweep ended before the cluster was killed"
        assert time.monotonic() - t0 < timeout, "no rows written"
        time.sleep(0.2)


# the "worker" case once hung under load: a batch finished on the worker just before it was killed
# was fetched without a bound, and distributed waits for a recomputation no worker can do (the
# stand-in cluster tests below reproduce it); the fetches are bounded and a watchdog bounds any
# call into the cluster
@pytest.mark.parametrize("victim", ["worker", "scheduler"])
def test_a_lost_cluster_stops_the_sweep_with_exit_1_and_keeps_the_rows(tmp_path, victim):
    import pyarrow.parquet as pq

    port = _free_port()
    address = f"tcp://127.0.0.1:{port}"
    sched = _start("scheduler", "--port", str(port), "--no-dashboard", cwd=tmp_path)
    worker = None
    try:
        time.sleep(2)
        worker = _start("worker", address, "--no-nanny", "--nthreads", "1", "--no-dashboard", cwd=tmp_path)
        out = tmp_path / "r.parquet"
        sweep = subprocess.Popen([str(BIN), "sweep", ARM, "--grid", "k=90:100:30", "--task", "verify",
                                  "--scheduler", address, "-o", str(out), "-q"], cwd=tmp_path, env=ENV,
                                 stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        _wait_for_rows(out, sweep, timeout=300)   # the start-up on a loaded machine: not what is tested
        (worker if victim == "worker" else sched).send_signal(signal.SIGKILL)
        t_kill = time.monotonic()
        try:
            _, err = sweep.communicate(timeout=40)   # 5 s wait + client shutdown, never a hang
        except subprocess.TimeoutExpired:
            sweep.kill()
            pytest.fail(f"sweep still running 40 s after the {victim} was killed (hang)")
        assert sweep.returncode == 1, err[-2000:]
        lines = err.strip().splitlines()
        assert len(lines) == 1 and lines[0].startswith("error: scheduler:") and "--resume" in lines[0], err[-2000:]
        assert time.monotonic() - t_kill < 40
        rows = pq.read_table(out).num_rows
        assert 1 <= rows < 30                                    # the finished rows are kept
    finally:
        for p in (worker, sched):
            if p is not None and p.poll() is None:
                p.kill()
                p.wait(10)


@pytest.mark.slow   # ~70 s on a loaded 2-core machine: a scheduler, two workers, 12 verifications
def test_a_lost_worker_is_retried_and_the_sweep_completes(tmp_path):
    """One of two workers killed (SIGKILL, no nanny to restart it) once the sweep has written its
    first rows: the batches it held run again on the other worker, the sweep ends with exit 0 and
    every point has its row, none an error (what the lost worker held is not lost)."""
    import pyarrow.parquet as pq

    port = _free_port()
    address = f"tcp://127.0.0.1:{port}"
    sched = _start("scheduler", "--port", str(port), "--no-dashboard", cwd=tmp_path)
    workers: list[subprocess.Popen] = []
    try:
        time.sleep(2)
        workers = [_start("worker", address, "--no-nanny", "--nthreads", "1", "--no-dashboard", cwd=tmp_path)
                   for _ in range(2)]
        out = tmp_path / "r.parquet"
        n = 12
        sweep = subprocess.Popen([str(BIN), "sweep", ARM, "--grid", f"k=90:100:{n}", "--task", "verify",
                                  "--scheduler", address, "-o", str(out), "-q"], cwd=tmp_path,
                                 env=ENV, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        _wait_for_rows(out, sweep, timeout=120)
        rows_at_kill = pq.read_table(out).num_rows
        workers[0].send_signal(signal.SIGKILL)
        try:
            _, err = sweep.communicate(timeout=180)
        except subprocess.TimeoutExpired:
            sweep.kill()
            pytest.fail("sweep still running 180 s after one of its two workers was killed")
        assert sweep.returncode == 0, err[-2000:]
        table = pq.read_table(out)
        assert rows_at_kill < n and table.num_rows == n, (rows_at_kill, table.num_rows)
        verdicts = table.column("verdict").to_pylist()
        assert "error" not in verdicts, [e for e in table.column("error").to_pylist() if e]
        assert sorted(table.column("index").to_pylist()) == list(range(n))
    finally:
        for p in (*workers, sched):
            if p is not None and p.poll() is None:
                p.kill()
                p.wait(10)


# --- the sweep loop against a stand-in cluster: the blocking calls, deterministically ----------

class _FakeFuture:
    """A Dask future stand-in: ``finished`` at once; ``lose=True``: its worker dies while the
    result is fetched (the fetch blocks, the status turns ``lost``, as distributed does)."""

    def __init__(self, batch, lose):
        self.status, self.batch, self.lose = "finished", batch, lose

    def result(self, timeout=None):
        if self.lose:
            assert timeout is not None, "a result fetched without a bound (hangs while no worker is left)"
            time.sleep(min(timeout, 0.05))
            self.status = "lost"
            raise TimeoutError(f"timed out after {timeout} s.")
        return [(i, pid, p, {"verdict": "pass", "wall_time_s": 0.01}) for i, pid, p in self.batch]

    def exception(self, timeout=None):
        return None

    def release(self):
        pass


class _FakeClient:
    status = "running"

    def __init__(self, block_info=False):
        self.n_submitted, self.block_info, self.workers = 0, block_info, 1

    def scheduler_info(self, n_workers=-1):
        if self.block_info and self.n_submitted > 1:
            threading.Event().wait()         # a request the scheduler never answers
        return {"n_workers": self.workers, "workers": {}}

    def submit(self, fn, spec, task, task_fn, batch, *args, **kwargs):
        self.n_submitted += 1
        lose = self.n_submitted > 1
        if lose:
            self.workers = 0                 # the only worker is gone with the second batch
        return _FakeFuture(batch, lose)

    def cancel(self, futures):
        pass


class _FakeAsCompleted:
    def __init__(self):
        self.futures = []

    def add(self, fut):
        self.futures.append(fut)

    def is_empty(self):
        return not self.futures

    def next_batch(self, block=False):
        out, self.futures = self.futures, []
        return out


def _run_fake(monkeypatch, client):
    import distributed

    from workbench import errors, sweep

    monkeypatch.setattr(distributed, "as_completed", _FakeAsCompleted)
    monkeypatch.setenv("WORKBENCH_CLUSTER_WAIT_S", "0.5")
    rows = []
    todo = [(i, f"p{i}", {"k": float(i)}) for i in range(6)]
    t0 = time.monotonic()
    with time_limit(30, "the sweep loop"), pytest.raises(errors.ClusterLost) as info:
        sweep._run_distributed(client, None, "verify", None, todo, {}, 0, True, {}, 1, rows.extend, {})
    return info.value, rows, time.monotonic() - t0


def test_a_result_lost_with_its_worker_while_fetched_ends_as_cluster_lost(monkeypatch):
    """The race seen under load: a future is ``finished`` when the loop looks, its worker is
    killed before the result arrives; distributed then waits for a recomputation that no worker
    can do. The fetch is bounded and the lost cluster is ClusterLost after the cluster wait."""
    exc, rows, took = _run_fake(monkeypatch, _FakeClient())
    assert str(exc).startswith("scheduler:") and "--resume" in str(exc)
    assert [r[0] for r in rows] == [0]                   # the first batch's row was handed on
    assert took < 5.0                                    # wait 0.5 s + a few polls of 0.05 s


def test_a_cluster_call_that_never_returns_is_cut_by_the_watchdog(monkeypatch):
    """Whatever the main loop is blocked on (here the scheduler never answers a request), the
    watchdog raises ClusterLost after the cluster wait plus its grace."""
    from workbench import sweep

    monkeypatch.setattr(sweep, "_WATCHDOG_GRACE_S", 0.5)
    exc, rows, took = _run_fake(monkeypatch, _FakeClient(block_info=True))
    assert "does not answer" in str(exc) and "--resume" in str(exc)
    assert 1.0 <= took < 5.0                              # limit 0.5 + 0.5 s, polled every 0.2 s
    import signal as _signal
    assert _signal.getsignal(_signal.SIGUSR1) == _signal.SIG_DFL   # the handler is removed again
