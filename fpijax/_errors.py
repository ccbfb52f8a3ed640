"""The errors fpijax raises for bad input, and how a value is quoted in their messages.

Every refusal names the key or file, the value (capped by :func:`describe`) and what is
allowed; the CLI prints it and exits with code 2.
"""

from __future__ import annotations

import reprlib
from typing import Any, NoReturn

#: characters of a value echoed in a message (:func:`clip`)
ECHO = 200


def clip(text: str, limit: int = ECHO) -> str:
    """``text`` cut to ``limit`` characters, saying how long it was."""
    return text if len(text) <= limit else f"{text[:limit]}... ({len(text)} characters)"


class ConfigError(ValueError):
    """A configuration that fpijax refuses. The CLI prints it and exits with code 2.

    The message is at most about :data:`MESSAGE_LIMIT` characters whoever raises it: a longer
    one (a value echoed without :func:`describe`) keeps its head and its tail ("allowed:
    ...") and says how much of the middle was cut."""

    def __init__(self, *args):
        if len(args) == 1 and isinstance(args[0], str) and len(args[0]) > MESSAGE_LIMIT:
            text = args[0]
            head, tail = MESSAGE_LIMIT * 2 // 3, MESSAGE_LIMIT // 3
            args = (f"{text[:head]} ... ({len(text) - head - tail} characters cut) ... "
                    f"{text[-tail:]}",)
        super().__init__(*args)


MESSAGE_LIMIT = 1200


# --------------------------------------------------------------------------------------
# Building and validating.
# --------------------------------------------------------------------------------------


class _Repr(reprlib.Repr):
    """A bounded repr: long strings, big containers, deep nesting and huge integers are
    abbreviated while they are formatted, never formatted in full and then cut."""

    def __init__(self):
        super().__init__()
        self.maxlevel, self.maxdict, self.maxlist, self.maxtuple = 3, 6, 8, 8
        self.maxset = self.maxfrozenset = self.maxdeque = self.maxarray = 8
        self.maxstring = self.maxother = 120

    def repr_str(self, x, level):
        return repr(x) if len(x) <= self.maxstring else (
            f"{x[: self.maxstring]!r}... ({len(x)} characters)"
        )

    def repr_int(self, x, level):
        if x.bit_length() > 200:
            digits = int(x.bit_length() * 0.30103) + 1
            return f"<an integer of about {digits} digits>"
        return repr(x)


_REPR = _Repr()


def describe(value: Any) -> str:
    """``repr(value)`` for an error message, at most a few hundred characters, whatever the
    value (a 300 MB string, a deeply nested alias expansion, a 5000-digit integer)."""
    try:
        text = _REPR.repr(value)
    except Exception:  # a foreign object whose repr fails
        text = f"<{type(value).__name__} object>"
    return clip(text, 300)





def refuse(key: Any, value: Any, allowed: str) -> NoReturn:
    """Raise the one refusal shape, "<key>: got <value>; allowed: <allowed>" (ConfigError;
    the key and the value capped by :func:`key_text` and :func:`describe`)."""
    raise ConfigError(f"{key_text(key)}: got {describe(value)}; allowed: {allowed}")


def key_text(key: Any) -> str:
    """A (dotted) key as it appears in a message, capped."""
    return clip(str(key) if isinstance(key, str) else describe(key), 120)


class PlantError(ConfigError):
    """A plant declaration, or a plant at its parameters, that fpijax cannot simulate."""


class NominalError(ConfigError):
    """A nominal that fpijax cannot track: one made from a function that is not C^r over the
    run (a kink, a jump), or whose functions fail the nominal doctor (what they return, or
    an error raised while they are traced)."""


class LawError(ConfigError):
    """An adaptive law whose init, update, observe or sigma_d fails the law doctor: what it
    returns (type, shape, dtype, finiteness), a ``p.<name>`` it reads without declaring it,
    or an error raised while it is traced."""


class KinematicError(ConfigError):
    """A kinematic design whose prepare or desired fails the kinematic doctor, as for
    :class:`LawError`."""


class DurationError(ConfigError):
    """Work estimated to take longer than the caller allows (``--max-hours``).

    **Attributes:**

    - `key`: the limit's flag, ``"--max-hours"``.
    - `seconds`: the estimate (s).
    - `max_hours`: the limit (h).
    """

    def __init__(self, message: str, *, key: str = "--max-hours", seconds: float = float("nan"),
                 max_hours: float = float("nan")):
        super().__init__(message)
        self.key, self.seconds, self.max_hours = key, seconds, max_hours

    def __reduce__(self):  # pickles with its attributes (an exception pickles its args only)
        return type(self), self.args, self.__dict__


class OrderWarning(UserWarning):
    """The exact plant's true relative order differs from the declared (model's) one."""


class YamlError(ValueError):
    """Text that the config loader refuses (not UTF-8, not YAML, or over a limit)."""


class ResultsError(RuntimeError):
    """A result directory that cannot be written or read as asked."""


class LinkError(ResultsError):
    """A symbolic link, FIFO, device or socket (or a lock or listing with other hard links)
    where fpijax expects its own file or folder: refused, never followed or removed."""


class FiguresWarning(UserWarning):
    """Figures could not be drawn or written; the results themselves are complete."""


class DirectoryWarning(UserWarning):
    """A note on a result directory: a lock taken over, files of the user's left in place."""


class ChunkWarning(UserWarning):
    """A finished chunk failed its check and is computed again."""


class DistributedError(RuntimeError):
    """A sweep on a Dask cluster could not go on: a worker disagrees with the driver or
    cannot load the declarations, a chunk failed on every try, or the scheduler was lost.
    The chunks returned before are saved (``--resume`` continues)."""


class PrecisionWarning(UserWarning):
    """fpijax switched on ``jax_enable_x64`` for the process (the caller had not)."""
