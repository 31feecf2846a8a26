"""Settings of the REST service, from the environment (prefix ``BILATUNE_``).

Every field can be set as ``BILATUNE_<NAME>``, e.g. ``BILATUNE_WORKERS=4`` or
``BILATUNE_CORS_ORIGINS=https://lab.example,https://ops.example``. The API key is a secret: it
is never logged nor shown in ``repr``.
"""

from __future__ import annotations

from pathlib import Path
from typing import Annotated, Literal

from pydantic import Field, SecretStr, field_validator
from pydantic_settings import BaseSettings, NoDecode, SettingsConfigDict

__all__ = ["Settings"]

#: 1 MiB, the default bound on a request body (bytes).
MIB = 1024 * 1024


def default_data_dir() -> Path:
    """Where jobs are stored unless ``BILATUNE_DATA_DIR`` says otherwise: the user's data dir."""
    from platformdirs import user_data_path

    return user_data_path("bilatune", appauthor=False)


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
    identify_max_body_size: int = Field(
        256 * MIB,
        ge=1024,
        description="Largest body of a record POSTed to /v1/identify/* (bytes; a record of "
        "1e6 rows fits); larger is a 413.",
    )
    api_key: SecretStr | None = Field(
        None,
        description="When set, every /v1 route and /metrics require 'Authorization: Bearer "
        "<key>'; a key shared by every client (their jobs stay each client's).",
    )
    api_keys: Path | None = Field(
        None,
        description="A file of named keys, one 'name:key' or 'name:key:admin' a line: each "
        "name's jobs are its own, an admin key sees all (app/auth.py).",
    )
    json_max_depth: int = Field(
        32,
        ge=4,
        le=512,
        description="Deepest nesting of arrays and objects accepted in a JSON body (levels); "
        "deeper is a 422, found before the body is parsed.",
    )
    cors_origins: Annotated[list[str], NoDecode] = Field(
        default_factory=list,
        description="Origins allowed by CORS (comma-separated in the environment); none by "
        "default.",
    )
    retry_after: int = Field(
        1,
        ge=1,
        description="Least Retry-After (s); a busy service suggests the queue's expected wait.",
    )
    # -- fair scheduling of sweeps --------------------------------------------------------------
    sweep_share: float = Field(
        0.5,
        gt=0,
        le=1,
        description="Largest share of the workers that sweep chunks may hold at once (at least "
        "one worker); the rest always serve short requests (tune, analyze, pareto, plots).",
    )
    chunk_size: int = Field(
        192,
        ge=1,
        le=1000,
        description="Stiffnesses per sweep chunk sent to a worker (count); the engine solves a "
        "chunk as one batch, so larger chunks are cheaper per case and hold a worker longer.",
    )
    sync_chunk_size: int = Field(
        64,
        ge=1,
        le=1000,
        description="Stiffnesses per chunk of a synchronous sweep (count): it streams to the "
        "client, and a reader that stalls holds a few chunks, so they are smaller than jobs'.",
    )
    chunk_time_limit: float = Field(
        120.0, gt=0, le=3600, description="Time limit of one sweep chunk on a worker (s)."
    )
    sync_sweep_max: int = Field(
        2000,
        ge=1,
        le=10_000,
        description="Most kc of a synchronous POST /v1/sweep; larger sweeps are jobs "
        "(POST /v1/sweeps).",
    )
    # -- jobs -------------------------------------------------------------------------------------
    data_dir: Path = Field(
        default_factory=default_data_dir,
        description="Directory of the job store (SQLite); default: the user's data directory.",
    )
    job_retention: float = Field(
        7 * 86400.0,
        gt=0,
        description="Time finished jobs and their results are kept (s); then they are removed.",
    )
    max_jobs: int = Field(
        100, ge=1, le=100_000, description="Jobs queued or running at once; beyond, 503."
    )
    resume_jobs: bool = Field(
        True,
        description="Resume, at start-up, the jobs a shutdown or a crash interrupted (their "
        "finished items are kept); false marks them interrupted.",
    )
    store_busy_timeout: float = Field(
        2.0,
        gt=0,
        le=600,
        description="Longest wait of the job store for a lock another process holds (s); "
        "past it the jobs routes answer 503 with Retry-After (the other routes never wait on "
        "the store).",
    )
    max_store_mb: float | None = Field(
        2048.0,
        gt=0,
        description="Size cap of the job store (MB, 2^20 bytes): a new job that would take it "
        "beyond (with what the running jobs will add) is refused with 507; none when unset.",
    )
    # Not factored: settings alike in shape only; each Field states its own bound and unit.
    dask_scheduler: str | None = Field(
        None,
        description="Address of a Dask scheduler: job chunks then run on that cluster instead "
        "of the local workers (needs bilatune[dask]).",
    )
    # -- connections ------------------------------------------------------------------------------
    header_timeout: float = Field(
        10.0, gt=0, le=3600, description="Time a request's headers may take to arrive (s); 408."
    )
    body_timeout: float = Field(
        30.0, gt=0, le=3600, description="Time a request's body may take to arrive (s); 408."
    )
    write_timeout: float = Field(
        30.0,
        gt=0,
        le=3600,
        description="Time a client may leave a response unread (a full send buffer) before the "
        "connection is cut (s).",
    )
    write_buffer: int = Field(
        64 * 1024,
        ge=4096,
        le=64 * MIB,
        description="Bytes of response buffered per connection before the server waits for "
        "the client to read.",
    )
    max_connections: int = Field(
        1000, ge=1, le=1_000_000, description="Open connections at most; beyond, 503."
    )
    keep_alive: float = Field(
        5.0, gt=0, le=3600, description="Idle time before a keep-alive connection is closed (s)."
    )
    shutdown_grace: float = Field(
        30.0,
        ge=0,
        le=3600,
        description="Time requests in flight may take to finish after SIGTERM (s); jobs are "
        "stopped at once.",
    )
    heartbeat_interval: float = Field(
        1.0, gt=0, le=60, description="Period of each worker's heartbeat (s)."
    )
    heartbeat_timeout: float = Field(
        5.0,
        gt=0,
        le=3600,
        description="A worker silent this long (s) is not ready: /readyz answers 503.",
    )
    access_log: bool = Field(True, description="One JSON line per request on stderr.")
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
