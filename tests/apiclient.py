"""The HTTP API in process, for tests (not a test module)."""

from __future__ import annotations

from fastapi.testclient import TestClient

from app.main import AppConfig, create_app
from app.security import SecurityConfig


def make_client(tmp_path, seed: bool = False, scene3d: bool = False, **sec) -> TestClient:
    """A client of a fresh app on a workspace under ``tmp_path`` (enter it to start the app).

    ``seed``: copy the sample programs in; ``scene3d``: start the 3D view; ``sec``: more
    :class:`app.security.SecurityConfig` settings."""
    cfg = AppConfig(workspace=tmp_path / "ws", scene3d=scene3d, seed_samples=seed,
                    security=SecurityConfig(extra_hosts={"testserver"}, **sec))
    return TestClient(create_app(cfg))
