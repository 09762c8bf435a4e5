"""The reference files the tests compare against but the repository does not ship (the Kinova Gen3 URDF, the
paper's scanned hammer): they live in the folder the TIA_REFERENCE environment variable names, with
kinova_gen3/ and hammer_scan/ in it. Tests that need one skip when it is not there."""

import os
from pathlib import Path

_ROOT = os.environ.get("TIA_REFERENCE", "")


def reference(*parts: str) -> Path:
    """The reference file `parts` under TIA_REFERENCE (a path that does not exist when it is unset)."""
    return Path(_ROOT, *parts) if _ROOT else Path("/nonexistent/TIA_REFERENCE-unset", *parts)
