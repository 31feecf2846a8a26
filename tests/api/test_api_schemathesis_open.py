"""The default deployment (no key) against its own schema: schemathesis finds no request it
accepts without authentication that the schema says needs it (the key is optional there,
``security: [{}, {"HTTPBearer": []}]``), and no missing header that is required.

A few cheap operations, few examples each: the whole API is exercised with a key in
test_api_schemathesis.py; this file checks what differs without one.
"""

from __future__ import annotations

import time
from typing import Any

import schemathesis
from hypothesis import HealthCheck, settings
from schemathesis.python import asgi

from bilatune.app.main import create_app
from bilatune.app.settings import Settings

app = create_app(Settings(workers=0, resume_jobs=False))
schema = schemathesis.openapi.from_asgi("/openapi.json", app)
OPERATIONS = "^/v1/(defaults|tune|sweeps/\\{job_id\\})$"


def _wait_ready() -> None:
    pool = getattr(app.state, "pool", None)
    if pool is not None and pool.ready:
        return
    with asgi.get_client(app) as client:
        t0 = time.monotonic()
        while client.get("http://testserver/readyz").status_code != 200:
            assert time.monotonic() - t0 < 120, "the service did not get ready"
            time.sleep(0.02)


def test_the_open_schema_says_the_key_is_optional() -> None:
    for ops in app.openapi()["paths"].values():
        for op in ops.values():
            assert op.get("security") in (None, [{}, {"HTTPBearer": []}])


@schema.include(path_regex=OPERATIONS).parametrize()
@settings(
    max_examples=4,
    deadline=None,
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.filter_too_much],
)
def test_open_deployment(case: schemathesis.Case) -> None:
    _wait_ready()
    from schemathesis.checks import CHECKS

    checks: list[Any] = [
        c for c in CHECKS.get_all() if c.__name__ in ("ignored_auth", "missing_required_header")
    ]
    assert len(checks) == 2
    case.call_and_validate(checks=checks)
