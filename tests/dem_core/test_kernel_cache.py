"""The kernels' numba cache lives in a folder named after all their sources, so an edit of
one kernel never leaves another that inlines it compiled from the old sources."""

import os
import shutil
import subprocess
import sys
from pathlib import Path

import dem_core
from dem_core.kernels import source_digest

PRINT = ("import numba, dem_core.kernels as k; "
         "print(k.source_digest(), numba.config.CACHE_DIR)")


def digest_and_cache_of(package_parent: Path, cache: Path) -> tuple[str, str]:
    env = {**os.environ, "PYTHONPATH": str(package_parent), "NUMBA_CACHE_DIR": str(cache)}
    out = subprocess.run([sys.executable, "-c", PRINT], env=env, cwd=package_parent,
                         capture_output=True, text=True, check=True, timeout=120)
    digest, folder = out.stdout.split()
    return digest, folder


def test_an_edit_of_one_kernel_moves_the_whole_cache(tmp_path):
    copy = tmp_path / "tree"
    shutil.copytree(Path(dem_core.__file__).parent, copy / "dem_core",
                    ignore=shutil.ignore_patterns("__pycache__"))
    digest, folder = digest_and_cache_of(copy, tmp_path / "cache")
    assert digest == source_digest()
    assert folder == str(tmp_path / "cache" / digest)
    with open(copy / "dem_core" / "kernels" / "contact.py", "a") as contact:
        contact.write("\n# an edit\n")
    edited, moved = digest_and_cache_of(copy, tmp_path / "cache")
    assert edited != digest and moved == str(tmp_path / "cache" / edited)
