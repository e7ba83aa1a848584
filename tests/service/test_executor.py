"""The embedded worker pool gives each worker process its own numba cache directory."""

import os

from service.executor import local_client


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
