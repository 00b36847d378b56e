"""The host a bench report was measured on: enough to tell two machines apart.

``platform.processor()`` is empty on most Linux hosts, and the kernel string does not name the CPU, yet
the same benchmark differs 3x between CPUs with and without AVX-512. So every report carries the CPU
model and the SIMD extensions that matter to ONNX Runtime and numba, read from ``/proc/cpuinfo``
(None where that file does not exist).
"""

from __future__ import annotations

import os
import platform
from pathlib import Path
from typing import Any

# The flags that change kernel choice in ONNX Runtime (MLAS) and LLVM's vectoriser.
SIMD_FLAGS = ("sse4_2", "avx", "avx2", "fma", "avx512f", "avx512bw", "avx512_vnni", "avx_vnni", "amx_tile")


def parse_cpuinfo(text: str) -> tuple[str | None, list[str]]:
    """(model name, the ``SIMD_FLAGS`` present) of the first processor in a ``/proc/cpuinfo`` text."""
    model: str | None = None
    flags: set[str] = set()
    for line in text.splitlines():
        key, _, value = line.partition(":")
        key = key.strip()
        if key == "model name" and model is None:
            model = value.strip() or None
        elif key == "flags" and not flags:
            flags = set(value.split())
    return model, [f for f in SIMD_FLAGS if f in flags]


def host_facts(cpuinfo: Path = Path("/proc/cpuinfo")) -> dict[str, Any]:
    """CPU count, platform, Python, machine, CPU model and SIMD flags of this host."""
    try:
        model, simd = parse_cpuinfo(cpuinfo.read_text(encoding="utf-8", errors="replace"))
    except OSError:
        model, simd = None, None
    return {
        "cpu_count": os.cpu_count(),
        "platform": platform.platform(),
        "python": platform.python_version(),
        "processor": platform.processor() or platform.machine(),
        "cpu_model": model,
        "simd": simd,
    }
