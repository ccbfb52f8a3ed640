"""What kind of file a ``stat`` mode describes, in words for refusals (no fpijax imports)."""

import stat


def file_kind(mode: int) -> str:
    """What kind of file a mode describes, in words.

    **Arguments:**

    - `mode`: an ``st_mode`` (from ``os.lstat`` to see links).

    **Returns:**

    'a symbolic link', 'a folder', 'a FIFO (named pipe)', 'a socket', 'a device file' or
    'a file'.
    """
    if stat.S_ISLNK(mode):
        return "a symbolic link"
    if stat.S_ISDIR(mode):
        return "a folder"
    if stat.S_ISFIFO(mode):
        return "a FIFO (named pipe)"
    if stat.S_ISSOCK(mode):
        return "a socket"
    if stat.S_ISCHR(mode) or stat.S_ISBLK(mode):
        return "a device file"
    return "a file"
