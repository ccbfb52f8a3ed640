"""Several processes, one sweep, on JAX's own multi-process runtime (``jax.distributed``).

Every process runs the same program. After :func:`initialize`, ``jax.devices()`` lists the
devices of all processes; the sweep splits each chunk's batch over a global 1-D ``points``
mesh of them (:func:`fpijax.batch._devices.points_mesh`), so every process computes its share of
every chunk, each device with the same single-device program, and a small program that only
moves data all-gathers the summaries (on CPU through JAX's gloo collectives over TCP). Only
process 0 reads and writes the result directory.

Small facts that are not arrays (process 0's verdict on the result directory, which chunks
are finished, each process's timings) travel through the key-value store of JAX's
coordination service, in :func:`share` and :func:`gather`. Every process must make the same
sequence of these calls: keys are numbered by call order.

Before JAX starts, :func:`preflight` has every process (``--coordinator``) show process 0 its
process id and count, config hash, fpijax source hash, ``XLA_FLAGS``, ``JAX_*`` settings and
CPU flags, over a small TCP exchange on the coordinator's own port; any disagreement, a
duplicate or missing process or a taken port stops every process with exit 2 and a message,
within ``$FPIJAX_PREFLIGHT_TIMEOUT`` (default 20 s).

Nothing here starts JAX's backends: :func:`initialize` must run before any JAX computation,
and :func:`process_id` / :func:`process_count` read the runtime's state, not ``jax.devices()``.

When a process dies
-------------------
Every process stops with a message and a non-zero exit code, within the *peer timeout*
(``peer_timeout=`` of :func:`initialize`, else ``$FPIJAX_PEER_TIMEOUT``, else
:data:`DEFAULT_PEER_TIMEOUT` seconds; the CLI's ``--peer-timeout``), never with a C++ abort:

- a process whose peer dies during a chunk sees the shared computation fail (gloo: connection
  closed) and stops at once: "a computation shared with the other processes failed";
- every process beats in the coordination service's key-value store (about ten times per
  peer timeout) and watches the others' beats: a peer silent for the peer timeout (killed
  between chunks, stopped, cut off, or a lost coordinator) stops the watcher with "process
  P has not answered for T s";
- a process that fails says so in the store before it exits, and the others stop at once
  with "process P stopped (why)": an uncaught error (its traceback is printed first, unless
  it is the runtime's report of a lost peer), Ctrl-C or SIGTERM ("interrupted", "terminated"),
  or a :class:`DistributedError` of :func:`share` / :func:`gather`.

Such an exit is immediate (``os._exit``): nothing is waited for. The result directory stays
resumable: a chunk file is written atomically and only after it is finished
(:mod:`fpijax.io._resume`), so the same command with ``--resume`` continues from the
finished chunks. Exit codes: 1 (a peer was lost, or this process's own error), 130 (Ctrl-C,
SIGINT) and 143 (SIGTERM: JAX's preemption service, which would take it for a preemption
notice and carry on, is switched off).

JAX's own failure detection aborts a process (SIGABRT and a C++ stack trace) when the
coordination service reports a dead task, or when the service itself disappears. fpijax
keeps ahead of it: JAX's heartbeat timeout is set to twice the peer timeout plus 10 s, so the
watch above fires first, and process 0 runs the coordination service in a small helper
process (:data:`SERVE_COORDINATOR`), so that process 0's death does not take the service down
with it before the others have stopped cleanly. The helper stops with process 0's clean
shutdown, or, if process 0 dies, a peer timeout plus 10 s later (it holds the coordinator's
port until then). A clean end waits: every process announces that it is leaving and waits,
still watched, until all have, before JAX's shutdown barrier, so process 0 may take as long
as it needs to write the results; a peer that dies after it has announced its exit stops no
one (the others finish, and end without the barrier, which would wait for it). (A process
that dies inside that barrier, a moment at the very end, still meets JAX's abort.)
"""

from __future__ import annotations

import atexit
import json
import math
import os
import signal
import subprocess
import sys
import threading
import time
from collections.abc import Callable
from typing import Any

from fpijax._errors import ConfigError, DistributedError, PreflightError, ResultsError, clip

# How long one process waits for another at a share/gather point (s). Processes reach these
# points together (the chunks run in lockstep), so a long wait means a peer has died.
WAIT_SECONDS = 300
PEER_TIMEOUT_ENV = "FPIJAX_PEER_TIMEOUT"
DEFAULT_PEER_TIMEOUT = 60.0
MAX_PEER_TIMEOUT = 86400.0
PEER_EXIT = 1  # exit code of a process that stops because a peer was lost
_RESUME_HINT = (
    "Finished chunks are kept in the result directory: start every process again with the "
    "same command and --resume to continue"
)


