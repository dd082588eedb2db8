import numpy as np
import pytest

from quadftc import PAPER


@pytest.fixture
def paper_params() -> np.ndarray:
    return PAPER.pack()
