"""Property-based tests of the whole API against its own schema (schemathesis, in-process).

Every operation of the OpenAPI schema is exercised with generated valid and invalid requests,
and every response goes through schemathesis's default checks: no server error, documented
status codes, content types, headers and bodies, valid data accepted, invalid data rejected,
authentication enforced.

Two hooks teach the generator what JSON Schema cannot say. Valid requests are kept valid
across fields (a band below the Nyquist frequency π/Te with w_min < w_max, ranges with
low < high, a plant whose Bv·Te/Mv a sampled coupling can have, gains for FP and none for
DFF, a contact weight of 0 only with a contact requirement, a kc grid with min <= max): the
schemas state these rules in words (no request-level anyOf, for client generators), the
engine enforces them with a 422 naming the field, which test_api_errors.py checks. And a plot
of a tuning that is infeasible is a 422 by design (there are no gains to draw); that failure
alone is not held against a valid request.

Valid requests are also kept small (sweeps of at most 20 kc, fronts of at most 5 points,
simulations of at most 2,000 samples) so the run stays within its time budget; the large
sizes have tests of their own. A simulation or an export whose tuning is infeasible is a 422
by design too (no gains to run).

schemathesis ends the app's lifespan after each operation's test, so each test first waits
for a fresh pool to be warm (/readyz is a 503 until then, by design).
"""

from __future__ import annotations

import math
import os
import time
from typing import Any

import schemathesis
from hypothesis import HealthCheck, settings
from schemathesis.python import asgi

from bilatune.app.main import create_app
from bilatune.app.settings import Settings

API_KEY = "schemathesis-key"
AUTH = {"Authorization": f"Bearer {API_KEY}"}
EXAMPLES_PER_OPERATION = 20
EXAMPLES_PER_PLOT = 8  # plots answer with their data here (Accept: application/json)
SMALL_SWEEP = 20
SMALL_FRONT = 5
SMALL_DELAY = 2  # samples: the cost of a sweep's or a front's items grows with the delay
RANGE_MAX = 1e13  # the schema's bound on w_range, ad_range, af_range
MAX_POLE_TE = 100.0  # Bv·Te/Mv: exp(−Bv·Te/Mv) underflows near 745
# s: longer than the service's own time limit (60 s below), so a slow request is answered by
# the service (a 504 the schema documents), not cut by the client (schemathesis's 10 s default;
# a robust sweep's first case takes seconds on a loaded machine).
CALL_TIMEOUT = 120.0

app = create_app(
    Settings(
        workers=2,
        api_key=API_KEY,
        time_limit=60,
        sweep_time_limit=300,
        max_jobs=100_000,  # the generator submits many jobs; a 503 would be held against it
        resume_jobs=False,
    )
)
schema = schemathesis.openapi.from_asgi("/openapi.json", app)


def _repair_plant(body: dict[str, Any]) -> None:
    """Bv·Te/Mv well inside the range of a sampled coupling (exp(−Bv·Te/Mv) in (0, 1))."""
    plant = body.get("plant")
    if not isinstance(plant, dict):
        return
    mv, bv, te = plant.get("mv", 0.4), plant.get("bv", 0.1), plant.get("te", 0.005)
    if bv * te / mv > MAX_POLE_TE:
        plant["bv"] = max(MAX_POLE_TE * mv / te, 1e-6)
        plant["te"] = min(te, MAX_POLE_TE * mv / plant["bv"])


def _repair_band(body: dict[str, Any]) -> None:
    """w_min < w_max < π/Te, within the schema's bounds."""
    plant = body.get("plant") if isinstance(body.get("plant"), dict) else {}
    te = plant.get("te", 0.005)
    band = body.get("band")
    if not isinstance(band, dict):
        if "te" not in plant:
            return
        band = body["band"] = {}
    nyquist = math.pi / te
    hi = min(band.get("w_max", 35.0), 0.9 * nyquist)
    hi = max(hi, 1e-3)
    lo = band.get("w_min", 0.01)
    if lo >= hi:
        lo = hi / 10
    band["w_min"], band["w_max"] = lo, hi