def cluster_environment() -> str | None:
    """The cluster launcher JAX can read the process layout from, if this is a multi-task
    job step of one: "SLURM" (``srun``) or "Open MPI" (``mpirun``); else None.

    A SLURM batch script itself (``SLURM_NTASKS`` set but no job step) is not one: only the
    tasks ``srun`` starts carry ``SLURM_STEP_NODELIST``, which JAX's detection needs.
    """
    env = os.environ
    if _int(env.get("SLURM_NTASKS")) > 1 and "SLURM_STEP_NODELIST" in env and "SLURM_PROCID" in env:
        return "SLURM"
    if _int(env.get("OMPI_COMM_WORLD_SIZE")) > 1:
        return "Open MPI"
    return None


def _int(text: str | None) -> int:
    try:
        return int(text) if text is not None else 0
    except ValueError:
        return 0


def check_flags(coordinator: str | None, num_processes: int | None, process_id: int | None) -> bool:
    """Validate ``--coordinator/--num-processes/--process-id`` (no JAX). True if given."""
    given = [x is not None for x in (coordinator, num_processes, process_id)]
    if not any(given):
        return False
    if not all(given):
        raise ConfigError(
            "--coordinator, --num-processes and --process-id go together; got only "
            + ", ".join(
                n for n, g in zip(("--coordinator", "--num-processes", "--process-id"), given) if g
            )
            + " (give all three, or none to use the cluster environment)"
        )
    host, sep, port = coordinator.rpartition(":")
    if not sep or not host or not port.isdigit() or not 0 < int(port) < 65536:
        raise ConfigError(
            f"--coordinator: got {coordinator!r}; allowed: HOST:PORT, "
            "e.g. 127.0.0.1:12355 (process 0's address)"
        )
    if num_processes < 1:
        raise ConfigError(f"--num-processes: got {num_processes}; allowed: an integer >= 1")
    if not 0 <= process_id < num_processes:
        raise ConfigError(f"--process-id: got {process_id}; allowed: 0 to {num_processes - 1}")
    return True


def resolve_peer_timeout(value: float | None = None) -> float:
    """The peer timeout in seconds: ``value`` if given, else ``$FPIJAX_PEER_TIMEOUT``, else
    :data:`DEFAULT_PEER_TIMEOUT`. ConfigError unless a number in (0, 86400]."""
    source = "--peer-timeout"
    if value is None:
        text = os.environ.get(PEER_TIMEOUT_ENV)
        if text is None or not text.strip():
            return DEFAULT_PEER_TIMEOUT
        source = f"${PEER_TIMEOUT_ENV}"
        try:
            value = float(text)
        except ValueError:
            value = math.nan
        shown = text[:40]
    else:
        shown = repr(value)[:40]
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        value, shown = math.nan, repr(value)[:40]
    if not (0 < value <= MAX_PEER_TIMEOUT):  # also refuses NaN
        raise ConfigError(
            f"{source}: got {shown}; allowed: a number of seconds > 0 and <= "
            f"{MAX_PEER_TIMEOUT:g} (how long a silent peer process is waited for)"
        )
    return float(value)


def jax_timeouts(peer_timeout: float) -> dict[str, int]:
    """The heartbeat and shutdown timeouts (s) passed to ``jax.distributed.initialize``:
    long enough that fpijax's own watch (:func:`initialize`) acts first."""
    slack = 2 * math.ceil(peer_timeout) + 10
    return {"heartbeat_timeout_seconds": slack, "shutdown_timeout_seconds": slack}


