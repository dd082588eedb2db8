import os
import shutil
import tempfile

import numpy as np
import pytest

# The tests' own design cache (quadftc._cache): never the user's, empty at the start, shared
# by the CLI subprocesses the tests start.
_CACHE = tempfile.mkdtemp(prefix="quadftc-test-cache-")
os.environ["QUADFTC_CACHE_DIR"] = _CACHE

from quadftc import PAPER  # noqa: E402


def pytest_unconfigure(config):
    shutil.rmtree(_CACHE, ignore_errors=True)


@pytest.fixture
def paper_params() -> np.ndarray:
    return PAPER.pack()
