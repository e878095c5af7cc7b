"""`--cluster` on real Dask processes: a `dask scheduler` and `dask worker`s on 127.0.0.1, started here.

Same bytes as `--jobs 1`, with a worker killed mid-run too (its tasks are rerun elsewhere); a scheduler that
is not there is exit 2 within 10 s, naming its address.
"""

from __future__ import annotations

import itertools
import json
import os
import signal
import subprocess
import sys
import time
from collections.abc import Iterator
from pathlib import Path

import pytest

pytest.importorskip("distributed")

pytestmark = pytest.mark.cluster

ROOT = Path(__file__).resolve().parents[1]
NICE = ROOT / "examples" / "nice.asp"
DASK = str(Path(sys.executable).with_name("dask"))
IDIPSC = [sys.executable, "-c", "from idipsc.cli import main; main()"]


class Cluster:
    def __init__(self, address: str, scheduler: subprocess.Popen[bytes], workers: list[subprocess.Popen[bytes]]
                 ) -> None:
        self.address, self.scheduler, self.workers = address, scheduler, workers


def _wait_for_workers(address: str, n: int) -> None:
    from distributed import Client

    with Client(address, timeout=20) as client:
        client.wait_for_workers(n, timeout=60)


def _wait_for_tasks(address: str) -> None:
    """Until the scheduler has given some worker a task (the command is past loading and connecting)."""
    from distributed import Client

    with Client(address, timeout=20) as watcher:
        began = time.monotonic()
        while not any(watcher.processing().values()) and time.monotonic() - began < 60:
            time.sleep(0.05)


@pytest.fixture()
def cluster(tmp_path: Path) -> Iterator[Cluster]:
    info = tmp_path / "scheduler.json"
    quiet = {"stdout": subprocess.DEVNULL, "stderr": subprocess.DEVNULL}
    scheduler = subprocess.Popen([DASK, "scheduler", "--host", "127.0.0.1", "--port", "0", "--no-dashboard",
                                  "--scheduler-file", str(info)], **quiet)  # type: ignore[call-overload]
    procs = [scheduler]
    try:
        began = time.monotonic()
        while not info.exists() and time.monotonic() - began < 30:
            time.sleep(0.1)
        address = json.loads(info.read_text())["address"]
        workers = [subprocess.Popen([DASK, "worker", address, "--nworkers", "1", "--nthreads", "1",
                                     "--no-dashboard", "--host", "127.0.0.1"], **quiet)  # type: ignore[call-overload]
                   for _ in range(2)]
        procs += workers
        _wait_for_workers(address, 2)
        yield Cluster(address, scheduler, workers)
    finally:
        for p in reversed(procs):
            if p.poll() is None:
                p.terminate()
        for p in procs:
            try:
                p.wait(timeout=20)
            except subprocess.TimeoutExpired:
                p.kill()


