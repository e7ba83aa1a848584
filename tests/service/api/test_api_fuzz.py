"""Property-based requests over the OpenAPI spec (schemathesis): no 5xx response, and
every 4xx a problem body.

Every operation of the app's spec gets ``MAX_EXAMPLES`` generated requests that
fit the spec and ``MAX_NEGATIVE`` that break it (schemathesis' negative mode: wrong types,
missing fields, out-of-range values, as ``test_hostile.py`` sends by hand), derandomised
so that every run sends the same requests, to the app in process (ASGI).  The event stream
is left out: it stays open by design until its design finishes; it has a test of
its own.
"""

import pytest
import schemathesis
from hypothesis import HealthCheck, given, settings
from hypothesis.errors import Unsatisfiable
from schemathesis.generation import GenerationMode

from tests.service.inprocess import app_client

MAX_EXAMPLES = 30
MAX_NEGATIVE = 15
PROBLEM = "application/problem+json"


def fuzz(operation, failures: list, mode: GenerationMode, examples: int) -> None:
    """Send generated requests to one operation; keep every 5xx and every 4xx that is not
    a problem body."""

    @given(case=operation.as_strategy(generation_mode=mode))
    @settings(max_examples=examples, deadline=None, database=None, derandomize=True,
              suppress_health_check=list(HealthCheck))
    def call(case):
        response = case.call(timeout=30)
        kind = response.headers.get("content-type") or ""
        kind = kind if isinstance(kind, str) else ",".join(kind)  # schemathesis: a list
        plain_4xx = 400 <= response.status_code < 500 and not kind.startswith(PROBLEM)
        if response.status_code >= 500 or plain_4xx:
            failures.append((mode.value, operation.label, case.path_parameters, case.query,
                             case.body, response.status_code, response.text[:300]))

    try:
        call()
    except Unsatisfiable:
        # negative mode: an operation with nothing to break (no body, no parameter)
        assert mode is GenerationMode.NEGATIVE, operation.label


@pytest.mark.slow
def test_no_generated_request_makes_the_service_fail(tmp_path):
    failures = []
    with app_client(tmp_path) as client:
        schema = schemathesis.openapi.from_asgi("/openapi.json", client.app)
        operations = [result.ok() for result in schema.get_all_operations()
                      if not result.ok().path.endswith("/events")]
        assert len(operations) >= 15
        for operation in operations:
            fuzz(operation, failures, GenerationMode.POSITIVE, MAX_EXAMPLES)
            fuzz(operation, failures, GenerationMode.NEGATIVE, MAX_NEGATIVE)
    assert failures == []
