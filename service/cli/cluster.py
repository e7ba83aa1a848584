"""``bondcal scheduler``, ``bondcal worker`` and ``bondcal health``: the cluster roles of the
one container image.

The scheduler and workers are Dask's own (``dask scheduler``, ``dask worker``), started
with bondcal's settings: Dask never re-runs a task whose worker died (the run queue does,
with a new attempt), one thread per worker process, no dashboard, and TLS from the files
named by ``BONDCAL_DASK_TLS_CA_FILE``, ``BONDCAL_DASK_TLS_CERT`` and ``BONDCAL_DASK_TLS_KEY``.
A plain ``tcp://`` address is accepted on loopback only.
"""

from __future__ import annotations

import os
import shutil
import sys

import httpx

from service.cli.options import DEFAULT_URL
from service.runner.executor import (
    TLS_FILES,
    InsecureSchedulerError,
    is_loopback,
    pinned_address,
    scheduler_connection,
)

NO_DASK_RETRIES = {"DASK_DISTRIBUTED__SCHEDULER__ALLOWED_FAILURES": "0"}


def _dask() -> str:
    beside = os.path.join(os.path.dirname(sys.executable), "dask")
    return beside if os.path.exists(beside) else (shutil.which("dask") or "dask")


def tls_flags() -> list[str]:
    """Dask's ``--tls-*`` flags for the files in the environment (none if unset)."""
    flags = {"ca_file": "--tls-ca-file", "cert": "--tls-cert", "key": "--tls-key"}
    return [item for key, name in TLS_FILES.items() if os.environ.get(name)
            for item in (flags[key], os.environ[name])]


def scheduler_command(host: str, port: int) -> list[str]:
    """The ``dask scheduler`` command line of ``bondcal scheduler``."""
    protocol = "tls" if tls_flags() else "tcp"
    if protocol == "tcp" and not is_loopback(host):
        raise InsecureSchedulerError(f"scheduler on {host}: beyond loopback it needs TLS "
                                     f"({', '.join(TLS_FILES.values())})")
    if protocol == "tcp":  # listen where the check said: localhost resolved once, here
        host = pinned_address(host)
    return [_dask(), "scheduler", "--host", host, "--port", str(port), "--protocol",
            protocol, "--no-dashboard", *tls_flags()]


def worker_command(scheduler: str, nworkers: int | None, name: str | None) -> list[str]:
    """The ``dask worker`` command line of ``bondcal worker``."""
    scheduler, _ = scheduler_connection(scheduler)
    command = [_dask(), "worker", scheduler, "--nthreads", "1",
               "--nworkers", str(nworkers or os.cpu_count() or 1), "--no-dashboard",
               *tls_flags()]
    return command + (["--name", name] if name else [])


def cmd_scheduler(args) -> int:
    """``bondcal scheduler``: a Dask scheduler with bondcal's settings (replaces itself)."""
    return _exec(lambda: scheduler_command(args.host, args.port))


def cmd_worker(args) -> int:
    """``bondcal worker``: Dask worker processes of one thread each (replaces itself)."""
    return _exec(lambda: worker_command(args.scheduler, args.nworkers, args.name))


def _exec(build) -> int:
    try:
        command = build()
    except (InsecureSchedulerError, OSError) as err:
        print(f"error: {err}", file=sys.stderr)
        return 2
    os.execve(command[0], command, {**os.environ, **NO_DASK_RETRIES})
    return 0


def cmd_health(args) -> int:
    """``bondcal health``: exit 0 when the service at ``--url`` answers /health with 200."""
    try:
        ok = httpx.get(f"{args.url.rstrip('/')}/health", timeout=args.timeout).status_code == 200
    except httpx.HTTPError:
        ok = False
    return 0 if ok else 1


def add_commands(sub) -> None:
    """Register ``scheduler``, ``worker`` and ``health`` on the ``bondcal`` parser."""
    scheduler = sub.add_parser("scheduler", help="a Dask scheduler for bondcal workers")
    scheduler.add_argument("--host", default="127.0.0.1",
                           help="address to listen on (default 127.0.0.1; beyond loopback "
                                "TLS is required)")
    scheduler.add_argument("--port", type=int, default=8786, help="port (default 8786)")
    scheduler.set_defaults(handler=cmd_scheduler)
    worker = sub.add_parser("worker", help="Dask worker processes for a bondcal scheduler")
    worker.add_argument("scheduler", help="tls://HOST:PORT (tcp:// on loopback only)")
    worker.add_argument("--nworkers", type=int, help="processes (default: one per core)")
    worker.add_argument("--name", help="worker name; a stable one keeps its numba cache")
    worker.set_defaults(handler=cmd_worker)
    health = sub.add_parser("health", help="exit 0 if the service answers /health")
    health.add_argument("--url", default=DEFAULT_URL,
                        help=f"the service (default {DEFAULT_URL})")
    health.add_argument("--timeout", type=float, default=5.0,
                        help="seconds to wait for the answer (default 5)")
    health.set_defaults(handler=cmd_health)
