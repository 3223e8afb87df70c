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

import contextlib
import logging
import math
import re
import socket
import threading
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


#: Top-level loggers of dask.distributed and its event loop, kept quiet while a :class:`DaskExecutor` runs.
_DASK_LOGGERS = ("distributed", "tornado")


class _DropDask(logging.Filter):
    def filter(self, record: logging.LogRecord) -> bool:
        return record.name.split(".", 1)[0] not in _DASK_LOGGERS


@contextlib.contextmanager
def _quiet_dask_logs():
    """Drop the log records of dask.distributed while the block runs (restored after).

    distributed logs a lost scheduler as ERROR records with whole tracebacks (from its event-loop
    thread, while it retries) before the failure reaches the caller; the executor turns that failure
    into one RuntimeError, so the records only repeat it.  Each existing distributed/tornado logger
    is disabled, and a filter on the handlers they reach (and on logging's last-resort handler)
    drops records of loggers created meanwhile.
    """
    manager = logging.Logger.manager
    names = {*_DASK_LOGGERS, *(n for n in list(manager.loggerDict) if n.split(".", 1)[0] in _DASK_LOGGERS)}
    loggers = [logging.getLogger(n) for n in sorted(names)]
    disabled = [lg for lg in loggers if not lg.disabled]
    handlers = {h for lg in (logging.getLogger(), *loggers) for h in lg.handlers}
    if logging.lastResort is not None:
        handlers.add(logging.lastResort)
    drop = _DropDask()
    for lg in disabled:
        lg.disabled = True
    for h in handlers:
        h.addFilter(drop)
    try:
        yield
    finally:
        for h in handlers:
            h.removeFilter(drop)
        for lg in disabled:
            lg.disabled = False


_ADDRESS = re.compile(r"^(tcp|tls|ws|wss)://(\[[0-9a-fA-F:]+\]|[A-Za-z0-9_.-]+):(\d{1,5})$")


class DaskExecutor(Executor):
    """Send the chunks to an existing Dask cluster (``dask.distributed``).

    Every wait is bounded, and every failure is one :class:`RuntimeError` (or ``ValueError`` for
    a malformed address) naming the scheduler, never a hang:

    * the address must read ``tcp://host:port`` (or ``tls://``, ``ws://``, ``wss://``, or a
      ``LocalCluster``'s ``inproc://`` address in this process);
    * connecting: ``timeout`` seconds for the scheduler to answer (a TCP port is first probed
      for the Dask handshake, so a port that accepts but does not speak Dask fails in time too);
    * running: when no chunk finishes for ``timeout`` seconds and the cluster has no worker
      left, the study stops ("no Dask worker for N s"); a scheduler that goes away ends it at once.

    Parameters
    ----------
    address : str
        Scheduler address, e.g. ``"tcp://10.0.0.1:8786"`` (or a ``LocalCluster``'s
        ``scheduler_address``).
    timeout : float
        Seconds [s] to wait for the connection, and for a worker when none is left (> 0).
    logs : bool
        Let dask.distributed's own log records through while :meth:`map` runs (default False:
        they are dropped, since a failure reaches the caller as the one error above; a lost
        scheduler otherwise logs whole tracebacks first).  ``--debug`` of the commands sets it.
    """

    name = "dask"

    def __init__(self, address: str, timeout: float = 30.0, logs: bool = False) -> None:
        self.logs = bool(logs)
        if isinstance(address, str) and address.startswith("inproc://"):  # a LocalCluster in this process
            self.address, self.timeout = address, float(timeout)
            return
        if not isinstance(address, str) or not _ADDRESS.match(address):
            raise ValueError(
                f"{address!r} is not a Dask scheduler address; use tcp://host:port (e.g. tcp://10.0.0.1:8786)"
            )
        port = int(_ADDRESS.match(address).group(3))
        if not 0 < port < 65536:
            raise ValueError(f"{address!r}: the port must be in 1..65535")
        if not (math.isfinite(timeout) and timeout > 0):
            raise ValueError(f"timeout must be finite and > 0 s, got {timeout!r}")
        self.address = address
        self.timeout = float(timeout)

    def _probe(self) -> None:
        """For tcp://: the scheduler must accept and send its handshake within the timeout."""
        m = _ADDRESS.match(self.address)
        if m is None or m.group(1) != "tcp":
            return
        host, port = m.group(2).strip("[]"), int(m.group(3))
        try:
            with socket.create_connection((host, port), timeout=self.timeout) as sock:
                sock.settimeout(self.timeout)
                if not sock.recv(1):
                    raise RuntimeError(f"the Dask scheduler at {self.address} closed the connection at once")
        except TimeoutError:
            raise RuntimeError(
                f"{self.address} accepts connections but sent no Dask handshake within {self.timeout:g} s "
                "(is it a Dask scheduler?)"
            ) from None
        except OSError as exc:
            raise RuntimeError(f"cannot reach the Dask scheduler at {self.address} ({exc.strerror or exc})") from None

    def _connect(self):
        from distributed import Client

        self._probe()
        box: dict[str, Any] = {}

        def connect() -> None:
            try:
                box["client"] = Client(self.address, timeout=self.timeout, set_as_default=False)
            except BaseException as exc:  # handed to the caller's thread
                box["error"] = exc

        thread = threading.Thread(target=connect, daemon=True)
        thread.start()
        thread.join(self.timeout + 5.0)
        if thread.is_alive():
            raise RuntimeError(f"no answer from the Dask scheduler at {self.address} within {self.timeout:g} s")
        if "error" in box:
            err = box["error"]
            raise RuntimeError(f"cannot connect to the Dask scheduler at {self.address}: {err}") from None
        return box["client"]

    def map(self, fn, items, progress=None):
        try:
            import distributed
        except ImportError as exc:  # pragma: no cover - depends on the environment
            raise ImportError(f"DaskExecutor needs the dask extra; install it {install_hint('dask')}") from exc
        with contextlib.nullcontext() if self.logs else _quiet_dask_logs():
            return self._map(distributed, fn, items, progress)

    def _map(self, distributed, fn, items, progress):
        t0 = time.perf_counter()
        client = self._connect()
        try:
            futures = client.map(fn, list(items), pure=False)
            out: list[Any] = []
            idle_since = time.perf_counter()
            for fut in futures:  # in order; each wait is bounded
                while True:
                    try:
                        out.append(fut.result(timeout=min(self.timeout, 5.0)))
                        break
                    except TimeoutError:
                        if client.scheduler_info().get("workers"):
                            idle_since = time.perf_counter()  # workers are busy: keep waiting
                        elif time.perf_counter() - idle_since >= self.timeout:
                            raise RuntimeError(
                                f"no Dask worker at {self.address} for {self.timeout:g} s; {len(futures) - len(out)} "
                                f"of {len(futures)} chunks did not run (start workers: dask worker {self.address})"
                            ) from None
                idle_since = time.perf_counter()
                if progress is not None:
                    progress(len(out), len(futures))
        except (RuntimeError, ImportError):
            raise
        except (OSError, distributed.comm.core.CommClosedError, distributed.client.FutureCancelledError) as exc:
            raise RuntimeError(f"lost the Dask scheduler at {self.address} ({type(exc).__name__})") from None
        finally:
            with contextlib.suppress(Exception):
                client.close(timeout=min(self.timeout, 5.0))
        self.last_wall_time = time.perf_counter() - t0
        return out

    def describe(self) -> str:
        return f"dask ({self.address})"
