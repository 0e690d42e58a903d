"""How many threads the numerics use: the one place that decides (issue #22).

The solver's phases are latency-bound. The eigen-extraction (:mod:`solvers.modes`) is
ARPACK's shift-invert Lanczos: per slice thousands of matrix-vector products on an
``n x ncv`` block (``n`` a few thousand, ``ncv`` about 80) around one compiled banded
solve (:mod:`solvers.banded`, single-threaded). Each BLAS call is too small to share:
a second OpenBLAS thread is woken and joined at every call, and when the other core is
busy every call waits for that thread to be scheduled. The nonlinear statics is a
sparse direct solve (SuperLU) with little BLAS in it; the interaction's time loop is
compiled and calls BLAS on small blocks.

Measured on the 2-core development machine (AMD EPYC, numpy's and scipy's OpenBLAS
0.3.23 with pthreads, Linux with autogroup scheduling, so ``nice`` only orders
processes of one session), the 2.2 km La-Ka example's modal solve (3049 modes below
30 Hz), with ``benchmarks/thread_load.py`` where it says so:

=========================================  ===============  ===============
modal solve [s]                            1 BLAS thread    2 BLAS threads
=========================================  ===============  ===============
idle (benchmark; others used 0.01 cores)   24.8             27.3
beside 1 busy process (benchmark)          25.6 (1.03x)     324.1 (11.9x)
beside 2 busy processes (benchmark)        29.5 (1.19x)     143.5 (5.3x)
beside a compile, a fuzzer and a solver    52               270
others using 1.0-1.7 cores; + 0, 1, 2      99, 85, 125      530, 822, 898
busy (benchmark)
=========================================  ===============  ===============

So every phase here runs with one BLAS thread, and parallelism comes from processes
(a sweep's cases, :func:`sweep_layout`), never more processes x threads than cores.
With one thread no OpenBLAS worker thread is woken, so none spins either (OpenBLAS's
pthreads workers poll for the next call a while before they sleep,
``OPENBLAS_THREAD_TIMEOUT``; OpenMP runtimes likewise unless
``OMP_WAIT_POLICY=PASSIVE``). The compiled loops (numba) use no ``parallel=True``:
numba's thread layer and ``NUMBA_NUM_THREADS`` play no part.

Overrides, in this order:

``CATENARY_THREADS=N``
    every phase uses N BLAS threads, and each process of a sweep N; the sweep then
    runs at most ``cores // N`` processes.
``OMP_NUM_THREADS``, ``OPENBLAS_NUM_THREADS``, ``MKL_NUM_THREADS``, ``BLIS_NUM_THREADS``
    when one of them is set (and ``CATENARY_THREADS`` is not) the libraries keep the
    count the user gave them; this module changes nothing.
"""

from __future__ import annotations

import contextlib
import logging
import math
import os
import threading
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

from catenary_io.errors import InputError, Problem

log = logging.getLogger(__name__)

ENV = "CATENARY_THREADS"
STANDARD_ENV = ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS",
                "BLIS_NUM_THREADS")
LATENCY_BOUND = 1  # BLAS threads of the solver's phases (measurements above)
MAX_THREADS = 4096  # a sanity bound on CATENARY_THREADS, far above any machine's cores

_lock = threading.Lock()
_open = 0  # blocks of limited() open; the first sets the limit, the last restores it
_limiter = None


def cores() -> int:
    """CPUs this process may run on: its affinity mask, and a cgroup v2 CPU quota
    (``cpu.max``) where one is set."""
    try:
        n = len(os.sched_getaffinity(0))
    except (AttributeError, OSError):
        n = os.cpu_count() or 1
    quota = _cgroup_quota()
    return max(1, min(n, quota) if quota else n)


def _cgroup_quota() -> int | None:
    try:
        quota, period = Path("/sys/fs/cgroup/cpu.max").read_text().split()[:2]
        return math.ceil(int(quota) / int(period)) if quota != "max" else None
    except (OSError, ValueError):
        return None


def user_threads() -> int | None:
    """``CATENARY_THREADS`` as a number of threads, or None when it is not set."""
    text = os.environ.get(ENV, "").strip()
    if not text:
        return None
    try:
        n = int(text)
    except ValueError:
        n = 0
    if not 1 <= n <= MAX_THREADS:
        raise InputError(Problem(f"'{text}': expected a whole number of threads from 1 to "
                                 f"{MAX_THREADS}", field=ENV))
    return n


def blas_threads() -> int | None:
    """BLAS threads for the solver's phases; None: leave the libraries as the user set
    them (a standard variable such as ``OMP_NUM_THREADS`` is set)."""
    n = user_threads()
    if n is not None:
        return n
    if any(os.environ.get(v, "").strip() for v in STANDARD_ENV):
        return None
    return LATENCY_BOUND


@contextlib.contextmanager
def limited() -> Iterator[int | None]:
    """Run the block with :func:`blas_threads` BLAS threads, restored when the last
    block open (in any thread) ends; nested blocks cost nothing. Yields the count, or
    None where the user's standard variables are kept."""
    n = blas_threads()
    if n is None:
        yield n
        return
    _enter(n)
    try:
        yield n
    finally:
        _leave()


def _enter(n: int) -> None:
    global _open, _limiter
    with _lock:
        if not _open:
            from threadpoolctl import threadpool_limits

            _limiter = threadpool_limits(limits=n, user_api="blas")
        _open += 1


def _leave() -> None:
    global _open, _limiter
    with _lock:
        _open -= 1
        if not _open:
            _limiter.restore_original_limits()
            _limiter = None


@dataclass(frozen=True)
class SweepLayout:
    """How a sweep runs here: ``workers`` processes of ``threads`` BLAS threads each."""

    workers: int
    threads: int


def sweep_layout(n_cases: int, workers: int | None = None) -> SweepLayout:
    """Processes and threads per process for ``n_cases`` independent cases, never more
    than the cores together: more processes than cores only share them (a 4-speed sweep
    on 2 cores: 11.7 s in 4 processes, 10.1 s in 2 idle; 49.5 s and 45.5 s beside
    others' work; ``benchmarks/thread_load.py``) and hold the memory of each. Sized to
    the cores, not to their load (a load average lags by a minute). ``workers`` above
    that is capped, with a log line saying so."""
    if workers is not None and workers < 1:
        raise InputError(Problem(f"{workers}: expected at least 1 worker", field="--workers"))
    threads = user_threads() or LATENCY_BOUND
    fit = max(1, cores() // threads)
    n = min(max(n_cases, 1), fit if workers is None else min(workers, fit))
    if workers is not None and workers > fit:
        log.warning("%d workers capped at %d: %d usable cores, %d BLAS thread(s) per worker "
                    "(%s)", workers, n, cores(), threads, ENV)
    return SweepLayout(n, threads)


def pin_worker(threads: int) -> None:
    """For a process that only runs our cases (a sweep's worker): ``threads`` BLAS
    threads from now on, not restored, unless the user's standard variables are set."""
    if blas_threads() is None:
        return
    from threadpoolctl import threadpool_limits

    threadpool_limits(limits=threads, user_api="blas")
