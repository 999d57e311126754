"""The machine a bench runs on, for the first line of its tables."""

import os
import platform


def cpu_model() -> str:
    """The CPU's model name (``/proc/cpuinfo``), else the architecture."""
    try:
        with open("/proc/cpuinfo", encoding="utf-8") as cpuinfo:
            for line in cpuinfo:
                if line.startswith("model name"):
                    return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine()


def machine_line() -> str:
    """``CPU model, N cores, Python x.y.z``: the machine a table was made on."""
    return f"{cpu_model()}, {os.cpu_count()} cores, Python {platform.python_version()}"
