"""fpijax.io: results on disk, and the result directories they are written to.

One concept per module, from the bottom up (a module imports only the ones above it):

- ``_safe_paths``: descriptor-relative opening and walking, temporaries, OS errors in words.
- ``_targets``: checks of an ``--out`` before anything is computed.
- ``_lock``: the directory lock and the record of its holder (host, pid, boot).
- ``_held_claims``: the result directories this process holds, and the one holding a path.
- ``_listing``: the listing of what fpijax wrote, appended before each write.
- ``_claim``: claiming a result directory, and releasing it.
- ``_reading``: what is at a name, what a folder holds, a file's bytes (no link followed).
- ``_atomic``: atomic files (write_bytes, write_text, write_json, write_npz, write_yaml).
- ``_removal``: removing what fpijax wrote, and nothing else.
- ``_directories``: making a directory ready for a writer (refusals, --force, --resume).
- ``_figures``: writing figures, where a figure never takes the results down.
- ``_writers``: the one recipe every result's ``save`` follows.
- ``_recorded``: a result's config where its plug-ins are not in this process.
- ``_results``: the results written and read back (the containers are core's).
- ``_resume``: the chunk store of an interruptible sweep.
"""
