"""Property-based requests over the OpenAPI spec (schemathesis): no 5xx response.

Every operation of the live server's spec gets ``MAX_EXAMPLES`` generated
requests (valid and invalid bodies, paths and queries), derandomised so that
every run sends the same requests.  The event stream is
left out: it stays open by design until its design finishes; it has a test of
its own.
"""

import schemathesis
from hypothesis import HealthCheck, given, settings

from tests.service.server import start_server

MAX_EXAMPLES = 30


def fuzz(operation, base: str, failures: list) -> None:
    """Send generated requests to one operation; keep every 5xx."""

    @given(case=operation.as_strategy())
    @settings(max_examples=MAX_EXAMPLES, deadline=None, database=None, derandomize=True,
              suppress_health_check=list(HealthCheck))
    def call(case):
        response = case.call(base_url=base, timeout=30)
        if response.status_code >= 500:
            failures.append((operation.label, case.path_parameters, case.body,
                             response.status_code, response.text[:300]))

    call()


def test_no_generated_request_makes_the_server_fail(tmp_path):
    process, base = start_server(tmp_path)
    failures = []
    try:
        schema = schemathesis.openapi.from_url(f"{base}/openapi.json")
        operations = [result.ok() for result in schema.get_all_operations()
                      if not result.ok().path.endswith("/events")]
        assert len(operations) >= 15
        for operation in operations:
            fuzz(operation, base, failures)
    finally:
        process.terminate()
        process.wait(timeout=30)
    assert failures == []
