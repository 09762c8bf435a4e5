import atexit
import os
import shutil
import tempfile

import pytest

# Two cores: keep numeric libraries from oversubscribing them.
os.environ.setdefault("OMP_NUM_THREADS", "1")
# Exported segmenters go to a scratch folder, not the user's cache (hand_net.export_cache).
os.environ["TIA_DRAKE_CACHE"] = tempfile.mkdtemp(prefix="tia_drake_cache_")
atexit.register(shutil.rmtree, os.environ["TIA_DRAKE_CACHE"], ignore_errors=True)


@pytest.fixture
def tmp_out(tmp_path):
    return tmp_path / "out"
