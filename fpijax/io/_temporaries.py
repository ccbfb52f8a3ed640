"""The temporary files of atomic writes: ``.<name>.<8 random characters>.tmp``.

Why: a file is written under a temporary name in its own folder and renamed over its final
name only when whole, so a killed process never leaves a half-written file under a final
name. The temporary is created with ``O_EXCL | O_NOFOLLOW``, never over an existing file or
through a planted link, and its name has a fixed pattern so that the temporaries a killed
write left behind can be recognised as fpijax's and removed with their file.
"""

from __future__ import annotations

import errno
import os
import random
import re
import string

from fpijax.io._safe_paths import CLOEXEC

_TMP_CHARS = string.ascii_lowercase + string.digits + "_"
_RANDOM = random.SystemRandom()
# The name a temporary is made from: ".<name>." + 8 characters of _TMP_CHARS + ".tmp".
TEMPORARY = re.compile(r"^\.(?P<name>.+)\.[a-z0-9_]{8}\.tmp$")


def new_temporary(pfd: int, name: str) -> tuple[str, int]:
    """A new temporary ``.<name>.<8 characters>.tmp`` in ``pfd`` (never an existing one).

    **Arguments:**

    - `pfd`: a descriptor of the folder to make it in.
    - `name`: the final name of the file it will become.

    **Returns:**

    Its name and a descriptor open for writing.
    """
    for _ in range(100):
        tmp = f".{name}.{''.join(_RANDOM.choices(_TMP_CHARS, k=8))}.tmp"
        try:
            flags = os.O_WRONLY | os.O_CREAT | os.O_EXCL | os.O_NOFOLLOW | CLOEXEC
            return tmp, os.open(tmp, flags, 0o666, dir_fd=pfd)
        except FileExistsError:
            continue
    raise FileExistsError(errno.EEXIST, "no free temporary name", name)
