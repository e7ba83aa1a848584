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
