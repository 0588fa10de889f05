"""The machine a bench ran on: CPU, cores, SIMD kernels, versions, git and the extension's hash
(shared by every bench in ``benches/``)."""

from __future__ import annotations

import hashlib
import os
import platform
import subprocess
import time
from typing import Any

import numpy as np

from response_bench.subject import core, pi


def _cmd(*args: str) -> str:
    try:
        return subprocess.run(args, capture_output=True, text=True, timeout=30, check=True).stdout.strip()
    except (OSError, subprocess.SubprocessError):
        return "unavailable"


def machine_info(mujoco: Any) -> dict[str, Any]:
    cpu = platform.processor() or "unknown"
    try:
        with open("/proc/cpuinfo", encoding="utf-8") as f:
            for line in f:
                if line.startswith("model name"):
                    cpu = line.split(":", 1)[1].strip()
                    break
    except OSError:
        pass
    try:
        import psutil

        physical = psutil.cpu_count(logical=False)
    except ImportError:
        physical = None
    root = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
    ext = core.__file__
    with open(ext, "rb") as f:
        ext_hash = hashlib.sha256(f.read()).hexdigest()[:12]
    built = time.strftime("%Y-%m-%d %H:%M:%S", time.gmtime(os.path.getmtime(ext)))
    return {
        "cpu": cpu,
        "logical_cpus": os.cpu_count(),
        "physical_cores": physical,
        "simd_isa": core.simd_isa(),
        "os": platform.platform(),
        "python": platform.python_version(),
        "numpy": np.__version__,
        "mujoco": getattr(mujoco, "__version__", None) if mujoco else None,
        "peginsert": getattr(pi, "__version__", None),
        "rustc": _cmd("rustc", "--version"),
        "git": _cmd("git", "-C", root, "describe", "--always", "--dirty"),
        "extension": f"{os.path.basename(ext)} sha256:{ext_hash} built {built} UTC",
    }
