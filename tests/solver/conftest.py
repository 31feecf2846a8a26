"""Fixtures of the solver tests."""

from __future__ import annotations

import pytest

from tests.solver.reference import AD_PAPER, AF_PAPER, KC_PAPER


@pytest.fixture(scope="session")
def paper_tune() -> dict:
    from bilatune import solver

    return solver.tune(KC_PAPER, scaling={"af": AF_PAPER, "ad": AD_PAPER}).to_dict()
