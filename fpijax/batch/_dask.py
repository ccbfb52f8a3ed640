"""Chunks of a sweep as tasks on a Dask cluster: one chunk is one task.

The driver (the process the user started) submits the chunks and gathers them as they
return; it alone writes the result directory (:func:`fpijax.batch._evaluate.evaluate_points`
saves each chunk to the resume store as it comes back), so ``--resume`` works whatever
executor ran the chunks before. A worker runs a chunk exactly as the in-process sweep does
(:class:`~fpijax.batch._chunk_runner.ChunkRunner`: the same single-device program on
shares padded to the same lanes), so a point's bits do not depend on the cluster.

Before its first chunk of a sweep, a worker starts JAX (float64, its own devices) and
compares with the driver what the bits depend on (:func:`build_facts`): fpijax's version
and source, JAX's and jaxlib's versions, ``XLA_FLAGS``, the ``JAX_*`` settings, the compile
options and the CPU's vector width, and the content of every declaration the sweep uses. A
mismatch stops the sweep naming both values; no result is written.

Retries: a task whose worker dies is run again by the scheduler (``allowed-failures``, set
where fpijax starts the cluster); on a cluster fpijax did not start, the driver also
resubmits a chunk the scheduler gave up on, up to ``retries`` times. An exception raised by
the computation is deterministic and not retried.

Dask is imported only here, and only when a client or a cluster is asked for.
"""

from __future__ import annotations

import hashlib
import os
import time
import uuid
from collections import OrderedDict
from collections.abc import Callable, Mapping
from contextlib import contextmanager

import numpy as np

from fpijax._errors import DistributedError

#: How long the driver waits for a lost scheduler to come back before it stops (seconds).
SCHEDULER_GRACE = 10.0
#: How often the driver looks at its chunks' tasks (seconds).
POLL_SECONDS = 0.05
#: How long a cluster fpijax started is given to stop (seconds).
CLOSE_TIMEOUT = 20.0


def declaration_digest(declaration) -> str:
    """The content of one declaration, as the driver and the workers compare it: its
    :func:`fpijax._content.content_hash` (code, closure values, the globals and helpers it
    reads, defaults and Params; the same in every process). So a worker with another version
    of the package that declares a plant, or an edited plug-in file, is refused.

    **Arguments:**

    - `declaration`: a plant, law, kinematic design, nominal or form.

    **Returns:**

    A hex digest.
    """
    from fpijax._content import content_hash

    return content_hash(declaration)


def vector_width() -> str:
    """The widest vector registers this CPU's flags give XLA (``512``, ``256``, ``128``), or
    the machine type where the flags do not say."""
    import platform

    from fpijax.batch._compile_options import cpu_flags

    words = set(cpu_flags().replace(":", " ").split())
    for flag, width in (("avx512f", "512"), ("avx2", "256"), ("avx", "256"), ("sse2", "128")):
        if flag in words:
            return width
    return platform.machine()


def build_facts(static=None) -> dict[str, str]:
    """What a worker must share with the driver for its bits to be the driver's.

    **Arguments:**

    - ``static``: the sweep's static settings; its declarations' digests are included.

    **Returns:**

    name → value (strings).
    """
    import jax
    import jaxlib

    from fpijax._version import __version__
    from fpijax.batch._program_key import build_settings, declarations

    facts = {
        "fpijax version": __version__,
        **build_settings(),
        "jax version": jax.__version__,
        "jaxlib version": jaxlib.__version__,
        "CPU vector width": vector_width(),
    }
    if static is not None:
        for field, decl in sorted(declarations(static).items()):
            facts[f"{field} {decl.name!r} content"] = declaration_digest(decl)
    return facts


def _disagreement(driver: Mapping[str, str], worker: Mapping[str, str], where: str) -> str | None:
    """The first fact the worker does not share, as a sentence naming both values."""
    for name, value in driver.items():
        theirs = worker.get(name)
        if theirs != value:
            return (
                f"worker {where} disagrees with the driver on {name}: the driver has "
                f"{value[:200]!r}, the worker {str(theirs)[:200]!r}; every worker must run "
                "the same fpijax, JAX and settings on the same kind of CPU, or its bits would "
                "differ (no result is written)"
            )
    return None


# Worker side: the runners of the sweeps this worker took part in, by payload digest.
_RUNNERS: OrderedDict = OrderedDict()
_MAX_RUNNERS = 4


