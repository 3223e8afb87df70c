"""Where the chunks of a study run: in this process (all cores), or on a Dask cluster.

A study is cut into chunks (a few thousand 10 s runs each, one batched ``simulate`` call per
chunk); an :class:`Executor` maps a picklable function over the chunks and returns the
results in order.  :class:`LocalExecutor` (default) runs them one after the other in this
process, each on all cores (numba ``prange`` above 256 vehicles); :class:`DaskExecutor`
sends them to an existing ``dask.distributed`` scheduler so that a study can outgrow one
machine (the ``dask`` extra, see :func:`flatctl.extras.install_hint`).

The arithmetic per vehicle does not depend on the batch, so the same chunks give the same
numbers bit for bit wherever they run.

Running a cluster: ``dask scheduler`` on one machine, then on each worker machine
``dask worker tcp://SCHEDULER:8786 --nworkers 1 --nthreads 1`` (one worker process per machine:
numba already uses every core of it); pass ``--dask tcp://SCHEDULER:8786`` to
``flatctl poles study``.
"""

from __future__ import annotations

import time
from abc import ABC, abstractmethod
from collections.abc import Callable, Sequence
from typing import Any

from ..extras import install_hint

__all__ = ["DaskExecutor", "Executor", "LocalExecutor"]

Progress = Callable[[int, int], None]


class Executor(ABC):
    """Maps a function over chunks; results in the order of the chunks."""

    name: str = "executor"

    @abstractmethod
    def map(self, fn: Callable[[Any], Any], items: Sequence[Any], progress: Progress | None = None) -> list[Any]:
        """``[fn(item) for item in items]``, possibly elsewhere; ``progress(done, total)`` after each."""

    def describe(self) -> str:
        return self.name


class LocalExecutor(Executor):
    """Run the chunks one after the other in this process (each chunk on all cores)."""

    name = "local"

    def map(self, fn, items, progress=None):
        out = []
        for k, item in enumerate(items):
            out.append(fn(item))
            if progress is not None:
                progress(k + 1, len(items))
        return out

    def describe(self) -> str:
        import numba

        return f"local (this process, numba {numba.config.NUMBA_NUM_THREADS} threads)"


class DaskExecutor(Executor):
    """Send the chunks to an existing Dask cluster (``dask.distributed``).

    Parameters
    ----------
    address : str
        Scheduler address, e.g. ``"tcp://10.0.0.1:8786"`` (or a ``LocalCluster``'s
        ``scheduler_address``).
    timeout : float
        Seconds to wait for the connection.
    """

    name = "dask"

    def __init__(self, address: str, timeout: float = 30.0) -> None:
        if not isinstance(address, str) or not address:
            raise ValueError(f"DaskExecutor: address must be a scheduler address like tcp://host:8786, got {address!r}")
        self.address = address
        self.timeout = float(timeout)

    def map(self, fn, items, progress=None):
        try:
            from distributed import Client
        except ImportError as exc:  # pragma: no cover - depends on the environment
            raise ImportError(f"DaskExecutor needs the dask extra; install it {install_hint('dask')}") from exc
        t0 = time.perf_counter()
        with Client(self.address, timeout=self.timeout, set_as_default=False) as client:
            futures = client.map(fn, list(items), pure=False)
            out: list[Any] = []
            for fut in futures:  # all are running; collect in order
                out.append(fut.result())
                if progress is not None:
                    progress(len(out), len(futures))
        self.last_wall_time = time.perf_counter() - t0
        return out

    def describe(self) -> str:
        return f"dask ({self.address})"