def initialize(
    coordinator: str | None = None,
    num_processes: int | None = None,
    process_id: int | None = None,
    timeout_s: int = WAIT_SECONDS,
    peer_timeout: float | None = None,
) -> bool:
    """Join the multi-process runtime, if asked to or if a cluster job step is detected.

    With the three arguments, calls ``jax.distributed.initialize`` with them; without, calls
    it with none (JAX reads SLURM or Open MPI) only when :func:`cluster_environment` finds a
    multi-task job step, and otherwise does nothing (one process). Must run before any JAX
    computation; ``jax_num_cpu_devices`` may be set before or after. ``timeout_s`` bounds the
    wait for all processes to connect; ``peer_timeout`` (:func:`resolve_peer_timeout`) how
    long a silent peer is waited for afterwards (see the module docstring). Returns True when
    this process is one of several; then the peer watch, the exit hooks and a Ctrl-C handler
    are in place.
    """
    limit = resolve_peer_timeout(peer_timeout)
    import jax

    if jax.distributed.is_initialized():
        return process_count() > 1
    explicit = check_flags(coordinator, num_processes, process_id)
    if not explicit and cluster_environment() is None:
        return False
    # Cross-process collectives on CPU: gloo over TCP (JAX's default since 0.4.3x; older
    # versions defaulted to none, which cannot run a program spanning processes).
    if jax.config.jax_cpu_collectives_implementation is None:
        jax.config.update("jax_cpu_collectives_implementation", "gloo")
    # JAX's preemption service would take SIGTERM for a preemption notice and carry on;
    # fpijax syncs at no preemption point, so a SIGTERM stops the process (with a message).
    jax.config.update("jax_enable_preemption_service", False)
    # JAX aborts a process whose peers do not all connect in time (SIGABRT): a timer of
    # ours, due 10 s earlier, ends it with a message instead.
    kwargs: dict[str, Any] = {
        "initialization_timeout": math.ceil(timeout_s) + 10,
        **jax_timeouts(limit),
    }
    if explicit:
        kwargs.update(
            coordinator_address=coordinator, num_processes=num_processes, process_id=process_id
        )
    where = coordinator or f"the {cluster_environment()} environment"
    joined = threading.Event()
    who = f"process {process_id} of {num_processes}" if explicit else "this process"

    def deadline():
        if not joined.wait(timeout_s):
            exit_now(
                f"{who}: not every process joined the multi-process runtime via {where} "
                f"within {timeout_s:g} s: is each one started, with the same --coordinator "
                "and --num-processes, and can it reach the coordinator?",
                tell=False,
            )

    threading.Thread(target=deadline, daemon=True, name="fpijax-join").start()
    try:
        with _service_in_helper(timeout_s, grace=math.ceil(limit) + 10):
            jax.distributed.initialize(**kwargs)
    except Exception as exc:  # JAX raises RuntimeError/XlaRuntimeError/ValueError here
        raise DistributedError(
            f"could not join the multi-process runtime via {where}: {_first_line(exc)}"
        ) from exc
    finally:
        joined.set()
    if process_count() > 1:
        _start_watch(limit)
    return process_count() > 1


def _first_line(exc: BaseException, limit: int = 300) -> str:
    text = str(exc).strip()
    line = text.splitlines()[0] if text else type(exc).__name__
    return clip(line, limit)


# ---------------------------------------------------------------------------------------
# The coordination service in a helper process
# ---------------------------------------------------------------------------------------


class _HelperService:
    """Stands in for JAX's in-process coordination service: the real one runs in a child
    process (:data:`SERVE_COORDINATOR`), which outlives a process 0 that dies."""

    def __init__(self, proc: subprocess.Popen):
        self.proc = proc

    @classmethod
    def start(cls, address: str, num_nodes: int, kwargs: dict, timeout_s: float, grace: float):
        spec = {"address": address, "num_nodes": num_nodes, "kwargs": kwargs, "grace": grace}
        proc = subprocess.Popen(
            [
                sys.executable,
                "-c",
                SERVE_COORDINATOR,
                json.dumps(spec),
            ],
            stdin=subprocess.PIPE,
            stdout=subprocess.PIPE,
            stderr=subprocess.DEVNULL,
            text=True,
            start_new_session=True,  # Ctrl-C in the terminal is not meant for it
        )
        answer: list[str] = []
        reader = threading.Thread(target=lambda: answer.append(proc.stdout.readline()), daemon=True)
        reader.start()
        reader.join(timeout_s)
        line = answer[0].strip() if answer else ""
        if line != "ready":
            proc.kill()
            proc.wait()
            raise RuntimeError(
                f"the coordination service did not start on {address}: "
                + (line.removeprefix("error: ") or "no answer")
            )
        return cls(proc)

    def shutdown(self) -> None:
        try:
            self.proc.stdin.write("stop\n")
            self.proc.stdin.flush()
            self.proc.wait(timeout=30)
        except (OSError, ValueError, subprocess.TimeoutExpired):
            self.proc.kill()
            self.proc.wait()


class _ServiceModule:
    """JAX's ``_jax`` module, except that the coordination service starts in a helper."""

    def __init__(self, real, timeout_s: float, grace: float):
        self._real, self._timeout_s, self._grace = real, timeout_s, grace

    def __getattr__(self, name):
        return getattr(self._real, name)

    def get_distributed_runtime_service(self, address, num_nodes, **kwargs):
        return _HelperService.start(address, num_nodes, kwargs, self._timeout_s, self._grace)


