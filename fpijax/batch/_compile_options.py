"""The XLA options fpijax compiles its own sweep programs with, chosen from the CPU.

On a CPU with AVX-512 (``avx512f`` among the flags of /proc/cpuinfo) XLA's CPU backend still
prefers 256-bit vectors unless told otherwise; ``xla_cpu_prefer_vector_width`` 512 lets the
loop fill 8 float64 lanes (issue 18: 1.016-1.038x on one device, 1.10x on two, measured on an
AVX-512 Xeon). Elsewhere (AVX2, Arm) no option is set: the program is XLA's default.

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
    """The /proc/cpuinfo line of this CPU's flags (the instruction sets a binary may use)."""
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith(("flags", "Features")):
                return line
    except OSError:
        pass
    return platform.processor()


def choose(flags: str, machine: str = "x86_64") -> dict[str, int]:
    """The compile options for a CPU of ``machine`` type whose /proc/cpuinfo ``flags`` line
    (or just its flag words) is ``flags``: :data:`AVX512_OPTIONS` with AVX-512F, else none."""
    words = set(flags.replace(":", " ").split())
    if machine.lower() in _X86 and "avx512f" in words:
        return dict(AVX512_OPTIONS)
    return {}


def compile_options(platform_name: str = "cpu") -> dict[str, int]:
    """The options fpijax compiles with on this host for devices of ``platform_name``
    (CPU options only for CPU devices: another backend would refuse them)."""
    if platform_name != "cpu":
        return {}
    return choose(cpu_flags(), platform.machine())


def describe(options: dict) -> str:
    """The options as the resume plan, the cache key and the pre-flight record them."""
    return json.dumps(options, sort_keys=True)
