"""The label every benchmark prints its absolute figures under: the machine they ran on."""
from __future__ import annotations

import os
import platform

__all__ = ["machine"]


def machine() -> str:
    """One line: CPU model, cores, Python, numpy and numba versions."""
    import numpy as np
    cpu = platform.processor() or platform.machine()
    try:
        with open("/proc/cpuinfo", encoding="utf-8") as fh:
            for line in fh:
                if line.startswith("model name"):
                    cpu = line.split(":", 1)[1].strip()
                    break
    except OSError:
        pass
    try:
        import numba
        nb = f"numba {numba.__version__}"
    except ImportError:
        nb = "no numba"
    return (f"{cpu}, {os.cpu_count()} cores, Python {platform.python_version()}, "
            f"numpy {np.__version__}, {nb}")
