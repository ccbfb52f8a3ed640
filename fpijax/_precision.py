"""float64 for fpijax's computing calls, switched on where the caller has not, and said so.

fpijax's metrics are angles down to about 1e-9 rad and ratios of them, below float32's
resolution, so every call that computes (``run``, ``sweep``, ``simulate``, ``rank``,
``sensitivity``, ``identify``, ``gsa``, the plant doctor, a function nominal's C^r check)
calls :func:`enable_x64` before it builds an array. The behaviour, chosen as a JAX user
expects it of a library:

- **Nothing at import.** Importing fpijax, declaring a plant, law or nominal, reading a
  config and ``fpijax keys`` leave JAX's configuration alone.
- **x64 already on** (``jax.config.update("jax_enable_x64", True)``, or ``JAX_ENABLE_X64=1``
  in the environment, before the first call): nothing is changed and nothing is said.
- **x64 off:** fpijax switches ``jax_enable_x64`` on for the whole process, at its first
  computing call, and says so once in a :class:`PrecisionWarning` that points at the
  caller's line: from then on every JAX array the process creates defaults to 64 bits, the
  caller's own included. Set the flag yourself first to silence the note.
- **The ``fpijax`` command** owns its process: it calls :func:`without_note` first, and
  x64 is switched on without a note.

Why not a scoped ``with jax.enable_x64(True):`` inside each call: the arrays a call returns
(traces, summaries) would be float64 arrays loose in a float32 process, and JAX documents the
flag as a start-up setting. Why not a refusal: every first ``fpijax.run`` of a notebook would
be an error for a setting fpijax cannot work without. The numbers are the same either way.
"""

from __future__ import annotations

import os
import sys
import warnings

from fpijax._errors import PrecisionWarning

_PACKAGE = os.path.dirname(os.path.realpath(__file__)) + os.sep

NOTE = (
    "fpijax switched on jax_enable_x64 for this process: its metrics are angles down to "
    "1e-9 rad, below float32's resolution. From now on JAX arrays default to 64 bits here, "
    "yours included. To silence this note, switch it on yourself before the first fpijax "
    "call: jax.config.update('jax_enable_x64', True) (or JAX_ENABLE_X64=1)"
)


_NOTE_WANTED = [True]  # False once the fpijax command has said it owns the process


def without_note() -> None:
    """For the ``fpijax`` command, which owns its process: switch x64 on without a note."""
    _NOTE_WANTED[0] = False


def enable_x64() -> None:
    """Make sure 64-bit floats are on; switching them on is said once (module docstring).

    **Returns:**

    None. Afterwards ``jax.config.jax_enable_x64`` is True.
    """
    import jax

    from fpijax._compile_cache import ensure_compile_cache

    ensure_compile_cache()  # every computing call passes here first: the cache is on by default
    if jax.config.jax_enable_x64:
        return
    jax.config.update("jax_enable_x64", True)
    if _NOTE_WANTED[0]:
        warnings.warn(NOTE, PrecisionWarning, stacklevel=_caller_level())


def _caller_level() -> int:
    """The ``stacklevel`` of the first frame outside fpijax, as seen from enable_x64 (so
    that the note points at the user's line)."""
    frames, frame = [], sys._getframe(1)  # enable_x64's frame: stacklevel 1
    while frame is not None:
        frames.append(frame)
        frame = frame.f_back
    return next((i + 1 for i, f in enumerate(frames)
                 if not os.path.realpath(f.f_code.co_filename).startswith(_PACKAGE)),
                len(frames))
