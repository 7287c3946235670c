"""Where a result came from: package versions, the code's git commit, the machine, the time.

`provenance()` is stored in results.json, leaderboard.json, dataset metadata and ACT runs, beside
what each already says of its own making (the task fingerprint, the observation and control
modes, the image size).
"""

from __future__ import annotations

import datetime
import platform
import subprocess
import sys
from importlib import metadata
from pathlib import Path

# The packages whose versions change what a file holds or how it reads; torch only where the
# process has imported it (the ACT), since duet_envs itself never does.
PACKAGES = ("duet-envs", "mujoco", "gymnasium", "pettingzoo", "numpy", "h5py", "mink")


def versions() -> dict[str, str]:
    """{package: version} of PACKAGES (and torch when imported); "absent" for one not installed."""
    out = {}
    for name in PACKAGES:
        try:
            out[name.replace("-", "_")] = metadata.version(name)
        except metadata.PackageNotFoundError:
            out[name.replace("-", "_")] = "absent"
    torch = sys.modules.get("torch")
    if torch is not None:
        out["torch"] = str(torch.__version__)
    return out


def git_state() -> dict[str, object] | None:
    """{"commit": hex, "dirty": bool} of the checkout this code runs from; None when it does not
    run from a git checkout (an installed wheel) or git is not there."""
    root = Path(__file__).resolve().parents[1]
    if not (root / ".git").exists():
        return None
    try:
        commit = subprocess.run(["git", "-C", str(root), "rev-parse", "HEAD"], capture_output=True, text=True,
                                timeout=10, check=True).stdout.strip()
        status = subprocess.run(["git", "-C", str(root), "status", "--porcelain", "--untracked-files=no"],
                                capture_output=True, text=True, timeout=10, check=True).stdout
    except (OSError, subprocess.SubprocessError):
        return None
    return {"commit": commit, "dirty": bool(status.strip())}


def provenance() -> dict[str, object]:
    """Versions, git state (None outside a checkout), Python, platform and the UTC time."""
    return {"versions": versions(), "git": git_state(), "python": platform.python_version(),
            "platform": platform.platform(),
            "created_utc": datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds")}