def _worker_address() -> str:
    try:
        from distributed import get_worker

        return get_worker().address
    except Exception:  # run outside a worker (a test calling it directly)
        return f"pid {os.getpid()}"


def _runner(token: str, payload: bytes, driver: dict, cache: bool, devices: int | None):
    """This worker's runner of the sweep ``token``: checked against the driver once."""
    if token in _RUNNERS:
        _RUNNERS.move_to_end(token)
        return _RUNNERS[token]
    import cloudpickle

    from fpijax._precision import enable_x64, without_note
    from fpijax.batch._chunk_runner import ChunkRunner
    from fpijax.batch._devices import request_cpu_devices

    where = _worker_address()
    # The token is the payload's digest: every parameter value, the grid's axes and the
    # declarations the worker computes with are in it, so agreeing on it is agreeing on the
    # config (the worker never sees the Config itself, only what it computes with).
    if hashlib.sha256(payload).hexdigest()[:16] != token:
        raise DistributedError(f"worker {where} received a sweep whose parameters do not "
                               f"match the driver's digest {token}; no result is written")
    if devices is not None:
        request_cpu_devices(devices)  # before this worker's JAX starts, if it has not
    without_note()  # a worker process computes for fpijax only: its log needs no x64 note
    enable_x64()
    if cache:
        from fpijax.batch._cache import enable_compile_cache

        enable_compile_cache()
    problem = _disagreement({k: v for k, v in driver.items() if " content" not in k},
                            build_facts(), where)
    if problem:
        raise DistributedError(problem)
    try:
        base, static, axes, chunk, _ = cloudpickle.loads(payload)
    except Exception as exc:
        raise DistributedError(
            f"worker {where} cannot load the sweep's declarations: {type(exc).__name__}: "
            f"{str(exc)[:300]}; install the package that declares them on every worker, or "
            "declare them in the script that starts the sweep (shipped by value)"
        ) from None
    problem = _disagreement(driver, build_facts(static), where)
    if problem:
        raise DistributedError(problem)
    runner = ChunkRunner(base, static, axes, chunk, devices)
    _RUNNERS[token] = runner
    while len(_RUNNERS) > _MAX_RUNNERS:
        _RUNNERS.popitem(last=False)
    return runner


def compute_chunk(token, payload, driver, cache, devices, varying):
    """The task: one chunk's summaries on this worker (module docstring).

    **Arguments:**

    - ``token``: the sweep's payload digest (a worker builds its runner once per sweep).
    - ``payload``: cloudpickle bytes of ``(base, static, axes, chunk, devices)``.
    - ``driver``: the driver's :func:`build_facts`.
    - ``cache``: whether the driver uses the persistent compile cache.
    - ``devices``: devices per worker (None: the worker's own count).
    - ``varying``: key → values of the chunk's points, shape (n,).

    **Returns:**

    ``(summaries, record)``: name → array of shape (n,), and the worker's address with its
    compile and run seconds for this chunk.
    """
    runner = _runner(token, payload, driver, cache, devices)
    compiled, ran = runner.compile_seconds, runner.run_seconds
    part = runner(varying)
    record = {
        "worker": _worker_address(),
        "compile_seconds": runner.compile_seconds - compiled,
        "run_seconds": runner.run_seconds - ran,
        "compile_cache_hit": runner.cache_hits > 0,
        "devices": len(runner.devices),
    }
    return part, record


def _grid_points(lo: int, hi: int, point_rows) -> str:
    if point_rows is None:
        return f"grid points {lo} to {hi - 1} (flat indices)"
    idx = np.flatnonzero((point_rows >= lo) & (point_rows < hi))
    if idx.size == 0:
        return f"rows {lo} to {hi - 1} (floor runs only)"
    return f"grid points {idx.tolist()[:20]}{' ...' if idx.size > 20 else ''} (flat indices)"


