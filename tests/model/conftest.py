"""Fixtures of the model tests."""

from __future__ import annotations

import pytest

from afe_lab.model.robot import RobotModel, load_robot


@pytest.fixture(scope="module")
def scara() -> RobotModel:
    return RobotModel(load_robot("scara"))
