from __future__ import annotations

import numpy as np
import pytest

from glareguard.errors import InputError
from glareguard.schemas.costcodes import costs_to_occupancy_grid


@pytest.mark.parametrize(
    "cost,value",
    [(0, 0), (1, 1), (2, 1), (128, 50), (251, 97), (252, 98), (253, 99), (254, 100), (255, -1)],
)
def test_conversion_table(cost: int, value: int) -> None:
    # 1 + floor(97 (v - 1) / 251): 128 -> 1 + floor(12319 / 251) = 50; 251 -> 1 + 96 = 97.
    out = costs_to_occupancy_grid(np.array([[cost]], np.uint8))
    assert out.dtype == np.int8
    assert out[0, 0] == value


def test_monotone_and_shape_preserved() -> None:
    out = costs_to_occupancy_grid(np.arange(253, dtype=np.uint8).reshape(11, 23))
    assert out.shape == (11, 23)
    assert np.all(np.diff(out.ravel().astype(int)) >= 0)


def test_wrong_dtype_rejected() -> None:
    with pytest.raises(InputError, match="uint8"):
        costs_to_occupancy_grid(np.zeros(3, np.int32))
