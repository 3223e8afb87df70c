"""Where a run happened: CPU, cores and library versions (for reports and benchmarks)."""

from __future__ import annotations

import os
import platform
import sys

__all__ = ["machine"]


def machine() -> dict:
    """CPU model, core count, Python, numpy and numba versions, numba threads, BLAS threads.

    Returns
    -------
    dict
        Keys ``cpu``, ``cores``, ``python``, ``numpy``, ``numba``, ``numba_threads``,
        ``OPENBLAS_NUM_THREADS`` (what benchmarks print; committed reports carry none of it).
    """
    import numba
    import numpy as np

    cpu = platform.processor() or platform.machine()
    try:
        with open("/proc/cpuinfo") as fh:
            for line in fh:
                if line.startswith("model name"):
                    cpu = line.split(":", 1)[1].strip()
                    break
    except OSError:
        pass
    return {
        "cpu": cpu,
        "cores": os.cpu_count(),
        "python": sys.version.split()[0],
        "numpy": np.__version__,
        "numba": numba.__version__,
        "numba_threads": numba.config.NUMBA_NUM_THREADS,
        "OPENBLAS_NUM_THREADS": os.environ.get("OPENBLAS_NUM_THREADS"),
    }
