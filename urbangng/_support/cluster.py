"""The Dask cluster that batches and tiled runs work on: a scheduler's address, the current client, or a LocalCluster.

urbangng scales out on ``dask.distributed`` (the ``dask`` extra:
``pip install "urbangng[dask]"``). :func:`cluster` is the one place that
opens a client, so that every face connects the same way and a scheduler that
does not answer is one clear error:

- ``scheduler="tcp://host:8786"``: that cluster (its workers need urbangng,
  the same version, and the input files at the same paths);
- otherwise the client already open in this process (a notebook's
  ``Client()``), if there is one;
- otherwise a ``LocalCluster`` of ``workers`` processes (default: one per
  core), one thread each, which share the machine's memory equally: a worker
  that outgrows its share is restarted by its nanny, and the task it ran is
  tried again on another worker once (``retries``), then reported.
"""

from __future__ import annotations

import contextlib
import logging
import os
from collections.abc import Iterator
from typing import Any

from urbangng._errors import ClusterError, ParameterError, missing_extra
from urbangng._support.validation import check_integer, env_seconds

__all__ = ["CONNECT_TIMEOUT", "TaskRunner", "cluster", "connect_timeout", "require_dask", "where_to_run"]

log = logging.getLogger(__name__)

#: Seconds to wait for a scheduler to answer (``URBANGNG_CONNECT_TIMEOUT`` overrides it).
CONNECT_TIMEOUT = 10.0


def connect_timeout() -> float:
    """Seconds to wait for a scheduler: ``URBANGNG_CONNECT_TIMEOUT``, or :data:`CONNECT_TIMEOUT`."""
    return env_seconds("URBANGNG_CONNECT_TIMEOUT", CONNECT_TIMEOUT, high=3600)


def require_dask(what: str) -> None:
    """Raise a ParameterError naming the extra when dask.distributed or dask-geopandas is missing."""
    try:
        import dask_geopandas  # noqa: F401
        import distributed  # noqa: F401
    except ImportError as exc:
        raise missing_extra(what, "dask", "Dask", str(exc)) from None


def _current_client() -> Any:
    """The client this process has open (a notebook's ``Client()``), or None."""
    from distributed import get_client

    try:
        return get_client()
    except ValueError:
        return None


@contextlib.contextmanager
def cluster(scheduler: str | None = None, *, workers: int | None = None, retries: int = 1,
            what: str = "the run") -> Iterator[Any]:
    """A ``distributed.Client``, open for the ``with`` block, closed after it (a cluster it started is shut down).

    Parameters
    ----------
    scheduler : str, optional
        A scheduler's address (``tcp://10.0.0.5:8786``). Without it: the
        current client of this process, or a new LocalCluster.
    workers : int, optional
        Worker processes of the LocalCluster (default: one per core). Not
        with ``scheduler``.
    retries : int, default 1
        LocalCluster: how many times a task whose worker died (killed, or
        over its memory share) is tried again before it is reported. A
        running scheduler keeps its own setting
        (``distributed.scheduler.allowed-failures``, 3 by default).
    what : str
        What runs, for the error messages.

    Raises
    ------
    ClusterError
        When the scheduler does not answer within :data:`CONNECT_TIMEOUT`
        seconds, or the LocalCluster cannot start.
    """
    require_dask(what)
    import dask
    from distributed import Client, LocalCluster

    if workers is not None:
        check_integer("workers", workers, low=1, what="a whole number of at least 1")
    if scheduler is not None:
        if workers is not None:
            raise ParameterError(f"workers={workers} starts a LocalCluster, and scheduler={scheduler!r} names a "
                                 "running one: give one of them")
        timeout = connect_timeout()
        try:
            client = Client(scheduler, timeout=f"{timeout}s")
        except (OSError, ValueError, TypeError) as exc:
            raise ClusterError(f"the Dask scheduler {scheduler!r} does not answer ({exc}); start it (dask "
                               "scheduler), check the address, or drop --scheduler to run on this machine") from None
        with client:
            yield client
        return
    if workers is None:
        current = _current_client()
        if current is not None:
            yield current
            return
    n = workers or os.cpu_count() or 1
    try:
        with dask.config.set({"distributed.scheduler.allowed-failures": retries}):
            # "auto": the memory this process may use (its cgroup's limit, if lower), shared by the workers.
            local = LocalCluster(n_workers=n, threads_per_worker=1, processes=True, memory_limit="auto",
                                 dashboard_address=":0",
                                 # The workers' own log (a task's traceback) only where urbangng's debugging
                                 # log is shown (-v): a case's failure is one line of its outcome.
                                 silence_logs=logging.ERROR if log.isEnabledFor(logging.DEBUG) else logging.CRITICAL)
    except (OSError, RuntimeError) as exc:
        raise ClusterError(f"could not start a LocalCluster of {n} workers ({exc}); a script that starts one must "
                           "run its work under if __name__ == '__main__': (its workers import it)") from None
    with local, Client(local) as client:
        log.info("started a LocalCluster of %d workers", n)
        yield client


class TaskRunner:
    """Runs tasks on a Dask client, or in this process (``client=None``), always returning in submission order."""

    def __init__(self, client: Any) -> None:
        self.client = client

    def put(self, value: Any) -> Any:
        """``value`` where a task will run (scattered to a worker, or itself)."""
        return value if self.client is None else self.client.scatter(value)

    def share(self, value: Any) -> Any:
        """``value`` on every worker, for every task (scattered to each once, or itself)."""
        return value if self.client is None else self.client.scatter(value, broadcast=True)

    def keep(self, function: Any, calls: list[tuple]) -> list[Any]:
        """Run ``function`` on each call and leave the results where they ran (futures; the values without Dask).

        A later :meth:`map` over them runs where they are held, so that a
        tile's points never travel to this process. A worker lost on the way
        has its results computed again by Dask from the same call (up to its
        ``distributed.scheduler.allowed-failures`` times).
        """
        if self.client is None:
            return [function(*args) for args in calls]
        return [self.client.submit(function, *args, pure=False) for args in calls]

    def map(self, function: Any, calls: list[tuple], bar: Any = None) -> list[Any]:
        if self.client is None:
            out = []
            for args in calls:
                out.append(function(*args))
                if bar is not None:
                    bar.update(1)
            return out
        from distributed import KilledWorker, as_completed

        futures = [self.client.submit(function, *args, pure=False) for args in calls]
        try:
            for _ in as_completed(futures):
                if bar is not None:
                    bar.update(1)
            return self.client.gather(futures)
        except KilledWorker as exc:
            raise ClusterError(f"a worker died each time it ran {exc.args[0] if exc.args else 'a tile'} (killed, or "
                               "over its memory share): give the workers more memory, or use more tiles") from None


def where_to_run(scheduler: str | None, workers: int | None) -> Any:
    """The cluster to run tiles on, or none (``workers=0``: in this process, and inside a Dask task)."""
    import contextlib

    if workers == 0 or _in_a_worker():
        # Inside a Dask task (a batch's case): its worker's thread would wait for tiles no thread is left to run.
        return contextlib.nullcontext(None)
    return cluster(scheduler, workers=workers, what="a tiled run")


def _in_a_worker() -> bool:
    from distributed import get_worker

    try:
        get_worker()
    except ValueError:
        return False
    return True
