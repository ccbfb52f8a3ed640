"""fpijax.io: results on disk, and the result directories they are written to.

One concept per module, from the bottom up (a module imports only the ones above it):

- ``_safe_paths``: descriptor-relative opening and walking; no link followed below a root.
- ``_os_errors``: operating-system errors in words (a full disk, a read-only file system).
- ``_temporaries``: the temporary names of atomic writes.
- ``_held_claims``: the result directories this process holds, and the one holding a path.
- ``_reading``: what is at a name, what a folder holds, a file's bytes (no link followed).
- ``_lock``: the directory lock (a flock) and the record of its holder.
- ``_listing``: the listing of what fpijax wrote, appended before each write.
- ``_atomic``: atomic files (write_bytes, write_text, write_json, write_npz, write_yaml).
- ``_removal``: removing what fpijax wrote, and nothing else.
- ``_targets``: checks of an ``--out`` before anything is computed.
- ``_claim``: claiming a result directory, and releasing it.
- ``_directories``: making a directory ready for a writer (refusals, --force, --resume).
- ``_figures``: writing figures, where a figure never takes the results down.
- ``_results``: the results written and read back (the containers are core's).
- ``_resume``: the chunk store of an interruptible sweep.
"""
