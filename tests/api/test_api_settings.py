"""Settings from the environment (BILATUNE_*) and their safe defaults."""

from __future__ import annotations

import pytest

from bilatune.app.settings import Settings


def test_defaults_are_safe() -> None:
    s = Settings()
    assert s.host == "127.0.0.1"  # loopback unless told otherwise
    assert s.port == 8000
    assert s.workers >= 1
    assert s.api_key is None
    assert s.cors_origins == []
    assert s.max_body_size == 1024 * 1024


def test_environment(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("BILATUNE_PORT", "9001")
    monkeypatch.setenv("BILATUNE_WORKERS", "4")
    monkeypatch.setenv("BILATUNE_QUEUE_SIZE", "8")
    monkeypatch.setenv("BILATUNE_TIME_LIMIT", "2.5")
    monkeypatch.setenv("BILATUNE_MAX_BODY_SIZE", "4096")
    monkeypatch.setenv("BILATUNE_API_KEY", "k3y")
    monkeypatch.setenv("BILATUNE_CORS_ORIGINS", "https://a.example, https://b.example")
    s = Settings()
    assert (s.port, s.workers, s.queue_size, s.time_limit, s.max_body_size) == (
        9001,
        4,
        8,
        2.5,
        4096,
    )
    assert s.api_key is not None and s.api_key.get_secret_value() == "k3y"
    assert "k3y" not in repr(s)
    assert s.cors_origins == ["https://a.example", "https://b.example"]


def test_empty_key_means_no_auth(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("BILATUNE_API_KEY", "")
    assert Settings().api_key is None


def test_bad_values_fail(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("BILATUNE_WORKERS", "-1")
    with pytest.raises(ValueError, match="workers"):
        Settings()


def test_cors(problem) -> None:
    from fastapi.testclient import TestClient

    from bilatune.app.main import create_app

    with TestClient(create_app(Settings(workers=0))) as c:
        r = c.options(
            "/v1/tune",
            headers={"Origin": "https://a.example", "Access-Control-Request-Method": "POST"},
        )
        assert "access-control-allow-origin" not in r.headers
    app = create_app(Settings(workers=0, cors_origins=["https://a.example"]))
    with TestClient(app) as c:
        r = c.options(
            "/v1/tune",
            headers={"Origin": "https://a.example", "Access-Control-Request-Method": "POST"},
        )
        assert r.headers["access-control-allow-origin"] == "https://a.example"