def _repair_uncertainty(body: dict[str, Any]) -> None:
    """Each interval holds the nominal plant value (within a factor 2 of it), te_max keeps the
    band below its Nyquist frequency, and Bv·Te/Mv over the box stays a sampled coupling's."""
    unc = body.get("uncertainty")
    if not isinstance(unc, dict):
        return
    plant = body.get("plant") if isinstance(body.get("plant"), dict) else {}
    nominal = {"mv": 0.4, "bv": 0.1, "tau1": 1.35e-3, "tau2": 0.57e-3, "te": 0.005}
    nominal.update({k: v for k, v in plant.items() if k in nominal})
    for name, pair in unc.items():
        if not (isinstance(pair, list) and len(pair) == 2 and name in nominal):
            continue
        x = nominal[name]
        lo, hi = sorted(float(v) for v in pair)
        pair[:] = [min(max(lo, x / 2), x), max(min(hi, 2 * x), x)]
    band = body.get("band") if isinstance(body.get("band"), dict) else {}
    w_max = band.get("w_max", 35.0)
    te = unc.get("te")
    if isinstance(te, list) and len(te) == 2:
        te[1] = max(min(te[1], 0.95 * math.pi / w_max), nominal["te"])
    box = {n: unc[n] if isinstance(unc.get(n), list) else [nominal[n]] * 2 for n in nominal}
    if box["bv"][1] * box["te"][1] / box["mv"][0] > MAX_POLE_TE:
        for n in ("mv", "bv", "te"):
            unc[n] = None


def _repair_range(pair: Any) -> None:
    if isinstance(pair, list) and len(pair) == 2 and all(isinstance(v, float | int) for v in pair):
        lo, hi = sorted(pair)
        if lo == hi:
            lo, hi = (lo, 2 * lo) if 2 * lo <= RANGE_MAX else (hi / 2, hi)
        pair[:] = [lo, hi]


PAPER_GAINS = {"kfp": 100.0, "bfp": 2.0, "gn": 48.0}


def _repair_rules(path: str, body: dict[str, Any]) -> None:
    """The rules between fields that the request descriptions state."""
    scheme = body.get("scheme", "fp")
    if path == "/v1/analyze" and scheme == "fp" and "gains" not in body:
        body["gains"] = dict(PAPER_GAINS)
    if scheme == "dff":
        body.pop("gains", None)
    weights = body.get("weights")
    if isinstance(weights, dict):
        req = body.get("requirements")
        has_ratio = isinstance(req, dict) and req.get("contact_stiffness_ratio") is not None
        if weights.get("contact", 1.0) == 0 and not has_ratio:
            weights["contact"] = 1.0
        if weights.get("contact", 1.0) == 0 and weights.get("free_motion", 1.0) == 0:
            weights["free_motion"] = 1.0
    kc = body.get("kc")
    if (
        isinstance(kc, dict)
        and isinstance(kc.get("min"), float | int)
        and isinstance(kc.get("max"), float | int)
        and kc["min"] > kc["max"]
    ):
        kc["min"], kc["max"] = kc["max"], kc["min"]


def _below_nyquist(body: dict[str, Any]) -> None:
    """The Llewellyn plot's axis below π/Te (the conditions repeat beyond it)."""
    pair = body.get("w_range")
    if not (isinstance(pair, list) and len(pair) == 2):
        return
    plant = body.get("plant") if isinstance(body.get("plant"), dict) else {}
    nyquist = math.pi / plant.get("te", 0.005)
    lo, hi = pair
    if hi >= nyquist:
        hi = 0.99 * nyquist
        lo = min(lo, hi / 2)
        pair[:] = [lo, hi]


SMALL_SIMULATION = 2000  # samples


def _repair_simulation(path: str, body: dict[str, Any]) -> None:
    """The rules of a simulation's request: gains for FP only, a short run, a tip that can hold."""
    if body.get("scheme") == "auto":
        body.pop("gains", None)
    if "prefix" in body and not (
        isinstance(body["prefix"], str)
        and body["prefix"].isidentifier()
        and body["prefix"].isascii()
    ):
        body["prefix"] = "lab"
    plant = body.get("plant") if isinstance(body.get("plant"), dict) else {}
    if path != "/v1/export" and body.get("experiment") is None:
        body["experiment"] = {}  # the default run's 20 s may exceed the service's samples
    exp = body.get("experiment")
    if not isinstance(exp, dict):
        return
    te = plant.get("te", 0.005)
    if isinstance(exp.get("duration"), int | float):
        exp["duration"] = min(exp["duration"], SMALL_SIMULATION * te)
    elif te < 20.0 / SMALL_SIMULATION:
        exp["duration"] = SMALL_SIMULATION * te
    op = exp.get("operator")
    force = isinstance(op, dict) and op.get("mode") == "force"
    if force and not op.get("push_force") and not op.get("pull_force"):
        op["push_force"] = 0.1
    inter = exp.get("interaction")
    if isinstance(inter, dict):
        from bilatune import sim

        if inter.get("sample_mass") and not inter.get("sample_stiffness"):
            inter["sample_mass"] = 0.0  # a mass moves only on a spring (a rule of the model)
        radius = inter.get("tip_radius", 10e-9)
        if inter.get("intermolecular_distance", 0.165e-9) >= radius:
            inter["intermolecular_distance"] = radius / 10
        kc = body.get("kc")
        if isinstance(kc, int | float) and inter.get("pull_off") is not None:
            # At least what holds the tip right after pull-in (DMT's own always does).
            keep = {k: v for k, v in inter.items() if k != "pull_off"}
            ts = sim.TipSample(sim.Interaction(**keep), float(kc), 1.0)
            need = float(kc) * (ts.zb_snap - ts.a0)
            inter["pull_off"] = max(inter["pull_off"], 2.0 * need)