def run_on_cluster(
    client,
    spec: tuple,
    varying: Mapping[str, np.ndarray],
    pending: list[tuple[int, int]],
    finished: Callable[[tuple[int, int], dict], None],
    *,
    retries: int = 3,
    point_rows=None,
) -> list[dict]:
    """Run the ``pending`` chunks on the cluster of ``client``, one task each.

    **Arguments:**

    - ``client``: a ``distributed.Client``.
    - ``spec``: ``(base, static, axes, chunk, devices)`` of the sweep.
    - ``varying``: key → values of every point, shape (P,).
    - ``pending``: the chunks to run, as ``(lo, hi)`` rows.
    - ``finished``: called as ``finished((lo, hi), summaries)`` in the driver as each returns.
    - ``retries``: resubmissions of a chunk the scheduler gave up on (its workers died).
    - ``point_rows``: for each grid point its row (to name a failed chunk's points).

    **Returns:**

    One record per worker: its address, chunks, compile and run seconds, cache hit.
    Raises :class:`~fpijax._errors.DistributedError` when a chunk fails on every try, when a
    worker disagrees with the driver, or when the scheduler is lost; the chunks returned
    before are saved.
    """
    import cloudpickle
    from distributed.scheduler import KilledWorker

    from fpijax.batch._cache import cache_state

    if not pending:
        return []
    lost_errors = _lost_errors()
    payload = cloudpickle.dumps(spec)
    token = hashlib.sha256(payload).hexdigest()[:16]
    static, devices = spec[1], spec[4]
    driver = build_facts(static)
    cache = bool(cache_state()["enabled"])
    run_id = uuid.uuid4().hex[:8]
    tries: dict[tuple[int, int], int] = {}

    def submit(r):
        tries[r] = tries.get(r, 0) + 1
        lo, hi = r
        chunk = {k: np.asarray(v[lo:hi]) for k, v in varying.items()}
        return client.submit(compute_chunk, token, payload, driver, cache, devices, chunk,
                             key=f"fpijax-chunk-{run_id}-{lo}-{hi}-{tries[r]}", pure=False)

    futures = {submit(r): r for r in pending}
    workers: dict[str, dict] = {}
    lost_since = None
    try:
        while futures:
            # Polled (a future's state is local): no default client is needed, and a signal
            # reaches the driver's main thread within one sleep.
            done = [f for f in futures if f.done()]
            if not done:
                time.sleep(POLL_SECONDS)
            if client.status != "running":
                lost_since = lost_since or time.monotonic()
                if time.monotonic() - lost_since > SCHEDULER_GRACE:
                    raise DistributedError(_lost_scheduler(client, len(futures)))
                continue
            lost_since = None
            for fut in done:
                r = futures.pop(fut)
                try:
                    status = fut.status
                    outcome = fut.result() if status == "finished" else None
                    exc = fut.exception() if status == "error" else None
                except lost_errors as lost:
                    # the scheduler went away between the task's end and its result
                    raise DistributedError(_lost_scheduler(client, len(futures) + 1)) from lost
                if status == "finished":
                    part, record = outcome
                    finished(r, part)
                    _add_record(workers, record)
                elif status != "error":  # cancelled: the scheduler forgot it
                    raise DistributedError(_lost_scheduler(client, len(futures) + 1))
                elif isinstance(exc, KilledWorker) and tries[r] <= retries:
                    try:
                        futures[submit(r)] = r
                    except lost_errors as lost:
                        raise DistributedError(_lost_scheduler(client, len(futures))) from lost
                elif isinstance(exc, DistributedError):
                    raise DistributedError(str(exc)) from None
                elif isinstance(exc, lost_errors):
                    raise DistributedError(_lost_scheduler(client, len(futures) + 1)) from None
                else:
                    why = (f"lost with its worker on every try ({tries[r]})"
                           if isinstance(exc, KilledWorker) else "failed")
                    raise DistributedError(
                        f"the chunk of {_grid_points(*r, point_rows)} {why}: "
                        f"{type(exc).__name__}: {str(exc)[:500]}"
                    ) from None
    finally:
        if futures:
            try:
                client.cancel(list(futures))
            except Exception:  # the scheduler may be gone: nothing to cancel there
                pass
    return list(workers.values())


def _add_record(workers: dict, record: dict) -> None:
    """Add one chunk's record to its worker's (address → totals)."""
    w = workers.setdefault(record["worker"], {
        "worker": record["worker"], "chunks": 0, "compile_seconds": 0.0, "run_seconds": 0.0,
        "compile_cache_hit": False, "devices": record["devices"]})
    w["chunks"] += 1
    w["compile_seconds"] += record["compile_seconds"]
    w["run_seconds"] += record["run_seconds"]
    w["compile_cache_hit"] |= record["compile_cache_hit"]


