"""Several processes, one sweep, on JAX's own multi-process runtime (``jax.distributed``).

Every process runs the same program. After :func:`initialize`, ``jax.devices()`` lists the
devices of all processes; the sweep shards each chunk's batch over a global 1-D ``points``
mesh of them (:func:`fpijax.batch._devices.points_mesh`), so every process computes its share of
every chunk, and the compiled program all-gathers the summaries (on CPU through JAX's gloo
collectives over TCP). Only process 0 reads and writes the result directory.

Small facts that are not arrays (process 0's verdict on the result directory, which chunks
are finished, each process's timings) travel through the key-value store of JAX's
coordination service, in :func:`share` and :func:`gather`. Every process must make the same
sequence of these calls: keys are numbered by call order.

Nothing here starts JAX's backends: :func:`initialize` must run before any JAX computation,
and :func:`process_id` / :func:`process_count` read the runtime's state, not ``jax.devices()``.
"""

from __future__ import annotations

import json
import os
from collections.abc import Callable
from typing import Any

from fpijax.io._config import ConfigError

# How long one process waits for another at a share/gather point (s). Processes reach these
# points together (the chunks run in lockstep), so a long wait means a peer has died.
WAIT_SECONDS = 300


class DistributedError(RuntimeError):
    """The multi-process runtime could not start, or a peer did not answer in time."""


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


def initialize(
    coordinator: str | None = None,
    num_processes: int | None = None,
    process_id: int | None = None,
    timeout_s: int = WAIT_SECONDS,
) -> bool:
    """Join the multi-process runtime, if asked to or if a cluster job step is detected.

    With the three arguments, calls ``jax.distributed.initialize`` with them; without, calls
    it with none (JAX reads SLURM or Open MPI) only when :func:`cluster_environment` finds a
    multi-task job step, and otherwise does nothing (one process). Must run before any JAX
    computation; ``jax_num_cpu_devices`` may be set before or after. Returns True when this
    process is one of several.
    """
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
    kwargs: dict[str, Any] = {"initialization_timeout": timeout_s}
    if explicit:
        kwargs.update(
            coordinator_address=coordinator, num_processes=num_processes, process_id=process_id
        )
    try:
        jax.distributed.initialize(**kwargs)
    except Exception as exc:  # JAX raises RuntimeError/XlaRuntimeError/ValueError here
        where = coordinator or f"the {cluster_environment()} environment"
        raise DistributedError(
            f"could not join the multi-process runtime via {where} within {timeout_s} s: "
            f"{str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__}"
        ) from exc
    return process_count() > 1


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
    from fpijax.io._results import ResultsError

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