class _service_in_helper:
    """During ``jax.distributed.initialize``: process 0's service starts in a helper. If
    JAX's internals are not as expected, the service stays in-process (then the death of
    process 0 aborts the others, as JAX does)."""

    def __init__(self, timeout_s: float, grace: float):
        self.timeout_s, self.grace = timeout_s, grace
        self.module = None

    def __enter__(self):
        try:
            from jax._src import distributed

            real = distributed._jax
            real.get_distributed_runtime_service  # noqa: B018  (present?)
        except (ImportError, AttributeError):
            return self
        self.module = distributed
        distributed._jax = _ServiceModule(real, self.timeout_s, self.grace)
        return self

    def __exit__(self, *exc):
        if self.module is not None:
            self.module._jax = self.module._jax._real
        return False


# The helper's program (``python -c``): no fpijax import, so it starts in about a second.
# It runs JAX's coordination service until process 0 says "stop" (its clean shutdown) or its
# pipe closes (it died); then it waits ``grace`` seconds, so that the other processes stop
# cleanly (their peer watch) before the service, and with it their connection, disappears.
SERVE_COORDINATOR = """
import json, os, signal, sys, time
signal.signal(signal.SIGINT, signal.SIG_IGN)
spec = json.loads(sys.argv[1])
try:
    try:
        import jaxlib._jax as _jax
    except ImportError:
        from jax._src.lib import _jax
    service = _jax.get_distributed_runtime_service(
        spec["address"], spec["num_nodes"], **spec["kwargs"]
    )
except Exception as exc:
    text = (str(exc).strip().splitlines() or [type(exc).__name__])[0][:300]
    print("error: " + text, flush=True)
    sys.exit(1)
print("ready", flush=True)
if sys.stdin.readline().strip() == "stop":
    service.shutdown()
    sys.exit(0)
time.sleep(float(spec["grace"]))
os._exit(0)
"""


# ---------------------------------------------------------------------------------------
# The peer watch
# ---------------------------------------------------------------------------------------

_BEAT = "fpijax/beat/"
_LEFT = "fpijax/left/"
_FAILED = "fpijax/failed/"
_STOPPING = threading.Lock()  # held by the one thread that ends the process


class _Watch:
    """Beats for this process and watches the others' beats (two daemon threads: one talks
    to the service, one only reads the clock, so a hanging call cannot stop the verdict)."""

    def __init__(self, client, me: int, count: int, timeout: float):
        self.client, self.me, self.timeout = client, me, timeout
        self.peers = [p for p in range(count) if p != me]
        self.count = count
        self.interval = min(1.0, max(0.05, timeout / 10))
        now = time.monotonic()
        self.heard = {p: now for p in self.peers}  # last time a peer's beat changed
        self.beats: dict[int, str | None] = {p: None for p in self.peers}
        self.contact = now  # last time the service answered
        self.failed: dict[int, str] = {}
        self.left: set[int] = set()
        self.stopped = threading.Event()
        self.lock = threading.Lock()

    def start(self) -> None:
        for target in (self._talk, self._judge):
            threading.Thread(target=target, daemon=True, name=f"fpijax-{target.__name__}").start()

    def stop(self) -> None:
        self.stopped.set()

    def _talk(self) -> None:
        n = 0
        while not self.stopped.is_set():
            n += 1
            try:
                self.client.key_value_set(f"{_BEAT}{self.me}", str(n), allow_overwrite=True)
                beats = dict(self.client.key_value_dir_get(_BEAT))
                failed = dict(self.client.key_value_dir_get(_FAILED))
                left = dict(self.client.key_value_dir_get(_LEFT))
            except Exception:  # the service did not answer: the judge counts the silence
                self.stopped.wait(self.interval)
                continue
            now = time.monotonic()
            with self.lock:
                self.contact = now
                for p in self.peers:
                    beat = beats.get(f"{_BEAT}{p}")
                    if beat != self.beats[p]:
                        self.beats[p], self.heard[p] = beat, now
                    if f"{_FAILED}{p}" in failed:
                        self.failed[p] = failed[f"{_FAILED}{p}"]
                    if f"{_LEFT}{p}" in left:
                        self.left.add(p)
            self.stopped.wait(self.interval)

    def _judge(self) -> None:
        while not self.stopped.wait(self.interval):
            now = time.monotonic()
            with self.lock:
                failed = dict(self.failed)
                # A peer that announced its clean exit and then went silent died after its
                # part was done: that stops no one (see _leave).
                silent = [
                    p
                    for p in self.peers
                    if now - self.heard[p] > self.timeout and p not in self.left
                ]
                lost = now - self.contact > self.timeout
            who = f"process {self.me} of {self.count}"
            if failed:
                p, why = min(failed.items())
                exit_now(
                    f"{who}: process {p} stopped ({why}); this process stops too. {_RESUME_HINT}."
                )
            if lost:
                exit_now(
                    f"{who}: the coordination service (process 0) has not answered for "
                    f"{self.timeout:g} s (--peer-timeout, ${PEER_TIMEOUT_ENV}): process 0 "
                    f"has died, been stopped, or the network is cut. {_RESUME_HINT}."
                )
            if silent:
                exit_now(
                    f"{who}: process {silent[0]} has not answered for {self.timeout:g} s "
                    f"(--peer-timeout, ${PEER_TIMEOUT_ENV}): it has died, been stopped, or "
                    f"lost its connection; this process stops too. {_RESUME_HINT}."
                )

    def all_left(self) -> bool:
        with self.lock:
            return self.left.issuperset(self.peers)

    def gone(self) -> list[int]:
        """Peers that announced their exit and have been silent for the peer timeout."""
        now = time.monotonic()
        with self.lock:
            return [p for p in self.left if now - self.heard[p] > self.timeout]


