"""Where the shared input data is: the real metrics written by others (``../shared/data``).

The data stays outside the project (never copied in). It is found, in this order:
1. ``$METRIC_PSEUDOMESH_SHARED/data`` if that variable is set;
2. ``<project>/../shared/data`` (a checkout beside ``shared/``);
3. for a clone of a local checkout (CI clones the project into a temporary folder):
   ``<origin>/../shared/data``, where ``<origin>`` is the clone's ``remote.origin.url`` path.
"""

import os
import subprocess
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def _origin_path(root):
    """The local path the checkout at ``root`` was cloned from, or None."""
    try:
        url = subprocess.run(
            ["git", "-C", str(root), "config", "--get", "remote.origin.url"], capture_output=True, text=True, timeout=10
        ).stdout.strip()
    except (OSError, subprocess.SubprocessError):
        return None
    if url.startswith("file://"):
        url = url[len("file://") :]
    if not url or "://" in url or ":" in url.split("/")[0]:
        return None  # a remote URL, not a local folder
    path = Path(url)
    return path if path.is_absolute() else (root / path).resolve()


def candidates(root=ROOT):
    """The folders tried for the shared data, in order."""
    out = []
    if os.environ.get("METRIC_PSEUDOMESH_SHARED"):
        out.append(Path(os.environ["METRIC_PSEUDOMESH_SHARED"]) / "data")
    out.append(Path(root).resolve().parent / "shared" / "data")
    origin = _origin_path(root)
    if origin is not None:
        out.append(origin.parent / "shared" / "data")
    return out


def shared_data_dir(root=ROOT):
    """The first existing candidate folder (a Path); the first candidate if none exists."""
    tried = candidates(root)
    for path in tried:
        if path.is_dir():
            return path
    return tried[0]