def _lost_errors() -> tuple:
    """What a future raises when its scheduler is gone: connection errors, cancellation."""
    import asyncio
    import concurrent.futures

    from distributed.comm import CommClosedError

    return (OSError, TimeoutError, CommClosedError, asyncio.CancelledError,
            concurrent.futures.CancelledError)


def _lost_scheduler(client, left: int) -> str:
    try:
        where = f" at {client.scheduler.address}"
    except Exception:  # a closed client may have no scheduler left to name
        where = ""
    return (
        f"lost the Dask scheduler{where} with {left} chunk(s) not returned; the finished "
        "chunks are saved: start a cluster again and continue with --resume"
    )


@contextmanager
def cluster_client(scheduler: str | None = None, workers: int | None = None,
                   retries: int = 3):
    """A ``distributed.Client`` for ``--scheduler`` or ``--workers``, or None for neither.

    With ``workers`` a ``LocalCluster`` of that many worker processes (one thread each, on
    127.0.0.1, ``allowed-failures`` = ``retries``) is started, and stopped on leaving, also
    on an exception or a signal.

    **Arguments:**

    - ``scheduler``: the address of a running scheduler (``tcp://HOST:PORT``).
    - ``workers``: worker processes to start on this machine.
    - ``retries``: how often a chunk lost with its worker runs again.

    **Yields:**

    ``(client, external)``: the client (None for neither), and whether fpijax did not
    start its cluster (so the driver resubmits lost chunks itself).
    """
    if scheduler is None and workers is None:
        yield None, False
        return
    try:
        import dask
        from distributed import Client, LocalCluster
    except ImportError:
        raise DistributedError(
            "--scheduler and --workers need Dask: pip install 'fpijax[dask]'"
        ) from None
    with _noise_dropped():
        if scheduler is not None:
            try:
                client = Client(scheduler, timeout=10, set_as_default=False)
            except (OSError, TimeoutError) as exc:
                raise DistributedError(
                    f"cannot reach the Dask scheduler at {scheduler}: {str(exc)[:300]}"
                ) from None
            try:
                yield client, True
            finally:
                try:
                    client.close(timeout=CLOSE_TIMEOUT)
                except Exception:  # a scheduler that is gone cannot be told goodbye
                    pass
            return
        import logging

        with dask.config.set({"distributed.scheduler.allowed-failures": int(retries)}):
            cluster = LocalCluster(n_workers=int(workers), threads_per_worker=1, processes=True,
                                   host="127.0.0.1", dashboard_address=None,
                                   silence_logs=logging.ERROR)
        try:
            client = Client(cluster, set_as_default=False)
            try:
                yield client, False
            finally:
                client.close(timeout=CLOSE_TIMEOUT)
        finally:
            cluster.close(timeout=CLOSE_TIMEOUT)


def _is_noise(record) -> bool:
    """Whether a log record is Dask's own report of a stop that fpijax reports itself, with a
    traceback that would say something went wrong where nothing did:

    - a ``NameError`` in the ``cancel`` callback of ``distributed.utils.sync`` (tornado's
      log): Ctrl-C landed in a Client call before its coroutine started;
    - an ``asyncio.CancelledError`` in the client's log: closing the client cancelled its own
      reconnect to a scheduler that is gone (fpijax says "lost the Dask scheduler").
    """
    exc = record.exc_info[1] if record.exc_info else None
    if record.name == "distributed.client":
        import asyncio

        return isinstance(exc, asyncio.CancelledError)
    if not isinstance(exc, NameError):
        return False
    tb = exc.__traceback__
    while tb is not None and tb.tb_next is not None:
        tb = tb.tb_next
    if tb is None:
        return False
    code = tb.tb_frame.f_code
    return code.co_name == "cancel" and code.co_filename.endswith(
        os.path.join("distributed", "utils.py"))


#: the loggers :func:`_noise_dropped` filters
NOISY_LOGGERS = ("tornado.application", "distributed.client")


@contextmanager
def _noise_dropped():
    """Inside the block, the :data:`NOISY_LOGGERS` drop :func:`_is_noise`; all else stays."""
    import logging

    def keep(record):
        return not _is_noise(record)

    for name in NOISY_LOGGERS:
        logging.getLogger(name).addFilter(keep)
    try:
        yield
    finally:
        for name in NOISY_LOGGERS:
            logging.getLogger(name).removeFilter(keep)
