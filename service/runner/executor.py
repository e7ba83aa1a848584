"""Dask clients for the embedded worker pool and for an existing cluster.

Embedded: a ``LocalCluster`` of worker processes, one thread each, on
loopback.  Scale-out: a client of ``tcp://HOST:PORT``.  Dask must not re-run a
task whose worker died (``allowed-failures = 0``): the run queue decides about
retries, so that a retried run carries a new attempt number and a new lease.

Every worker gets its own numba cache directory (``$BONDCAL_NUMBA_CACHE/<worker name>``,
default ``~/.cache/bondcal/numba``), so that workers never write the same cache file at
once; a worker whose name is stable (the embedded pool's 0, 1, …; ``dask worker --name``)
finds its compiled kernels again after a restart.
"""

from __future__ import annotations

import ipaddress
import os
import re
import socket
from pathlib import Path
from urllib.parse import urlsplit

import dask
from distributed import Client, LocalCluster
from distributed.diagnostics.plugin import WorkerPlugin
from distributed.security import Security

DASK_SETTINGS = {"distributed.scheduler.allowed-failures": 0}


def numba_cache_root() -> Path:
    """Where the per-worker numba caches live."""
    return Path(os.environ.get("BONDCAL_NUMBA_CACHE",
                               Path.home() / ".cache" / "bondcal" / "numba"))


class NumbaCachePerWorker(WorkerPlugin):
    """Point numba's cache at a directory of this worker's own, before dem_core compiles."""

    name = "bondcal-numba-cache"

    def __init__(self, root: str):
        self.root = root

    def setup(self, worker) -> None:
        """Set NUMBA_CACHE_DIR (and numba's live config) for this worker process."""
        folder = Path(self.root) / re.sub(r"[^A-Za-z0-9_.-]", "_", str(worker.name))
        folder.mkdir(parents=True, exist_ok=True)
        os.environ["NUMBA_CACHE_DIR"] = str(folder)
        import numba

        numba.config.CACHE_DIR = str(folder)


def _prepared(client: Client) -> Client:
    client.register_plugin(NumbaCachePerWorker(str(numba_cache_root())))
    return client


def local_client(workers: int | None = None) -> Client:
    """A client of a new loopback ``LocalCluster`` with ``workers`` processes (default: cores)."""
    with dask.config.set(DASK_SETTINGS):
        cluster = LocalCluster(n_workers=workers or os.cpu_count() or 1, threads_per_worker=1,
                               processes=True, host="127.0.0.1", dashboard_address=None)
        return _prepared(Client(cluster))


class InsecureSchedulerError(ValueError):
    """A scheduler beyond loopback was named without TLS (or TLS is half configured)."""


TLS_FILES = {"ca_file": "BONDCAL_DASK_TLS_CA_FILE", "cert": "BONDCAL_DASK_TLS_CERT",
             "key": "BONDCAL_DASK_TLS_KEY"}


LOOPBACK_NAME = "localhost"


def is_loopback(host: str) -> bool:
    """Is ``host`` loopback by address: an IP literal in 127.0.0.0/8 or ``::1`` (brackets
    allowed), or the name ``localhost``? No other name is, whatever it resolves to: a DNS
    answer may change between this check and the connection (DNS rebinding)."""
    if host.lower().rstrip(".") == LOOPBACK_NAME:
        return True
    try:
        return ipaddress.ip_address(host.strip("[]")).is_loopback
    except ValueError:
        return False


def pinned_address(host: str) -> str:
    """The IP literal to bind or connect to for ``host``, resolved once: what was checked
    is what is used. A literal is returned as it is; a name takes its first IPv4 answer
    (else its first answer). Raises OSError when the name does not resolve, or when
    ``localhost`` resolves beyond loopback."""
    bare = host.strip("[]")
    try:
        return str(ipaddress.ip_address(bare))
    except ValueError:
        pass
    answers = [info[4][0].split("%")[0] for info in socket.getaddrinfo(bare, None)]
    address = next((a for a in answers if ":" not in a), answers[0])
    if is_loopback(host) and not ipaddress.ip_address(address).is_loopback:
        raise OSError(f"{host} resolves to {address}, beyond loopback")
    return address


def url_host(literal: str) -> str:
    """An IP literal as it stands in a URL: IPv6 in brackets."""
    return f"[{literal}]" if ":" in literal else literal


def _host_port(address: str) -> tuple[str, str, int | None]:
    """(scheme, host, port) of ``scheme://host:port`` (host without brackets)."""
    parts = urlsplit(address)
    try:
        port = parts.port
    except ValueError as err:
        raise InsecureSchedulerError(f"scheduler {address}: {err}") from err
    return parts.scheme, parts.hostname or "", port


def security_for(address: str) -> Security | None:
    """The Dask security settings that ``address`` needs, or a refusal.

    ``tls://`` needs the CA, certificate and key files named by ``BONDCAL_DASK_TLS_CA_FILE``,
    ``BONDCAL_DASK_TLS_CERT`` and ``BONDCAL_DASK_TLS_KEY``.  Plain ``tcp://`` is accepted
    only on loopback by address (127.0.0.0/8, ::1, localhost; see :func:`is_loopback`):
    runs and results would otherwise cross the network readable and forgeable by anyone
    on it.
    """
    scheme, host, _ = _host_port(address)
    if scheme == "tls":
        files = {key: os.environ.get(name) for key, name in TLS_FILES.items()}
        missing = [TLS_FILES[k] for k, v in files.items() if not v or not Path(v).is_file()]
        if missing:
            raise InsecureSchedulerError(f"scheduler {address}: TLS needs the files named by "
                                         f"{', '.join(missing)}")
        return Security(tls_ca_file=files["ca_file"], tls_client_cert=files["cert"],
                        tls_client_key=files["key"], require_encryption=True)
    if scheme == "tcp" and is_loopback(host):
        return None
    raise InsecureSchedulerError(f"scheduler {address}: only tls:// is accepted beyond "
                                 "loopback (see docs/scale-out.md)")


def scheduler_connection(address: str) -> tuple[str, Security | None]:
    """The address to connect to and its security settings (see :func:`security_for`).
    A plain ``tcp://localhost`` is pinned to the address ``localhost`` resolves to once,
    so that the connection goes where the check said; a TLS address keeps its name (TLS
    checks the certificate against it)."""
    security = security_for(address)
    if security is not None:
        return address, security
    scheme, host, port = _host_port(address)
    return (f"{scheme}://{url_host(pinned_address(host))}"
            + (f":{port}" if port is not None else "")), None


def remote_client(address: str) -> Client:
    """A client of an existing Dask scheduler at ``address`` (TLS beyond loopback)."""
    address, security = scheduler_connection(address)
    with dask.config.set(DASK_SETTINGS):
        return _prepared(Client(address, security=security))