_WATCH: list[_Watch] = []  # the running watch, if any
_FAILED_HERE: list[str] = []  # why this process failed (a DistributedError), if it did


def _start_watch(timeout: float) -> None:
    watch = _Watch(_state().client, process_id(), process_count(), timeout)
    _WATCH[:] = [watch]
    watch.start()
    previous = sys.excepthook

    def excepthook(kind, exc, tb):
        if not _peer_failure(exc):
            previous(kind, exc, tb)
        exit_now(_failure_message(exc), reason=_first_line(exc, 200))

    sys.excepthook = excepthook
    if threading.current_thread() is threading.main_thread():
        for signum in (signal.SIGINT, signal.SIGTERM):
            signal.signal(signum, _interrupted)
    atexit.register(_leave)  # after JAX's own exit hook, so it runs before it


def _peer_failure(exc: BaseException) -> bool:
    """Whether an error is the runtime's report of a lost peer (no traceback needed)."""
    if isinstance(exc, DistributedError):
        return True
    text = f"{type(exc).__module__}.{type(exc).__name__}: {exc}"
    markers = (
        "gloo",
        "connection closed",
        "connection reset",
        "socket closed",
        "broken pipe",
        "unavailable",
        "deadline_exceeded",
        "heartbeat",
        "coordination service",
    )
    # A jitted all-gather (the sweep's, fpijax.batch._sweep) reports gloo's failure as a
    # ValueError carrying the runtime's status, not as JaxRuntimeError.
    runtime = "RuntimeError" in type(exc).__name__ or (
        isinstance(exc, ValueError) and "gloo" in text.lower()
    )
    return runtime and any(m in text.lower() for m in markers)


def _failure_message(exc: BaseException) -> str:
    who = f"process {process_id()} of {process_count()}"
    if _peer_failure(exc):
        return (
            f"{who}: a computation shared with the other processes failed "
            f"({_first_line(exc)}): another process has stopped. {_RESUME_HINT}."
        )
    return (
        f"{who} failed with the error above ({_first_line(exc, 200)}); the other processes "
        f"stop too. {_RESUME_HINT}."
    )


def _interrupted(signum, frame) -> None:
    what = "interrupted (Ctrl-C)" if signum == signal.SIGINT else "terminated (SIGTERM)"
    exit_now(
        f"process {process_id()} of {process_count()}: {what}; the other processes stop "
        f"too. {_RESUME_HINT}.",
        code=128 + int(signum),
        reason=what,
    )


def exit_now(
    message: str | None, code: int = PEER_EXIT, reason: str | None = None, tell: bool = True
) -> None:
    """End this process of a multi-process run now: print ``message`` (if any) as an error,
    tell the others why (``reason``, default the message; unless not ``tell``), and
    ``os._exit(code)``, without JAX's shutdown barrier, which would wait for a peer that is
    gone."""
    if not _STOPPING.acquire(blocking=False):
        time.sleep(3600)  # another thread is ending the process
    try:
        if message:
            sys.stderr.write(f"fpijax: error: {message}\n")
        for stream in (sys.stdout, sys.stderr):
            stream.flush()
    except (OSError, ValueError):
        pass
    if tell:
        _publish(_FAILED, (reason or message or "stopped")[:300])
    os._exit(code)


def _publish(prefix: str, value: str, wait: float = 1.0) -> None:
    """Best effort: set ``prefix + process id`` in the store, waiting at most ``wait`` s."""
    state = _state()
    if state.client is None:
        return
    key = f"{prefix}{state.process_id}"

    def put():
        try:
            state.client.key_value_set(key, value, allow_overwrite=True)
        except Exception:
            pass

    thread = threading.Thread(target=put, daemon=True)
    thread.start()
    thread.join(wait)


