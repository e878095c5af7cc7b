"""Where independent tasks run: in this process, in local worker processes, or on a Dask cluster.

Callers map a pure, picklable function over a list of tasks and get the results back in task order, so
what a command prints never depends on where, or in which order, its tasks ran: every task carries its
own seeds. `--jobs N` is the local case; `--cluster local:N` starts a Dask `LocalCluster` of N worker
processes for the command and stops it after; `--cluster tcp://HOST:PORT` uses a running `dask scheduler`.
Only this module imports dask (`pip install 'idipsc[cluster]'`). On a cluster, tasks travel in batches
(BATCHES_PER_WORKER per worker), so the scheduler's few milliseconds a task are spread over many.

Faults: a task whose worker dies is run again on another worker, RETRIES times at most (its seeds make the
rerun give the same result); a scheduler that cannot be reached within CONNECT_TIMEOUT_S, or is lost
mid-run, is a ClusterError naming its address (exit 2); workers running another idipsc are refused.
"""

from __future__ import annotations

import importlib
import logging
import math
import multiprocessing
from collections.abc import Callable, Sequence
from concurrent.futures import CancelledError, ProcessPoolExecutor, as_completed
from dataclasses import dataclass
from types import TracebackType
from typing import Any, Generic, Literal, TypeVar

T = TypeVar("T")
R = TypeVar("R")
Progress = Callable[[int, int], None]

CONNECT_TIMEOUT_S = 5.0  # a scheduler that has not answered by then is not there
# Tasks travel to a cluster in batches, this many per worker alive: a task costs the scheduler a few ms,
# a door trial 0.1 s, and a batch of many keeps that share small while leaving enough batches for a worker
# that finishes early (or one that dies, whose batch is rerun) not to wait for the others.
BATCHES_PER_WORKER = 4
RETRIES = 3  # reruns of a task whose worker died (its seeds make each rerun the same task)
SILENCE_TIMEOUT_S = 30.0  # no word from the scheduler for this long: it is lost


class ClusterError(Exception):
    """A cluster that cannot be reached, was lost mid-run, or runs workers of another idipsc (exit 2)."""


class Workers:
    """Runs `fn` over tasks, the results in task order. A context manager: `close` stops what it started."""

    description = "this process"

    def alive(self) -> int:
        """How many workers are running tasks now."""
        return 1

    def map(self, fn: Callable[[T], R], tasks: Sequence[T], progress: Progress | None = None) -> list[R]:
        out: list[R] = []
        for i, task in enumerate(tasks):
            out.append(fn(task))
            if progress:
                progress(i + 1, len(tasks))
        return out

    def close(self) -> None:
        pass

    def __enter__(self) -> Workers:
        return self

    def __exit__(self, kind: type[BaseException] | None, exc: BaseException | None,
                 tb: TracebackType | None) -> None:
        self.close()


class Processes(Workers):
    """`jobs` local processes, started per map (spawn: clean workers with no inherited simulator state)."""

    def __init__(self, jobs: int, method: Literal["spawn", "fork"] = "spawn") -> None:
        self.jobs, self.method = jobs, method
        self.description = f"{jobs} local processes"

    def alive(self) -> int:
        return self.jobs

    def map(self, fn: Callable[[T], R], tasks: Sequence[T], progress: Progress | None = None) -> list[R]:
        if self.jobs <= 1 or len(tasks) <= 1:
            return super().map(fn, tasks, progress)
        out: list[Any] = [None] * len(tasks)
        ctx = multiprocessing.get_context(self.method)
        with ProcessPoolExecutor(max_workers=min(self.jobs, len(tasks)), mp_context=ctx) as pool:
            futures = {pool.submit(fn, task): i for i, task in enumerate(tasks)}
            for done, fut in enumerate(as_completed(futures), start=1):
                out[futures[fut]] = fut.result()
                if progress:
                    progress(done, len(tasks))
        return out


def _version() -> str:
    from importlib.metadata import version

    return version("idipsc")


