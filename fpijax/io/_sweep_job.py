"""A sweep into a result directory: claim it, resume what an interrupted run finished, write.

``fpijax.sweep(config, out=...)`` and ``fpijax sweep`` take the same one path: the config
is loaded and its grid parsed once, the directory is claimed (refused, cleared by
``force`` or kept for ``resume`` before anything computes), each chunk is saved to it as it
returns (from this process or a Dask cluster's workers), and the merged result is written
last. A stopped run leaves the directory resumable, whatever executor ran its chunks.
"""

from __future__ import annotations

import warnings
from collections.abc import Mapping
from pathlib import Path

from fpijax._errors import ConfigError, DirectoryWarning
from fpijax._sweep_result import SweepResult
from fpijax.batch._dask import cluster_client
from fpijax.batch._grid import Grid, parse_grid
from fpijax.batch._sweep import DEFAULT_BATCH, check_sweep_arguments, sweep_grid
from fpijax.config import _arguments as checks
from fpijax.config._config import Config
from fpijax.config._load import load_config, normalize_overrides
from fpijax.config._resources import check_resources
from fpijax.io._claim import release
from fpijax.io._directories import SWEEP_FILES, adopt_sweep, is_empty, prepare_directory
from fpijax.io._listing import LISTING
from fpijax.io._results import load_sweep, save_sweep
from fpijax.io._resume import ChunkStore
from fpijax.io._targets import checked_path


class SweepJob:
    """A claimed result directory and the sweep that goes into it.

    Made by :meth:`claim`; then :meth:`run`, :meth:`write`, :meth:`trace` (optional) and
    :meth:`release`. Attributes: ``config``, ``grid``, ``out``, ``store`` (its
    :class:`~fpijax.io._resume.ChunkStore`), ``complete`` (the directory already holds
    this finished sweep: nothing to run).
    """

    def __init__(self, config: Config, grid: Grid, out: Path, store: ChunkStore):
        self.config, self.grid, self.out, self.store = config, grid, out, store
        self.complete = bool(store.complete)

    @classmethod
    def claim(cls, config: Config, grid: Grid, out, *, resume: bool = False,
              force: bool = False, rebuild_plan: bool = False,
              trace_points: bool = False) -> SweepJob:
        """Take ``out`` for the sweep of ``config``, before anything computes.

        **Arguments:**

        - `config`: the validated config; `grid`: its parsed grid.
        - `out`: the result directory.
        - `resume`: continue the interrupted sweep there (a missing or empty one starts it).
        - `force`: remove what fpijax wrote there before.
        - `rebuild_plan`: with `resume`, rebuild a missing or damaged chunk plan.
        - `trace_points`: whether ``points/`` will be written too.

        **Returns:**

        The :class:`SweepJob`, holding the directory's lock. Raises ConfigError or
        ResultsError on a refusal, leaving the directory as it was.
        """
        if rebuild_plan and not resume:
            raise ConfigError("--rebuild-plan goes with --resume (it repairs a sweep to resume)")
        if resume and force:
            raise ConfigError(
                "--resume and --force exclude each other: --resume continues the sweep in "
                "--out, --force starts it over"
            )
        out = Path(out)
        produces = (*SWEEP_FILES, "chunks") + (("points",) if trace_points else ())
        prepare_directory(out, force, command="sweep", resume=resume, produces=produces)
        try:
            # Now held, and empty, cleared by --force, or the sweep to resume (which the
            # store checks); fpijax's own lock file is in it, so a fresh store is opened
            # with force=True: there is nothing else left to clear.
            if resume and not is_empty(out):
                store = ChunkStore.open(out, config, resume=True,
                                        rebuild_plan=rebuild_plan or None)
                if not (out / LISTING).exists():
                    adopt_sweep(out)  # an fpijax without listings wrote it: its chunks
            else:
                if resume:
                    warnings.warn(
                        f"--resume: {out}/ holds no interrupted sweep, so there is nothing "
                        "to resume; starting the sweep", DirectoryWarning, stacklevel=2)
                store = ChunkStore.open(out, config, force=True)
        except BaseException:
            release(out, complete=False)
            raise
        return cls(config, grid, out, store)

    def run(self, *, batch_size: int = DEFAULT_BATCH, progress: bool = False,
            devices: int | None = None, client=None, scheduler: str | None = None,
            workers: int | None = None, retries: int = 3) -> SweepResult:
        """Compute the chunks not yet in the directory, saving each as it returns.

        **Arguments:**

        - `batch_size`, `progress`, `devices`: as for :func:`sweep`.
        - `client`: a ``distributed.Client``; or `scheduler` (an address) or `workers` (a
          LocalCluster of that many processes, stopped at the end) to make one.
        - `retries`: how often a chunk lost with its worker runs again.

        **Returns:**

        The :class:`~fpijax.SweepResult` (not yet written: :meth:`write`).
        """
        def compute(c, external):
            # fpijax's own cluster retries through the scheduler's allowed-failures; on
            # another, the driver resubmits.
            return sweep_grid(self.config, self.grid, batch_size=batch_size,
                              progress=progress, devices=devices, store=self.store,
                              client=c, retries=retries if external else 0)

        if client is not None:
            return compute(client, True)
        with cluster_client(scheduler, workers, retries) as (c, external):
            return compute(c, external)

    def write(self, result: SweepResult) -> None:
        """Write the merged result (manifest last), then remove the chunks."""
        save_sweep(result, self.out, force=True, keep=("chunks",))  # chunks go once merged
        self.store.remove()

    def trace(self, result: SweepResult, point: Mapping[str, float]) -> tuple[str, Path]:
        """Run the grid point nearest ``point`` ({axis name: value}) with traces, into
        ``points/<axis=value,...>/``. Returns (its label, its directory)."""
        from fpijax.batch._run import run

        label, updates = [], {}
        for axis in result.axes:
            if axis.name in point:
                i = int(abs(axis.values - point[axis.name]).argmin())
                updates.update({k: float(axis.key_values[k][i]) for k in axis.keys})
                label.append(f"{axis.name}={axis.values[i]:.6g}")
        where = self.out / "points" / ",".join(label)
        run(result.config, **updates).save(where, force=True)
        return ", ".join(label), where

    def release(self, complete: bool) -> None:
        """Give the directory back (marked complete only if ``complete``)."""
        release(self.out, complete=complete)


