"""What a run directory records about how it was made: package version, git revision, machine.

Design choice: provenance is gathered in one place and written next to every artefact (run
directories, evaluation reports, exported models), so a reported number can be traced to the code
that produced it.
"""

from __future__ import annotations

import platform
import subprocess
import sys
from datetime import datetime, timezone
from pathlib import Path
from typing import Any

from spiking_attitude import __version__

REPOSITORY_ROOT = Path(__file__).resolve().parent.parent
"""The checkout this package runs from (git revisions and repository-relative paths refer to it)."""


def git_revision(root: Path = REPOSITORY_ROOT) -> str:
    """The checkout's commit (with ``-dirty`` when it has uncommitted changes), or ``unknown``."""
    try:
        rev = subprocess.run(
            ["git", "-C", str(root), "rev-parse", "HEAD"], capture_output=True, text=True, timeout=5
        )
        if rev.returncode != 0:
            return "unknown"
        dirty = subprocess.run(
            ["git", "-C", str(root), "status", "--porcelain", "--untracked-files=no"],
            capture_output=True,
            text=True,
            timeout=5,
        )
        return rev.stdout.strip() + ("-dirty" if dirty.stdout.strip() else "")
    except (OSError, subprocess.SubprocessError):
        return "unknown"


def provenance() -> dict[str, Any]:
    import numpy
    import torch

    return {
        "package": "spiking-attitude",
        "version": __version__,
        "git_revision": git_revision(),
        "created": datetime.now(timezone.utc).isoformat(timespec="seconds"),
        "python": sys.version.split()[0],
        "torch": torch.__version__,
        "numpy": numpy.__version__,
        "platform": platform.platform(),
        "command": " ".join(sys.argv),
    }
