"""Run ``fpijax.cli.main`` in this process, held at a point the calling test controls.

    python tests/held_cli.py run <cli args>          hold inside the computation of a run
    python tests/held_cli.py chunks=K <cli args>     hold once K chunks are done (and saved)

Where it holds, it prints ``held`` on stdout and waits in Python (so a signal's handler
runs at once) until it is signalled or killed. Kill, lock and resume tests send their
signal after reading ``held``: the process is then provably past the lock and mid-work,
whatever the machine's speed or the compile cache's state. (A timed signal raced the
computation: a 60 s run finished in under 0.5 s with a warm cache.)
"""

import sys
import time
from pathlib import Path

# The fpijax of this checkout, as `python -m fpijax.cli` run from it would import (not
# whatever an editable install elsewhere points at).
sys.path.insert(0, str(Path(__file__).resolve().parents[1]))


def _hold():
    print("held", flush=True)
    while True:
        time.sleep(0.01)


def main(where: str, argv: list[str]) -> int:
    if where == "run":
        import fpijax.batch._run

        fpijax.batch._run.run = lambda *a, **k: _hold()  # cmd_run imports it at call time
    elif where.startswith("chunks="):
        from fpijax.batch._progress import Progress

        # Every process counts each chunk after computing it (and process 0 after saving it).
        after, update = int(where.removeprefix("chunks=")), Progress.update
        done = []

        def update_then_hold(self, count):
            update(self, count)
            done.append(count)
            if len(done) == after:
                _hold()

        Progress.update = update_then_hold
    else:
        raise SystemExit(f"held_cli.py: unknown hold point {where!r}")
    from fpijax.cli import main as cli_main

    return cli_main(argv)


if __name__ == "__main__":
    sys.exit(main(sys.argv[1], sys.argv[2:]))