class Dask(Workers):
    """A Dask cluster: one the command started (`local:N`) or a running scheduler's."""

    def __init__(self, address: str) -> None:
        try:  # typed as Any: dask is optional, and its API is not typed
            dask: Any = importlib.import_module("dask")
            self._dd: Any = importlib.import_module("distributed")
        except ImportError as exc:
            raise ClusterError("--cluster needs Dask: pip install 'idipsc[cluster]'") from exc
        dask.config.set({"distributed.comm.timeouts.connect": f"{CONNECT_TIMEOUT_S}s",
                         "distributed.scheduler.allowed-failures": RETRIES,
                         "distributed.comm.timeouts.tcp": f"{SILENCE_TIMEOUT_S}s"})
        self.address = address
        self._cluster: Any = None
        self.client: Any = None
        # Dask logs its own faults with tracebacks; idipsc says what went wrong in one line instead.
        for name in ["distributed", *logging.root.manager.loggerDict]:  # each has a level of its own
            if name.split(".")[0] == "distributed":
                logging.getLogger(name).setLevel(logging.CRITICAL)
        try:
            if address.startswith("local:"):
                n = _local_size(address)
                self._cluster = self._dd.LocalCluster(n_workers=n, threads_per_worker=1, processes=True,
                                             dashboard_address=None, silence_logs=logging.ERROR)
                self.client = self._dd.Client(self._cluster, timeout=CONNECT_TIMEOUT_S)
            else:
                self.client = self._dd.Client(address, timeout=CONNECT_TIMEOUT_S)
        except (OSError, TimeoutError) as exc:
            self.close()
            raise ClusterError(f"cannot reach the Dask scheduler at {address}: {_first_line(exc)}") from exc
        self._check_versions()
        self.description = f"Dask cluster {address}"

    def _check_versions(self) -> None:
        mine = _version()
        theirs = self.client.run(_version)
        other = sorted(f"{w} runs idipsc {v}" for w, v in theirs.items() if v != mine)
        if other:
            self.close()
            raise ClusterError(f"the workers of {self.address} must run idipsc {mine}: {'; '.join(other)}")

    def alive(self) -> int:
        return len(self.client.scheduler_info().get("workers", {}))

    def batch_size(self, tasks: int) -> int:
        """Tasks per batch: BATCHES_PER_WORKER batches for each worker alive."""
        return max(1, math.ceil(tasks / (BATCHES_PER_WORKER * max(1, self.alive()))))

    def map(self, fn: Callable[[T], R], tasks: Sequence[T], progress: Progress | None = None) -> list[R]:
        if not tasks:
            return []
        per = self.batch_size(len(tasks))
        batches = [list(tasks[i : i + per]) for i in range(0, len(tasks), per)]
        futures = self.client.map(_Batch(fn), batches, pure=False, retries=RETRIES)
        size = {f.key: len(b) for f, b in zip(futures, batches, strict=True)}
        try:
            done = 0
            for fut in self._dd.as_completed(futures):
                done += size[fut.key]
                if progress:
                    progress(done, len(tasks))
            return [r for batch in self.client.gather(futures) for r in batch]
        except (OSError, TimeoutError, CancelledError) as exc:  # cancelled: the scheduler went away
            raise ClusterError(f"lost the Dask scheduler at {self.address}: {_first_line(exc)}") from exc
        except BaseException:
            self.client.cancel(futures)  # Ctrl-C: nothing is left running for a result no one will read
            raise

    def close(self) -> None:
        client, self.client = self.client, None
        if client is not None:
            client.close()
        if self._cluster is not None:
            self._cluster.close()
            self._cluster = None


@dataclass(frozen=True)
class _Batch(Generic[T, R]):
    """`fn` over a batch of tasks, in order: what one cluster task runs (picklable when `fn` is)."""

    fn: Callable[[T], R]

    def __call__(self, batch: Sequence[T]) -> list[R]:
        return [self.fn(t) for t in batch]


def _first_line(exc: BaseException) -> str:
    text = str(exc).strip()
    return text.splitlines()[0] if text else type(exc).__name__


def _local_size(address: str) -> int:
    text = address.removeprefix("local:")
    if not text.isdigit() or int(text) < 1:
        raise ClusterError(f"--cluster {address}: local:N needs a worker count N ≥ 1, e.g. local:4")
    return int(text)


def workers(jobs: int = 1, cluster: str | None = None, *, method: Literal["spawn", "fork"] = "spawn") -> Workers:
    """The workers a command asked for: a cluster if `cluster` is given, else `jobs` local processes."""
    if cluster is not None:
        return Dask(cluster)
    return Processes(jobs, method) if jobs > 1 else Workers()


__all__ = ["BATCHES_PER_WORKER", "CONNECT_TIMEOUT_S", "RETRIES", "ClusterError", "Dask", "Processes", "Workers",
           "workers"]
