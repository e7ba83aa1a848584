"""The embedded worker pool gives each worker process its own numba cache directory; a
remote scheduler beyond loopback needs TLS."""

import os

import pytest

from service.runner.executor import local_client


def _cache_dir():
    import numba

    return os.environ["NUMBA_CACHE_DIR"], numba.config.CACHE_DIR, os.getpid()


def test_each_worker_has_its_own_numba_cache(tmp_path, monkeypatch):
    monkeypatch.setenv("BONDCAL_NUMBA_CACHE", str(tmp_path))
    with local_client(workers=2) as client:
        answers = client.run(_cache_dir)
    folders = {env for env, live, _ in answers.values()}
    assert len(folders) == 2 and len({pid for _, _, pid in answers.values()}) == 2
    for env, live, _ in answers.values():
        assert env == live and os.path.dirname(env) == str(tmp_path)
        assert os.path.isdir(env)


@pytest.mark.parametrize("address", ["tcp://10.0.0.7:8786", "tcp://scheduler:8786",
                                     "ws://127.0.0.1:8786"])
def test_a_plaintext_scheduler_beyond_loopback_is_refused(address, capsys):
    from service.cli.main import main
    from service.runner.executor import InsecureSchedulerError, security_for

    with pytest.raises(InsecureSchedulerError, match="only tls://"):
        security_for(address)
    assert main(["serve", "--scheduler", address, "--database", "sqlite://"]) == 2
    assert "only tls://" in capsys.readouterr().err


def test_tls_needs_all_three_files(tmp_path, monkeypatch):
    from service.runner.executor import InsecureSchedulerError, security_for

    for name in ("ca", "cert", "key"):
        (tmp_path / name).write_text("-----BEGIN-----")
    monkeypatch.setenv("BONDCAL_DASK_TLS_CA_FILE", str(tmp_path / "ca"))
    monkeypatch.setenv("BONDCAL_DASK_TLS_CERT", str(tmp_path / "cert"))
    monkeypatch.delenv("BONDCAL_DASK_TLS_KEY", raising=False)
    with pytest.raises(InsecureSchedulerError, match="BONDCAL_DASK_TLS_KEY"):
        security_for("tls://scheduler.lab:8786")
    monkeypatch.setenv("BONDCAL_DASK_TLS_KEY", str(tmp_path / "key"))
    security = security_for("tls://scheduler.lab:8786")
    assert security.require_encryption and security.tls_client_key == str(tmp_path / "key")
    assert security_for("tcp://127.0.0.1:8786") is None


def test_a_loopback_name_is_resolved_once_and_dask_connects_to_that_address(monkeypatch):
    """A stand-in resolver answers 127.0.0.1 for localhost at the check and 192.0.2.1
    (TEST-NET-1) afterwards, as a DNS rebinding would: the client still reaches the real
    scheduler on 127.0.0.1, because it connects to the address checked."""
    import socket
    import subprocess
    import sys
    import time

    import dask

    from service.runner.executor import remote_client
    from tests.conftest import ROOT
    from tests.service.server import free_port

    port = free_port()
    scheduler = subprocess.Popen([sys.executable, "-m", "service.cli", "scheduler", "--host",
                                  "127.0.0.1", "--port", str(port)], cwd=ROOT,
                                 stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    real = socket.getaddrinfo
    answers = []

    def rebinding(host, *args, **kwargs):
        if host != "localhost":
            return real(host, *args, **kwargs)
        answers.append("127.0.0.1" if not answers else "192.0.2.1")
        return [(socket.AF_INET, socket.SOCK_STREAM, 6, "", (answers[-1], port))]

    try:
        deadline = time.monotonic() + 60
        while time.monotonic() < deadline:
            try:
                socket.create_connection(("127.0.0.1", port), timeout=1).close()
                break
            except OSError:
                time.sleep(0.2)
        monkeypatch.setattr(socket, "getaddrinfo", rebinding)
        with dask.config.set({"distributed.comm.timeouts.connect": "10s"}):
            with remote_client(f"tcp://localhost:{port}") as client:
                assert client.scheduler.address == f"tcp://127.0.0.1:{port}"
                assert client.scheduler_info()["address"] == f"tcp://127.0.0.1:{port}"
        assert answers == ["127.0.0.1"]
    finally:
        scheduler.terminate()
        scheduler.wait(30)


def test_the_cluster_roles_listen_and_connect_where_they_checked(monkeypatch):
    import socket

    from service.cli.cluster import scheduler_command, worker_command

    answers = iter(["127.0.0.2", "127.0.0.3"])
    monkeypatch.setattr(socket, "getaddrinfo", lambda host, *a, **k: [
        (socket.AF_INET, socket.SOCK_STREAM, 6, "", (next(answers), 0))])
    command = scheduler_command("localhost", 8786)
    assert command[command.index("--host") + 1] == "127.0.0.2"
    assert worker_command("tcp://localhost:8786", 1, None)[2] == "tcp://127.0.0.3:8786"
