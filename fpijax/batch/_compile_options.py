"""The XLA options fpijax compiles its own sweep programs with, chosen from the CPU.

On a CPU with AVX-512 (``avx512f`` among the flags of /proc/cpuinfo) XLA's CPU backend still
prefers 256-bit vectors unless told otherwise; ``xla_cpu_prefer_vector_width`` 512 lets the
loop fill 8 float64 lanes (issue 18; the speed-up is in docs/notes/perf.md). Elsewhere
(AVX2, Arm) no option is set: the program is XLA's default.

The options go to each compile of fpijax's own programs
(``lowered.compile(compiler_options=...)``), never into ``XLA_FLAGS`` or any other
process-wide setting. They are part of what a program depends on
(:func:`fpijax.batch._program_key.build_settings`): of the executable cache key, of the
resume plan and of the processes' pre-flight comparison.
"""

from __future__ import annotations

import json
import platform
from functools import lru_cache
from pathlib import Path

# The option and value that make XLA's CPU code use 512-bit vectors.
AVX512_OPTIONS = {"xla_cpu_prefer_vector_width": 512}
_X86 = ("x86_64", "amd64", "i386", "i686")


@lru_cache(maxsize=1)
def cpu_flags() -> str:
    """This CPU's flags: the instruction sets a binary may use.

    **Returns:**

    The ``flags`` (x86) or ``Features`` (Arm) line of /proc/cpuinfo; where there is none,
    :func:`platform.processor`.
    """
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith(("flags", "Features")):
                return line
    except OSError:
        pass
    return platform.processor()


def choose(flags: str, machine: str = "x86_64") -> dict[str, int]:
    """The compile options for a CPU.

    **Arguments:**

    - ``flags``: its /proc/cpuinfo ``flags`` line, or just its flag words.
    - ``machine``: its machine type, as :func:`platform.machine` names it.

    **Returns:**

    A copy of :data:`AVX512_OPTIONS` for an x86 CPU with AVX-512F; else ``{}``.
    """
    words = set(flags.replace(":", " ").split())
    if machine.lower() in _X86 and "avx512f" in words:
        return dict(AVX512_OPTIONS)
    return {}


def compile_options(platform_name: str = "cpu") -> dict[str, int]:
    """The options fpijax compiles its sweep programs with on this host.

    **Arguments:**

    - ``platform_name``: the devices' platform (``cpu``, ``gpu``, …).

    **Returns:**

    XLA option → value: :func:`choose` for this CPU on ``cpu``; ``{}`` on any other
    platform, whose backend would refuse a CPU option.
    """
    if platform_name != "cpu":
        return {}
    return choose(cpu_flags(), platform.machine())


def describe(options: dict) -> str:
    """The options as the resume plan, the cache key and the pre-flight record them.

    **Arguments:**

    - ``options``: XLA option → value.

    **Returns:**

    Their JSON, keys sorted.
    """
    return json.dumps(options, sort_keys=True)