def _eval(out: Path, *extra: str, trials: int = 8) -> subprocess.Popen[str]:
    return subprocess.Popen([*IDIPSC, "eval", str(NICE), "door", "--scenario", "door", "--trials", str(trials),
                             "-o", str(out), *extra], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


def _finish(proc: subprocess.Popen[str]) -> None:
    _, err = proc.communicate(timeout=600)
    assert proc.returncode == 0, err


def test_a_cluster_gives_the_bytes_of_one_process(cluster: Cluster, tmp_path: Path) -> None:
    alone, spread, local = tmp_path / "alone.json", tmp_path / "spread.json", tmp_path / "local.json"
    _finish(_eval(alone, "--jobs", "1"))
    _finish(_eval(spread, "--cluster", cluster.address))
    _finish(_eval(local, "--cluster", "local:2"))
    assert alone.read_bytes() == spread.read_bytes() == local.read_bytes()


def test_record_on_a_cluster_writes_the_bytes_of_one_process(cluster: Cluster, tmp_path: Path) -> None:
    """Episodes are independent tasks (each its trial's scenario and generators); the policy to correct
    travels to the workers as its emitted Python."""
    outs = []
    for name, extra in (("alone", ("--jobs", "1")), ("spread", ("--cluster", cluster.address))):
        out = tmp_path / f"{name}.mcap"
        done = subprocess.run([*IDIPSC, "record", "--oracle", "door", "--episodes", "3", "--seed", "3",
                               "--correct", str(NICE), "-o", str(out), *extra], capture_output=True, text=True,
                              timeout=600)
        assert done.returncode == 0, done.stderr
        outs.append(out.read_bytes())
    assert outs[0] == outs[1]


def test_an_experiment_on_a_local_cluster_writes_the_files_of_one_process(tmp_path: Path) -> None:
    """`experiment door --cluster local:2`: demonstrations, corrections and trials on Dask workers, the
    learning here; every file it writes (page, JSON, policies, figure) is byte for byte that of `--jobs 1`."""
    runs = {}
    for name, extra in (("alone", ("--jobs", "1")), ("local", ("--cluster", "local:2"))):
        out = tmp_path / name
        done = subprocess.run([*IDIPSC, "experiment", "door", "--quick", "--seed", "1", "--out", str(out), *extra],
                              capture_output=True, text=True, timeout=1800)
        assert done.returncode == 0, done.stderr
        # the JSON names each policy by its path, which holds the --out directory
        runs[name] = {p.relative_to(out): p.read_bytes().replace(str(out).encode(), b"OUT")
                      for p in sorted(out.rglob("*")) if p.is_file()}
    assert runs["alone"].keys() == runs["local"].keys() and len(runs["alone"]) == 7
    assert runs["alone"] == runs["local"]


def test_a_worker_killed_mid_run_changes_nothing(cluster: Cluster, tmp_path: Path) -> None:
    alone, spread = tmp_path / "alone.json", tmp_path / "spread.json"
    _finish(_eval(alone, "--jobs", "2", trials=80))
    proc = _eval(spread, "--cluster", cluster.address, trials=80)
    _wait_for_tasks(cluster.address)  # the worker dies with trials of its own in hand
    assert proc.poll() is None, "the run ended before the worker was killed: the test tests nothing"
    os.kill(cluster.workers[0].pid, signal.SIGKILL)
    _finish(proc)
    assert alone.read_bytes() == spread.read_bytes()


def test_a_scheduler_lost_mid_run_is_exit_2_not_a_hang(cluster: Cluster, tmp_path: Path) -> None:
    out = tmp_path / "lost.json"
    proc = _eval(out, "--cluster", cluster.address, trials=80)
    _wait_for_tasks(cluster.address)
    assert proc.poll() is None, "the run ended before the scheduler was lost: the test tests nothing"
    cluster.scheduler.kill()
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 2, err
    assert f"lost the Dask scheduler at {cluster.address}" in err and "Traceback" not in err
    assert not out.exists()


def test_an_unreachable_scheduler_is_exit_2_naming_it(tmp_path: Path) -> None:
    began = time.monotonic()
    done = subprocess.run([*IDIPSC, "eval", str(NICE), "--trials", "2", "--cluster", "tcp://127.0.0.1:9"],
                          capture_output=True, text=True, timeout=60, check=False)
    assert done.returncode == 2, done.stderr
    assert "tcp://127.0.0.1:9" in done.stderr and "Traceback" not in done.stderr
    assert time.monotonic() - began < 10


def test_progress_counts_the_workers_of_a_cluster_as_they_die(cluster: Cluster) -> None:
    from idipsc.cli.progress import ALIVE_REFRESH_S, _alive_counter
    from idipsc.parallel import Dask

    with Dask(cluster.address) as w:
        alive = _alive_counter(w)
        assert alive() == 2
        cluster.workers[0].send_signal(signal.SIGKILL)
        cluster.workers[0].wait(timeout=20)
        began = time.monotonic()
        while alive() != 1 and time.monotonic() - began < 30:
            time.sleep(ALIVE_REFRESH_S)
        assert alive() == 1


def test_tasks_travel_in_batches_and_come_back_in_order(cluster: Cluster) -> None:
    from idipsc.parallel import BATCHES_PER_WORKER, Dask

    seen: list[tuple[int, int]] = []
    with Dask(cluster.address) as w:
        per = w.batch_size(100)
        assert per == -(-100 // (BATCHES_PER_WORKER * 2))  # two workers alive
        # a builtin: the workers cannot import this test module
        assert w.map(abs, [-x for x in range(100)], lambda done, total: seen.append((done, total))) == list(range(100))
    assert len(seen) == -(-100 // per)  # one report per batch …
    assert seen[-1] == (100, 100) and all(a[0] < b[0] for a, b in itertools.pairwise(seen))  # … counting tasks
