import os

import pytest

# Two cores: keep numeric libraries from oversubscribing them.
os.environ.setdefault("OMP_NUM_THREADS", "1")


@pytest.fixture
def tmp_out(tmp_path):
    return tmp_path / "out"
