"""Shared fixtures: the Table 1 gear, the models, and an isolated cache for generated code."""

from __future__ import annotations

import pytest

from shimmylab.model.params import preset
from shimmylab.model.thota2009 import Thota2009
from shimmylab.model.torsion_only import TorsionOnly


@pytest.fixture(scope="session")
def gear():
    return preset("thota2009")


@pytest.fixture(scope="session")
def thota():
    return Thota2009()


@pytest.fixture(scope="session")
def torsion():
    return TorsionOnly()