def _bound_sizes(body: dict[str, Any]) -> None:
    kc = body.get("kc")
    if isinstance(kc, list):
        del kc[SMALL_SWEEP:]
    elif isinstance(kc, dict) and isinstance(kc.get("num"), int | float):
        kc["num"] = min(int(kc["num"]), SMALL_SWEEP)
    if isinstance(body.get("points"), int | float):  # a Pareto front's points
        body["points"] = min(int(body["points"]), SMALL_FRONT)
    plant = body.get("plant")
    if isinstance(plant, dict) and isinstance(plant.get("delay"), int | float):
        # Each item with a delay is a finite-plant solve whose polynomials grow with it.
        plant["delay"] = min(int(plant["delay"]), SMALL_DELAY)


@schema.hook
def map_case(context: schemathesis.HookContext, case: schemathesis.Case) -> schemathesis.Case:
    meta = case.meta
    if meta is None or not meta.generation.mode.is_positive or not isinstance(case.body, dict):
        return case
    _repair_plant(case.body)
    _repair_band(case.body)
    _repair_uncertainty(case.body)
    _repair_rules(case.path, case.body)
    for key in ("w_range", "ad_range", "af_range"):
        _repair_range(case.body.get(key))
    if case.path == "/v1/plots/llewellyn":
        _below_nyquist(case.body)
    if case.path in (
        "/v1/sweep",
        "/v1/sweeps",
        "/v1/plots/sweep",
        "/v1/pareto",
        "/v1/plots/pareto",
    ):
        _bound_sizes(case.body)
    if case.path in ("/v1/simulate", "/v1/export", "/v1/plots/approach"):
        _repair_simulation(case.path, case.body)
    return case


@schema.hook
def filter_failure(
    context: schemathesis.HookContext, failure: Any, case: schemathesis.Case, response: Any
) -> bool:
    """Keep every failure but a 422 'nothing to plot' or 'no gains to run' (infeasible), and
    a 422 to a record the schema admits that cannot be identified (too short, constant,
    text in a CSV string: /v1/identify/*, whose checks name the column)."""
    infeasible = (b"urn:bilatune:infeasible-plot", b"urn:bilatune:infeasible-tuning")
    if response.status_code == 422 and any(t in response.content for t in infeasible):
        return False
    record = case.path.startswith("/v1/identify/")
    return not (
        record and response.status_code == 422 and b"urn:bilatune:invalid-input" in response.content
    )


def _wait_ready() -> None:
    pool = getattr(app.state, "pool", None)
    if pool is not None and pool.ready:
        return
    with asgi.get_client(app) as client:  # starts the lifespan if it is not running
        t0 = time.monotonic()
        while client.get("http://testserver/readyz").status_code != 200:
            assert time.monotonic() - t0 < 120, "the service did not get ready"
            time.sleep(0.02)


# `make test` draws the same examples on every run, so that a red suite means a change broke
# something; BILATUNE_FUZZ=N draws N new examples per operation, to look for new defects.
FUZZ = int(os.environ.get("BILATUNE_FUZZ", "0") or 0)


def _settings(examples: int) -> Any:
    return settings(
        max_examples=FUZZ or examples,
        derandomize=not FUZZ,
        database=None,
        deadline=None,
        suppress_health_check=[HealthCheck.too_slow, HealthCheck.filter_too_much],
    )


@schema.exclude(path_regex="^/v1/plots/").parametrize()
@_settings(EXAMPLES_PER_OPERATION)
def test_api(case: schemathesis.Case) -> None:
    _wait_ready()
    case.call_and_validate(headers=AUTH, timeout=CALL_TIMEOUT)


@schema.include(path_regex="^/v1/plots/").parametrize()
@_settings(EXAMPLES_PER_PLOT)
def test_plots(case: schemathesis.Case) -> None:
    _wait_ready()
    case.call_and_validate(headers={**AUTH, "Accept": "application/json"}, timeout=CALL_TIMEOUT)