def sweep(
    config: str | Path | Mapping | Config | None = None,
    *,
    out: str | Path | None = None,
    resume: bool = False,
    force: bool = False,
    batch_size: int = DEFAULT_BATCH,
    progress: bool = False,
    devices: int | None = None,
    client=None,
    workers: int | None = None,
    retries: int = 3,
    store=None,
    **overrides,
) -> SweepResult:
    """Run the config's ``sweep:`` grid; with ``out``, into a result directory.

    Keyword overrides use ``section__key`` like :func:`fpijax.run`.

    **Arguments:**

    - `config`: a YAML path, a mapping or a :class:`~fpijax.Config` with a ``sweep:`` section.
    - `out`: a result directory: claimed before computing, each chunk saved as it returns,
      the summary, maps and manifest written at the end (None: nothing is written).
    - `resume`: with `out`, continue the interrupted sweep there.
    - `force`: with `out`, remove what fpijax wrote there before.
    - `batch_size`: points per chunk at most (chunks are balanced; memory grows with it).
    - `progress`: a bar (terminal) or a line every few seconds (a log) on stderr.
    - `devices`: devices to split each chunk over (None: all; on CPU one per core); with a
      cluster, per worker.
    - `client`: a ``distributed.Client``: each chunk is one task on its cluster (needs
      ``fpijax[dask]``); the results are bitwise those of this process.
    - `workers`: start a Dask ``LocalCluster`` of this many worker processes for the sweep
      (call it under ``if __name__ == "__main__":`` in a script).
    - `retries`: how often a chunk lost with its worker runs again (default 3).
    - `store`: without `out`, a chunk store that makes the sweep resumable.
    - `**overrides`: dotted keys and values, as for :func:`fpijax.run`.

    **Returns:**

    A :class:`~fpijax.SweepResult`: ``summary`` (name → array over the grid's shape, with
    ``diverged`` flagging a diverged point, never an exception), ``floor``, ``coords``,
    ``sel(...)``, ``table()``, ``plot(name)``, ``save(out)``. With `out` already holding
    this finished sweep, it is read back and nothing runs. Raises
    :class:`~fpijax.ConfigError` or ``ResultsError`` before any computation for a config,
    grid or directory it refuses, and ``DistributedError`` when a cluster cannot go on
    (the directory stays resumable).
    """
    checks.config_source(config)
    checks.check_xla_flags()  # XLA would end the process on a flag it rejects
    check_sweep_arguments(batch_size=batch_size, progress=progress, devices=devices,
                          store=store, client=client, retries=retries)
    checks.flag(resume, "resume")
    checks.flag(force, "force")
    if workers is not None:
        checks.positive_int(workers, "workers")
    if out is not None:
        out = checked_path(out, "out")
    cfg = load_config(config, normalize_overrides(overrides))
    grid = parse_grid(cfg)
    if out is None:
        if resume or force:
            raise ConfigError("resume and force go with out (a result directory)")
        check_resources(cfg, points=grid.size, traces=False)
        with cluster_client(None, workers, retries) as (c, external):
            c = client if client is not None else c
            return sweep_grid(cfg, grid, batch_size=batch_size, progress=progress,
                              devices=devices, store=store, client=c,
                              retries=retries if client is not None or external else 0)
    if store is not None:
        raise ConfigError("store goes without out (with out, the directory is the store)")
    check_resources(cfg, points=grid.size, traces=False, out=out)
    job = SweepJob.claim(cfg, grid, out, resume=resume, force=force)
    try:
        if job.complete:
            job.store.remove()  # left over if a run stopped between its manifest and clean-up
            result = load_sweep(job.out)
        else:
            result = job.run(batch_size=batch_size, progress=progress, devices=devices,
                             client=client, workers=workers, retries=retries)
            job.write(result)
    except BaseException:
        job.release(complete=False)
        raise
    job.release(complete=True)
    return result
