"""Where the cases run: a local process pool (default) or a Dask distributed cluster.

Both take chunks of case ids and yield each chunk's rows as soon as it finishes, with
at most ``window`` chunks in flight (so 10^6 cases never sit in memory as futures).
Which worker runs which case, and in which order, does not change any row: every case
draws its inputs from (seed, case id) and runs alone (dock_tools.campaign.cases).

Dask rather than Ray: ``distributed`` is pure Python (a 1 MB wheel, 2.5 MB with dask,
plus small pure or manylinux dependencies), starts a LocalCluster in about a second
on this machine and connects to any cluster by address (``--scheduler
tcp://host:8786``, a ``dask scheduler`` / ``dask worker`` pair, dask-jobqueue,
Kubernetes); Ray's wheel alone is 79 MB with a native raylet and GCS server, more
than the job needs.
"""

from __future__ import annotations

import concurrent.futures as cf
import multiprocessing as mp
from collections.abc import Callable, Iterable, Iterator
from typing import Any

Rows = list[dict[str, Any]]
Task = Callable[[dict[str, Any], list[int]], Rows]


def _warm() -> None:
    """Load the compiled kernels once per worker (numba's on-disk cache)."""
    import dock_sim.docking_experiment  # noqa: F401
    import dock_sim.simulation  # noqa: F401


def echo(raw: dict[str, Any], case_ids: list[int]) -> Rows:
    """A task that does no work: what an engine costs per task (benchmarks)."""
    return [{"case_id": c} for c in case_ids]


class LocalEngine:
    """A pool of ``workers`` processes on this machine (spawned, each single-threaded)."""

    name = "local"

    def __init__(self, workers: int = 2) -> None:
        if workers < 1:
            raise ValueError("workers must be at least 1")
        self.workers = workers
        self._pool = cf.ProcessPoolExecutor(
            max_workers=workers, mp_context=mp.get_context("spawn"), initializer=_warm
        )

    def map(
        self, fn: Task, raw: dict[str, Any], chunks: Iterable[list[int]], window: int | None = None
    ) -> Iterator[Rows]:
        window = window or 4 * self.workers
        it = iter(chunks)
        pending: set[cf.Future] = set()
        for chunk in it:
            pending.add(self._pool.submit(fn, raw, chunk))
            if len(pending) >= window:
                break
        while pending:
            done, pending = cf.wait(pending, return_when=cf.FIRST_COMPLETED)
            for fut in done:
                yield fut.result()
                nxt = next(it, None)
                if nxt is not None:
                    pending.add(self._pool.submit(fn, raw, nxt))

    def close(self) -> None:
        self._pool.shutdown(wait=True, cancel_futures=True)

    def describe(self) -> str:
        return f"local process pool, {self.workers} workers"


#: How long ``--scheduler ADDRESS`` may take to answer as a Dask scheduler [s]: a
#: scheduler on a LAN answers in milliseconds, one just starting in about a second.
CONNECT_TIMEOUT_S = 5.0


def connect(address: str, timeout: float = CONNECT_TIMEOUT_S) -> Any:
    """A ``distributed.Client`` of the scheduler at ``address``, or TimeoutError (one line
    naming the address) within ``timeout`` seconds when nothing listens there or what
    listens does not answer as a Dask scheduler. The Client's own ``timeout`` bounds the
    TCP connect only: a listener that accepts and never speaks held it for minutes, so
    the scheduler is asked who it is first (its ``identity``) under a deadline."""
    from distributed import Client

    _ask_identity(address, timeout)
    try:
        return Client(address, timeout=f"{timeout}s")
    except (OSError, TimeoutError) as err:
        raise TimeoutError(f"no Dask scheduler answered at {address}: {_first_line(err)}") from None


def _first_line(err: BaseException) -> str:
    return str(err).splitlines()[0] if str(err) else type(err).__name__


def _ask_identity(address: str, timeout: float) -> None:
    """Check within ``timeout`` seconds that a Dask scheduler answers at ``address``."""
    import asyncio

    from distributed.comm import connect as comm_connect

    async def ask() -> Any:
        comm = await comm_connect(address, timeout=timeout)
        try:
            await comm.write({"op": "identity", "reply": True})
            return await comm.read()
        finally:
            comm.abort()

    try:
        reply = asyncio.run(asyncio.wait_for(ask(), timeout))
    except TimeoutError:
        reply = None
        reason = f"nothing answered as a Dask scheduler within {timeout:g} s"
    except Exception as err:  # noqa: BLE001 (refused, reset, not msgpack: all mean "no scheduler")
        reply = None
        reason = f"{type(err).__name__}: {_first_line(err)}"
    else:
        reason = f"it answered as {reply.get('type') if isinstance(reply, dict) else reply!r}"
    if not (isinstance(reply, dict) and reply.get("type") == "Scheduler"):
        raise TimeoutError(f"no Dask scheduler answered at {address} ({reason})")


class DaskEngine:
    """A Dask distributed client: to ``address`` (a running scheduler) or, without
    one, to a LocalCluster of ``workers`` single-threaded worker processes."""

    name = "dask"

    def __init__(self, address: str | None = None, workers: int = 2) -> None:
        from distributed import Client, LocalCluster

        self._cluster = None
        if address is None:
            self._cluster = LocalCluster(
                n_workers=workers,
                threads_per_worker=1,
                processes=True,
                dashboard_address=None,
                silence_logs=40,
            )
            self.client = Client(self._cluster)
        else:
            self.client = connect(address)
        self.address = address
        self.client.run(_warm)
        self.workers = max(sum(self.client.nthreads().values()), 1)

    def map(
        self, fn: Task, raw: dict[str, Any], chunks: Iterable[list[int]], window: int | None = None
    ) -> Iterator[Rows]:
        from distributed import as_completed

        # each task crosses client, scheduler and worker: keep enough in flight to hide
        # those round trips (a few ms idle, far more on a loaded host)
        window = window or max(64, 16 * self.workers)
        it = iter(chunks)
        first = []
        for chunk in it:
            first.append(self.client.submit(fn, raw, chunk, pure=False))
            if len(first) >= window:
                break
        queue = as_completed(first)
        for fut in queue:
            rows = fut.result()
            fut.release()
            yield rows
            nxt = next(it, None)
            if nxt is not None:
                queue.add(self.client.submit(fn, raw, nxt, pure=False))

    def close(self) -> None:
        self.client.close()
        if self._cluster is not None:
            self._cluster.close()

    def describe(self) -> str:
        where = self.address or "LocalCluster"
        return f"dask distributed ({where}), {self.workers} worker threads"


def make_engine(
    engine: str = "local", workers: int = 2, scheduler: str | None = None
) -> LocalEngine | DaskEngine:
    """``local`` (process pool) or ``dask`` (``scheduler`` address, else LocalCluster)."""
    if scheduler is not None or engine == "dask":
        return DaskEngine(scheduler, workers)
    if engine != "local":
        raise ValueError(f"engine must be 'local' or 'dask', got {engine!r}")
    return LocalEngine(workers)
