"""What the benchmarks record about the machine they ran on (the host behind the project's machines changes between
sittings, and timings of different hosts are not comparable: docs/benchmarks.md)."""

from __future__ import annotations

import os
import platform
from pathlib import Path


def cpu_model() -> str:
    """The host's CPU model (the first ``model name`` of /proc/cpuinfo), '' where it is not readable."""
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return ""


def machine() -> str:
    """Architecture, core count and Python version, e.g. ``x86_64 2 cores, 3.11.7``."""
    return f"{platform.machine()} {os.cpu_count()} cores, {platform.python_version()}"
