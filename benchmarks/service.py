"""Service benchmark: enqueue rate, status-read latency under load, dispatch overhead.

Starts ``bondcal serve`` with two local workers and the tests' stand-in
simulator (no work per run), so the figures are the service's own overhead.
"""

from __future__ import annotations

import statistics
import tempfile
import time
from pathlib import Path

import httpx

from tests.service.api.test_api import STUDY, start_server, wait_done

N_RUNS = 1000


def _user_design(n: int) -> dict:
    rows = [{"A": 5.81e11 + 4e11 * (i % 11) / 10, "B": 7.71e10, "C": 2.49e8}
            for i in range(n)]
    return {"kind": "user", "factors": ["A", "B", "C"], "runs": rows, "seed": 1}


def main() -> None:
    """Print the service figures."""
    import os

    os.environ["BONDCAL_STANDIN_DELAY_S"] = "0"
    with tempfile.TemporaryDirectory() as folder:
        process, base = start_server(Path(folder))
        try:
            with httpx.Client(base_url=base, timeout=120) as http:
                study = http.post("/api/v1/studies", json=STUDY).json()["id"]
                body = _user_design(N_RUNS)
                enqueue_s = []
                designs = []
                for _ in range(3):
                    start = time.perf_counter()
                    reply = http.post(f"/api/v1/studies/{study}/designs", json=body)
                    enqueue_s.append(time.perf_counter() - start)
                    designs.append(reply.json()["id"])
                latencies_ms = []
                while http.get(f"/api/v1/designs/{designs[-1]}").json()[
                        "finished_fraction"] < 1.0 and len(latencies_ms) < 2000:
                    start = time.perf_counter()
                    http.get(f"/api/v1/designs/{designs[0]}")
                    latencies_ms.append(1e3 * (time.perf_counter() - start))
                for design in designs:
                    wait_done(base, design, timeout_s=600)
                runs = http.get(f"/api/v1/designs/{designs[0]}/runs").json()["items"]
                overhead_ms = []
                finished = []
                for run in runs:
                    detail = http.get(f"/api/v1/runs/{run['id']}").json()
                    overhead_ms.append(1e3 * (detail["result"]["curve"]["started_unix_s"]
                                              - detail["started_unix_s"]))
                    finished.append(detail["finished_unix_s"])
        finally:
            process.terminate()
            process.wait(timeout=60)
    rate = [N_RUNS / s for s in enqueue_s]
    latencies_ms.sort()
    p99 = latencies_ms[int(0.99 * (len(latencies_ms) - 1))] if latencies_ms else float("nan")
    span_s = max(finished) - min(finished)
    print(f"enqueue a {N_RUNS}-run design: median {statistics.median(rate):.0f} runs/s "
          f"(3 designs: {', '.join(f'{r:.0f}' for r in rate)})")
    print(f"status read while {3 * N_RUNS} runs execute: median "
          f"{statistics.median(latencies_ms):.1f} ms, p99 {p99:.1f} ms "
          f"({len(latencies_ms)} reads)")
    print(f"dispatch overhead (claim -> simulator starts): median "
          f"{statistics.median(overhead_ms):.1f} ms, p99 "
          f"{sorted(overhead_ms)[int(0.99 * (len(overhead_ms) - 1))]:.1f} ms")
    print(f"throughput of one {N_RUNS}-run design on 2 workers with zero-work runs: "
          f"{N_RUNS / span_s:.0f} runs/s")


if __name__ == "__main__":
    main()
