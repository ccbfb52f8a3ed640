"""A `dask worker --preload` module for the failure tests: each chunk waits 2 s before it
computes, so that a sweep of a few dozen chunks is still running when the test kills or adds
a process (whatever the machine's speed). The bits are unchanged."""

import time

from fpijax.batch import _chunk_runner

# Dask executes a preload file twice (import, then reload into the same namespace): patch
# once, or the second patch would call itself.
if not getattr(_chunk_runner.ChunkRunner, "slowed_for_tests", False):
    _call = _chunk_runner.ChunkRunner.__call__

    def _slow_call(self, varying, _call=_call):
        time.sleep(2.0)
        return _call(self, varying)

    _chunk_runner.ChunkRunner.__call__ = _slow_call
    _chunk_runner.ChunkRunner.slowed_for_tests = True