def _leave() -> None:
    """At exit: announce it and wait, watched, until every process has; or, after a
    DistributedError here, stop at once (the message was printed)."""
    if not _WATCH:
        return
    watch = _WATCH[0]
    if _FAILED_HERE:
        exit_now(None, reason=_FAILED_HERE[0])
    _publish(_LEFT, "1", wait=watch.timeout)
    while not watch.all_left():
        time.sleep(0.02)
    gone = watch.gone()
    if gone:
        # JAX's shutdown barrier would wait for them, then abort: end here instead. (The exit
        # code is 0: this process's own error, if it had one, was reported already.)
        sys.stderr.write(
            f"fpijax: note: process {gone[0]} stopped after it had finished its part (while "
            "it waited for the others to end); this process's own work is complete\n"
        )
        exit_now(None, code=0, tell=False)
    watch.stop()
    _WATCH.clear()


def _state():
    from jax._src import distributed

    return distributed.global_state


def process_id() -> int:
    """This process's index (0 when single-process), without starting JAX's backends."""
    state = _state()
    return int(state.process_id) if state.client is not None else 0


def process_count() -> int:
    """The number of processes (1 when single-process), without starting JAX's backends."""
    state = _state()
    return int(state.num_processes) if state.client is not None else 1


_SEQUENCE = [0]


def _key(name: str) -> str:
    _SEQUENCE[0] += 1
    return f"fpijax/{_SEQUENCE[0]}/{name}"


def _get(client, key: str, what: str, timeout_s: float) -> str:
    try:
        return client.blocking_key_value_get(key, int(timeout_s * 1000))
    except Exception as exc:
        _FAILED_HERE.append(f"waited {timeout_s:g} s for {what}")
        raise DistributedError(
            f"process {process_id()} waited {timeout_s:g} s for {what} and got none "
            f"({type(exc).__name__}); has a process stopped?"
        ) from exc


def share(name: str, produce: Callable[[], Any], timeout_s: float = WAIT_SECONDS) -> Any:
    """Process 0 computes ``produce()`` (JSON-able); every process returns it.

    A ConfigError or ResultsError raised by ``produce`` on process 0 is raised on every
    process (as a ResultsError on the others, naming process 0), so all of them stop with
    the same message. Single-process: just ``produce()``.
    """
    key = _key(name)
    if process_count() == 1:
        return produce()
    client = _state().client
    if process_id() == 0:
        try:
            value = produce()
        except (ConfigError, ResultsError) as exc:
            client.key_value_set(key, json.dumps({"error": str(exc)}))
            raise
        except BaseException as exc:
            client.key_value_set(key, json.dumps({"error": f"{type(exc).__name__}: {exc}"}))
            raise
        client.key_value_set(key, json.dumps({"value": value}))
        return value
    message = json.loads(_get(client, key, f"process 0's {name}", timeout_s))
    if "error" in message:
        raise ResultsError(f"process 0 stopped: {message['error']}")
    return message["value"]


def gather(name: str, value: Any, timeout_s: float = WAIT_SECONDS) -> list | None:
    """Every process contributes ``value`` (JSON-able); process 0 gets the list in process
    order, the others None. Single-process: ``[value]``."""
    key = _key(name)
    if process_count() == 1:
        return [value]
    client = _state().client
    me = process_id()
    client.key_value_set(f"{key}/{me}", json.dumps(value))
    if me != 0:
        return None
    return [value] + [
        json.loads(_get(client, f"{key}/{i}", f"process {i}'s {name}", timeout_s))
        for i in range(1, process_count())
    ]


# ---------------------------------------------------------------------------------------
# Pre-flight: the processes compare what they were started with, before JAX starts.

PREFLIGHT_TIMEOUT_ENV = "FPIJAX_PREFLIGHT_TIMEOUT"
DEFAULT_PREFLIGHT_TIMEOUT = 20.0
PREFLIGHT_EXIT = 2
_PREFLIGHT_MAGIC = "fpijax-preflight-1"
_ASK_AS_ZERO = 3.0  # how long a process 0 that finds its port taken waits for an answer there
_MAX_LINE = 1 << 16
# What every process must agree on, as the messages name it.
_FACTS = {
    "config hash": "the config (pass the same config file and --set overrides to every process)",
    "fpijax source": "the fpijax source (install the same fpijax everywhere)",
    "XLA_FLAGS": "XLA_FLAGS (set the same XLA_FLAGS for every process, or none)",
    "JAX_* environment": "the JAX_* settings in the environment (set the same ones everywhere)",
    "cpu": "the CPU (machine type and instruction-set flags: run on one kind of machine)",
    "compile options": "the XLA options fpijax chose for its CPU (run on one kind of machine)",
}


