"""Per-axis settings (config.gains): one number for every axis, or one entry per axis."""

from __future__ import annotations

import numpy as np
import pytest

from afe_lab.config.gains import expand, first
from afe_lab.errors import ConfigError


def test_expand_repeats_a_number_and_keeps_a_list() -> None:
    assert expand(150.0, 3, "gains.K_p").tolist() == [150.0, 150.0, 150.0]
    assert expand(2, 1, "gains.K_p").dtype == float
    assert expand([1.0, 2.0], 2, "gains.K_p").tolist() == [1.0, 2.0]
    assert expand(np.array([1.0, 2.0]), 2, "gains.K_p").tolist() == [1.0, 2.0]
    assert expand(4e-3, 0, "gains.K_F").shape == (0,)


def test_expand_refuses_a_list_of_the_wrong_length() -> None:
    with pytest.raises(ConfigError) as err:
        expand([1.0, 2.0, 3.0], 2, "gains.K_V")
    assert err.value.key == "gains.K_V"
    assert "2 entries" in err.value.problem and "got 3" in err.value.problem


def test_first() -> None:
    assert first(4e-3) == 4e-3
    assert first([1e4, 2e4]) == 1e4
    assert first((3.0,)) == 3.0
    assert first(np.array([5.0, 6.0])) == 5.0
    assert first([]) == 0.0
    assert isinstance(first(np.float64(1.0)), float)
