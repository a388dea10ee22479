"""Fixtures of the HTTP API tests."""

from __future__ import annotations

import pytest

from tests.apiclient import make_client


@pytest.fixture(scope="module")
def scene_client(tmp_path_factory):
    """The HTTP API of a fresh app with the 3D view on, started (one per test module)."""
    with make_client(tmp_path_factory.mktemp("app"), scene3d=True) as c:
        yield c