def preflight_facts(config) -> dict[str, str]:
    """What the processes of a sweep compare before starting (:data:`_FACTS`)."""
    import platform

    from fpijax.batch._compile_options import cpu_flags
    from fpijax.batch._program_key import build_settings
    from fpijax.config._hash import config_hash

    return {
        "config hash": config_hash(config),
        **build_settings(),
        "cpu": f"{platform.machine()} {cpu_flags()}",
    }


def resolve_preflight_timeout() -> float:
    """``$FPIJAX_PREFLIGHT_TIMEOUT`` (seconds), else :data:`DEFAULT_PREFLIGHT_TIMEOUT`."""
    text = os.environ.get(PREFLIGHT_TIMEOUT_ENV)
    if text is None:
        return DEFAULT_PREFLIGHT_TIMEOUT
    try:
        value = float(text)
    except ValueError:
        value = math.nan
    if not 0 < value <= MAX_PEER_TIMEOUT:
        raise ConfigError(f"{PREFLIGHT_TIMEOUT_ENV}: got {text[:40]!r}; allowed: seconds > 0")
    return value


def preflight(
    coordinator: str,
    num_processes: int,
    process_id: int,
    facts: dict[str, str],
    timeout: float | None = None,
) -> None:
    """Before ``jax.distributed.initialize``: check that the processes of one sweep were
    started alike, or raise :class:`PreflightError` (exit 2) on every one, naming the cause.

    Process 0 listens on the coordinator's own port (which it must be able to take, since
    the coordination service will; it lets go before the service starts) and every other
    process connects there and sends one JSON line: its process id and count and ``facts``
    (:func:`preflight_facts`: the config hash, fpijax source hash, XLA_FLAGS, JAX settings,
    CPU). Process 0 compares each with its own as it arrives; once all have arrived alike it
    answers "ok" to all, and at the first disagreement (another fact, another process count,
    a process id twice or out of range) it answers every process with the error at once.
    A process 0 that cannot take the port asks there as a client (a second process 0 is
    told of the duplicate id) and otherwise reports the port taken. Every wait ends within
    ``timeout`` (default :func:`resolve_preflight_timeout`): a process that does not come, or
    a port held by a program that is not fpijax, ends the pre-flight with a message.
    """
    limit = resolve_preflight_timeout() if timeout is None else float(timeout)
    deadline = time.monotonic() + limit
    host, _, port_text = coordinator.rpartition(":")
    host, port = host.strip("[]"), int(port_text)
    mine = {
        "magic": _PREFLIGHT_MAGIC,
        "process_id": process_id,
        "num_processes": num_processes,
        "facts": facts,
    }
    if num_processes < 2:
        return
    who = f"process {process_id} of {num_processes}"
    if process_id == 0:
        try:
            server = _listen(port)
        except OSError as exc:
            verdict = _ask(host, port, mine, min(deadline, time.monotonic() + _ASK_AS_ZERO))
            if verdict is None:
                raise PreflightError(
                    f"{who}: the coordinator port {port} is taken on this host "
                    f"({exc.strerror or exc}) by a program that is not an fpijax process 0: "
                    "stop it, or choose another --coordinator port for every process"
                ) from None
            _settle(who, verdict)
            return
        with server:
            _serve(server, mine, deadline, limit, who)
        return
    verdict = _ask(host, port, mine, deadline)
    if verdict is None:
        raise PreflightError(
            f"{who}: no fpijax process 0 answered at {coordinator} within {limit:g} s "
            f"(${PREFLIGHT_TIMEOUT_ENV}): is process 0 started, with this --coordinator, and "
            "is that port free of other programs?"
        )
    _settle(who, verdict)


def _settle(who: str, verdict: dict) -> None:
    if verdict.get("ok") is True:
        return
    raise PreflightError(f"{who}: {str(verdict.get('error'))[:2000]}")


def _listen(port: int):
    import socket

    if socket.has_dualstack_ipv6():
        return socket.create_server(("", port), family=socket.AF_INET6, dualstack_ipv6=True)
    return socket.create_server(("", port))


def _read_line(conn, deadline: float) -> dict | None:
    """One JSON object line from ``conn`` before ``deadline``; None if none comes."""
    data = b""
    while b"\n" not in data:
        left = deadline - time.monotonic()
        if left <= 0 or len(data) > _MAX_LINE:
            return None
        conn.settimeout(left)
        try:
            chunk = conn.recv(4096)
        except OSError:  # a silent client timed out, or a peer died mid-line
            return None
        if not chunk:
            return None
        data += chunk
    try:
        value = json.loads(data.split(b"\n", 1)[0])
    except ValueError:
        return None
    if not isinstance(value, dict) or value.get("magic") != _PREFLIGHT_MAGIC:
        return None
    return value


