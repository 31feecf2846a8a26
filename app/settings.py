"""Settings of the REST service, from the environment (prefix ``BILATUNE_``).

Every field can be set as ``BILATUNE_<NAME>``, e.g. ``BILATUNE_WORKERS=4`` or
``BILATUNE_CORS_ORIGINS=https://lab.example,https://ops.example``. The API key is a secret: it
is never logged nor shown in ``repr``.
"""

from __future__ import annotations

from pathlib import Path
from typing import Annotated, Any, Literal

from pydantic import Field, SecretStr, field_validator
from pydantic_settings import BaseSettings, NoDecode, SettingsConfigDict

__all__ = ["Settings"]

#: 1 MiB, the default bound on a request body (bytes).
MIB = 1024 * 1024


def _seconds(default: float, description: str, *, most: float | None = 3600) -> Any:
    """A duration setting (s): > 0 and at most ``most`` (an hour unless told; None: no cap)."""
    return Field(default, gt=0, le=most, description=description)


def _count(default: int, description: str, *, most: int | None = None) -> Any:
    """A count setting: at least 1 and at most ``most`` (None: no cap)."""
    return Field(default, ge=1, le=most, description=description)


def _bytes(default: int, description: str, *, least: int = 1024, most: int | None = None) -> Any:
    """A size setting (bytes): at least ``least`` (1 KiB unless told) and at most ``most``."""
    return Field(default, ge=least, le=most, description=description)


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
    queue_size: int = _count(
        64,
        "Requests admitted to the solver pool at once (running or waiting); "
        "beyond it the service answers 503 with Retry-After.",
        most=100_000,
    )
    time_limit: float = _seconds(
        10.0, "Time limit of one solve: tune, analyze, pareto, plot (s); past it, 504."
    )
    sweep_time_limit: float = _seconds(
        120.0, "Time limit of a whole sweep (s); past it, 504.", most=86400
    )
    startup_timeout: float = _seconds(
        300.0, "Time a worker may take to build and warm its solvers (s).", most=None
    )
    max_body_size: int = _bytes(MIB, "Largest request body accepted (bytes); larger is a 413.")
    identify_max_body_size: int = _bytes(
        256 * MIB,
        "Largest body of a record POSTed to /v1/identify/* (bytes; a record of "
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
    retry_after: int = _count(
        1, "Least Retry-After (s); a busy service suggests the queue's expected wait."
    )
    # -- fair scheduling of sweeps --------------------------------------------------------------
    sweep_share: float = Field(
        0.5,
        gt=0,
        le=1,
        description="Largest share of the workers that sweep chunks may hold at once (at least "
        "one worker); the rest always serve short requests (tune, analyze, pareto, plots).",
    )
    chunk_size: int = _count(
        192,
        "Stiffnesses per sweep chunk sent to a worker (count); the engine solves a "
        "chunk as one batch, so larger chunks are cheaper per case and hold a worker longer.",
        most=1000,
    )
    sync_chunk_size: int = _count(
        64,
        "Stiffnesses per chunk of a synchronous sweep (count): it streams to the "
        "client, and a reader that stalls holds a few chunks, so they are smaller than jobs'.",
        most=1000,
    )
    chunk_time_limit: float = _seconds(120.0, "Time limit of one sweep chunk on a worker (s).")
    sync_sweep_max: int = _count(
        2000,
        "Most kc of a synchronous POST /v1/sweep; larger sweeps are jobs (POST /v1/sweeps).",
        most=10_000,
    )
    # -- jobs -------------------------------------------------------------------------------------
    data_dir: Path = Field(
        default_factory=default_data_dir,
        description="Directory of the job store (SQLite); default: the user's data directory.",
    )
    job_retention: float = _seconds(
        7 * 86400.0,
        "Time finished jobs and their results are kept (s); then they are removed.",
        most=None,
    )
    max_jobs: int = _count(100, "Jobs queued or running at once; beyond, 503.", most=100_000)
    resume_jobs: bool = Field(
        True,
        description="Resume, at start-up, the jobs a shutdown or a crash interrupted (their "
        "finished items are kept); false marks them interrupted.",
    )
    store_busy_timeout: float = _seconds(
        2.0,
        "Longest wait of the job store for a lock another process holds (s); "
        "past it the jobs routes answer 503 with Retry-After (the other routes never wait on "
        "the store).",
        most=600,
    )
    max_store_mb: float | None = Field(
        2048.0,
        gt=0,
        description="Size cap of the job store (MB, 2^20 bytes): a new job that would take it "
        "beyond (with what the running jobs will add) is refused with 507; none when unset.",
    )
    dask_scheduler: str | None = Field(
        None,
        description="Address of a Dask scheduler: job chunks then run on that cluster instead "
        "of the local workers (needs bilatune[dask]).",
    )
    # -- connections ------------------------------------------------------------------------------
    header_timeout: float = _seconds(10.0, "Time a request's headers may take to arrive (s); 408.")
    body_timeout: float = _seconds(30.0, "Time a request's body may take to arrive (s); 408.")
    write_timeout: float = _seconds(
        30.0,
        "Time a client may leave a response unread (a full send buffer) before the "
        "connection is cut (s).",
    )
    write_buffer: int = _bytes(
        64 * 1024,
        "Bytes of response buffered per connection before the server waits for the client to read.",
        least=4096,
        most=64 * MIB,
    )
    max_connections: int = _count(1000, "Open connections at most; beyond, 503.", most=1_000_000)
    keep_alive: float = _seconds(5.0, "Idle time before a keep-alive connection is closed (s).")
    shutdown_grace: float = Field(
        30.0,
        ge=0,
        le=3600,
        description="Time requests in flight may take to finish after SIGTERM (s); jobs are "
        "stopped at once.",
    )
    heartbeat_interval: float = _seconds(1.0, "Period of each worker's heartbeat (s).", most=60)
    heartbeat_timeout: float = _seconds(
        5.0, "A worker silent this long (s) is not ready: /readyz answers 503."
    )
    worker_affinity: bool = Field(
        True,
        description="Pin solver worker i to the i-th CPU this process may use (with at least "
        "as many CPUs as workers) and give a job that finds several workers idle to the one on "
        "the server's CPU: a wake-up across CPUs, of an idle CPU above all, costs more than "
        "one on the same CPU, and a request's reply waits for two. Several servers on one "
        "host without a cpuset each: turn it off (each would pin to the same first CPUs). "
        "Off: the kernel places the workers.",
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
