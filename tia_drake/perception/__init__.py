"""From two-view video of a person using a tool to task-frame tool actions.

Reads files only (videos, cameras.json, the tool mesh): nothing here imports the simulator's
systems, plant or geometry (pydrake.math is used for poses).
"""

from __future__ import annotations

import hashlib
import os
from pathlib import Path

# every module here with cached numba kernels
KERNEL_FILES = ("kernels.py", "fit_kernel.py", "image_kernels.py", "search_kernel.py")


def drop_stale_kernel_caches(folder: Path = Path(__file__).parent) -> bool:
    """Deletes the cached numba kernels of `folder` where its KERNEL_FILES differ from those they were compiled
    from (a digest beside them says which); True where it did. numba checks a cached kernel against its own file
    only, so one that calls a kernel of another file (the fit kernel calls kernels.py's) would run the old callee
    after that file changed (a git pull, an edit)."""
    digest = hashlib.sha256(b"".join((folder / name).read_bytes() for name in KERNEL_FILES)).hexdigest()
    cache = folder / "__pycache__"
    stamp = cache / "kernel_sources.sha256"
    try:
        if stamp.read_text() == digest:
            return False
    except OSError:
        pass
    try:
        for path in cache.glob("*.nb[ic]"):
            path.unlink(missing_ok=True)
        cache.mkdir(exist_ok=True)
        temporary = cache / f".kernel_sources.{os.getpid()}"
        temporary.write_text(digest)
        temporary.replace(stamp)
    except OSError:  # a read-only install: numba keeps its caches elsewhere, or none
        return False
    return True


drop_stale_kernel_caches()
