"""Settings of the REST service, from the environment (prefix ``BILATUNE_``).

Every field can be set as ``BILATUNE_<NAME>``, e.g. ``BILATUNE_WORKERS=4`` or
``BILATUNE_CORS_ORIGINS=https://lab.example,https://ops.example``. The API key is a secret: it
is never logged nor shown in ``repr``.
"""

from __future__ import annotations

from typing import Annotated, Literal

from pydantic import Field, SecretStr, field_validator
from pydantic_settings import BaseSettings, NoDecode, SettingsConfigDict

__all__ = ["Settings"]

#: 1 MiB, the default bound on a request body (bytes).
MIB = 1024 * 1024


class Settings(BaseSettings):
    """Configuration of ``app.main.create_app`` and of ``bilatune serve``."""

    model_config = SettingsConfigDict(env_prefix="BILATUNE_", extra="ignore", frozen=True)

    host: str = Field(
        "127.0.0.1", description="Interface to bind; loopback by default (no remote access)."
    )
    port: int = Field(8000, ge=0, le=65535, description="TCP port to listen on.")
    workers: int = Field(
        2,
        ge=0,
        le=64,
        description=(
            "Solver worker processes. 0 runs the solvers in one thread of the server process "
            "(tests only: a hung solve cannot be killed there)."
        ),
    )
    queue_size: int = Field(
        64,
        ge=1,
        le=100_000,
        description="Requests admitted to the solver pool at once (running or waiting); "
        "beyond it the service answers 503 with Retry-After.",
    )
    time_limit: float = Field(
        10.0,
        gt=0,
        le=3600,
        description="Time limit of one solve: tune, analyze, pareto, plot (s); past it, 504.",
    )
    sweep_time_limit: float = Field(
        120.0, gt=0, le=86400, description="Time limit of a whole sweep (s); past it, 504."
    )
    startup_timeout: float = Field(
        300.0, gt=0, description="Time a worker may take to build and warm its solvers (s)."
    )
    max_body_size: int = Field(
        MIB, ge=1024, description="Largest request body accepted (bytes); larger is a 413."
    )
    api_key: SecretStr | None = Field(
        None,
        description="When set, every /v1 route requires 'Authorization: Bearer <key>'.",
    )
    cors_origins: Annotated[list[str], NoDecode] = Field(
        default_factory=list,
        description="Origins allowed by CORS (comma-separated in the environment); none by "
        "default.",
    )
    retry_after: int = Field(
        1, ge=1, description="Seconds suggested in Retry-After when the service is busy."
    )
    log_level: Literal["critical", "error", "warning", "info", "debug"] = "info"

    @field_validator("cors_origins", mode="before")
    @classmethod
    def _split_origins(cls, value: object) -> object:
        if isinstance(value, str):
            return [o.strip() for o in value.split(",") if o.strip()]
        return value

    @field_validator("api_key", mode="after")
    @classmethod
    def _empty_key_is_none(cls, value: SecretStr | None) -> SecretStr | None:
        if value is not None and not value.get_secret_value():
            return None
        return value