def _send(conn, value: dict) -> None:
    try:
        conn.settimeout(2.0)
        conn.sendall(json.dumps({"magic": _PREFLIGHT_MAGIC, **value}).encode() + b"\n")
    except OSError:
        pass


def _ask(host: str, port: int, mine: dict, deadline: float) -> dict | None:
    """Send ``mine`` to the process 0 at ``host:port`` and return its verdict; None where
    nothing that speaks the pre-flight answers before ``deadline``."""
    import socket

    while time.monotonic() < deadline:
        left = deadline - time.monotonic()
        try:
            conn = socket.create_connection((host, port), timeout=max(0.05, min(2.0, left)))
        except OSError:  # process 0 is not listening yet
            time.sleep(min(0.2, max(0.0, deadline - time.monotonic())))
            continue
        with conn:
            try:
                conn.sendall(json.dumps(mine).encode() + b"\n")
                return _read_line(conn, deadline)
            except OSError:
                return None
    return None


def _disagreement(mine: dict, theirs: dict, seen: dict) -> str | None:
    """Why the process that sent ``theirs`` cannot run with process 0 (``mine``); None if it
    can. ``seen``: the process ids already arrived."""
    n, p = mine["num_processes"], theirs.get("process_id")
    if theirs.get("num_processes") != n:
        return (
            f"process {p} was started with --num-processes {theirs.get('num_processes')}, "
            f"process 0 with {n}: start every process with the same --num-processes"
        )
    if not isinstance(p, int) or isinstance(p, bool) or not 0 <= p < n:
        return f"a process was started with --process-id {p!r}; allowed: 0 to {n - 1}"
    if p == 0 or p in seen:
        return (
            f"two processes were started with --process-id {p}: give each of the {n} "
            f"processes its own id, 0 to {n - 1}"
        )
    ours, other = mine["facts"], theirs.get("facts")
    if not isinstance(other, dict):
        return f"process {p} sent no facts to compare"
    for name, what in _FACTS.items():
        if ours.get(name) != other.get(name):
            return (
                f"process {p} differs from process 0 in {what}: its {name} is "
                f"{_show(name, other.get(name), ours.get(name))}"
            )
    return None


def _show(name: str, theirs: Any, ours: Any) -> str:
    if name == "cpu" and isinstance(theirs, str) and isinstance(ours, str):
        a, b = set(theirs.split()), set(ours.split())
        return (
            f"without {' '.join(sorted(b - a)[:10]) or '-'} and with "
            f"{' '.join(sorted(a - b)[:10]) or '-'} beside process 0's"
        )

    def short(v: Any) -> str:
        text = str(v)
        return repr(text[:12] + "…" if len(text) == 64 else text[:200])

    return f"{short(theirs)}, process 0's {short(ours)}"


def _serve(server, mine: dict, deadline: float, limit: float, who: str) -> None:
    import socket

    n = mine["num_processes"]
    peers: dict[int, socket.socket] = {}
    others: list = []  # connections that sent a line that is not accepted
    error = None
    try:
        while len(peers) < n - 1 and error is None:
            left = deadline - time.monotonic()
            if left <= 0:
                missing = sorted(set(range(1, n)) - set(peers))
                error = (
                    f"process 0 waited {limit:g} s (${PREFLIGHT_TIMEOUT_ENV}) for process(es) "
                    f"{', '.join(map(str, missing))} of {n}, which did not come: start every "
                    f"process, each with its own --process-id and --num-processes {n}"
                )
                break
            server.settimeout(min(left, 0.5))
            try:
                conn, _ = server.accept()
            except TimeoutError:
                continue
            theirs = _read_line(conn, min(deadline, time.monotonic() + 5.0))
            if theirs is None:  # not an fpijax process, or one that went away
                conn.close()
                continue
            error = _disagreement(mine, theirs, peers)
            if error is None:
                peers[theirs["process_id"]] = conn
            else:
                others.append(conn)
        verdict = {"ok": error is None, "error": error}
        for conn in [*peers.values(), *others]:
            _send(conn, verdict)
        # Let the others close first, so that the port is left free for the service.
        until = time.monotonic() + 1.0
        for conn in [*peers.values(), *others]:
            try:
                conn.settimeout(max(0.01, until - time.monotonic()))
                conn.recv(1)
            except OSError:
                pass
    finally:
        for conn in [*peers.values(), *others]:
            conn.close()
    if error is not None:
        raise PreflightError(f"{who}: {error}")
