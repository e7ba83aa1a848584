"""docker/: the Dockerfile and compose file name paths, commands and ports that exist, and the
entry-point script works when run directly (no Docker engine runs here)."""

import os
import re
import subprocess
import tomllib
from importlib.metadata import version

import dockerfile
import pytest
import yaml
from packaging.requirements import Requirement
from packaging.utils import canonicalize_name

from service.cli.main import build_parser
from tests.conftest import ROOT

DOCKER = ROOT / "docker"
VARIABLE = re.compile(r"\$\{(\w+)(?::?[-?]([^}]*))?\}")


@pytest.fixture(scope="module")
def instructions():
    return dockerfile.parse_file(str(DOCKER / "Dockerfile"))


@pytest.fixture(scope="module")
def compose():
    return yaml.safe_load((DOCKER / "compose.yaml").read_text())


def _with_defaults(text: str) -> str:
    """``${NAME:-default}`` → default (the value compose uses when NAME is unset)."""
    return VARIABLE.sub(lambda m: m.group(2) or "", text)


def _parse(command: list[str]):
    return build_parser().parse_args([_with_defaults(part) for part in command])


def test_every_copied_path_exists_and_the_image_runs_as_a_user(instructions):
    copies = [i for i in instructions if i.cmd == "COPY" and not any(
        flag.startswith("--from") for flag in i.flags)]
    assert copies
    for instruction in copies:
        for source in instruction.value[:-1]:
            assert (ROOT / source).exists(), f"COPY {source}: no such path"
    users = [i.value[0] for i in instructions if i.cmd == "USER"]
    assert users and users[-1] not in ("root", "0")
    bases = [i.value[0] for i in instructions if i.cmd == "FROM"]
    arg = next(i.value[0] for i in instructions if i.cmd == "ARG")
    assert len(bases) >= 2 and "slim" in arg


def test_the_image_commands_and_ports_are_the_clis(instructions):
    by_cmd = {i.cmd: i for i in instructions}
    serve = _parse(list(by_cmd["CMD"].value))
    assert serve.command == "serve"
    health = list(by_cmd["HEALTHCHECK"].value)
    assert health[:2] == ["CMD", "bondcal"]
    check = _parse(health[2:])
    assert check.command == "health" and check.url.endswith(f":{serve.port}")
    exposed = {int(p) for p in by_cmd["EXPOSE"].value}
    assert {serve.port, _parse(["scheduler"]).port} <= exposed
    copied = {i.value[-1]: i.value[0] for i in instructions if i.cmd == "COPY"}
    assert copied[by_cmd["ENTRYPOINT"].value[0].join(["/usr/local/bin/", ""])] == \
        "docker/entrypoint.sh"
    volumes = set(by_cmd["VOLUME"].value)
    env = dict(zip(by_cmd["ENV"].value[::2], by_cmd["ENV"].value[1::2], strict=True))
    assert env["BONDCAL_NUMBA_CACHE"].startswith(tuple(volumes))


def test_the_lock_pins_every_runtime_dependency_within_its_range():
    pins = {}
    for line in (DOCKER / "requirements.lock").read_text().splitlines():
        if line and not line.startswith("#"):
            name, _, pinned = line.partition("==")
            pins[canonicalize_name(name)] = pinned
    project = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]
    for text in project["dependencies"]:
        requirement = Requirement(text)
        name = canonicalize_name(requirement.name)
        assert name in pins, f"{name} is not pinned in docker/requirements.lock"
        assert requirement.specifier.contains(pins[name]), f"{name}=={pins[name]} vs {text}"
        assert pins[name] == version(name), f"{name}: the lock is stale (python docker/lock.py)"


def test_the_compose_services_use_the_clis_commands_and_consistent_addresses(compose):
    services = compose["services"]
    assert {"api", "scheduler", "worker", "postgres"} <= set(services)
    api = _parse(services["api"]["command"])
    scheduler = _parse(services["scheduler"]["command"])
    worker = _parse(services["worker"]["command"])
    assert (api.command, scheduler.command, worker.command) == ("serve", "scheduler", "worker")
    assert worker.scheduler == f"tls://scheduler:{scheduler.port}"
    environment = services["api"]["environment"]
    assert environment["BONDCAL_SCHEDULER"] == worker.scheduler
    database = _with_defaults(environment["BONDCAL_DATABASE_URL"])
    assert database.startswith("postgresql+psycopg://") and "@postgres:5432/" in database
    _host_port, container_port = _with_defaults(services["api"]["ports"][0]).split(":")
    assert int(container_port) == api.port
    for name in ("api", "scheduler", "worker"):
        tls = services[name]["environment"]
        assert {"BONDCAL_DASK_TLS_CA_FILE", "BONDCAL_DASK_TLS_CERT",
                "BONDCAL_DASK_TLS_KEY"} <= set(tls)
        assert "cache:/var/cache/bondcal" in services[name]["volumes"]


def test_every_variable_of_the_compose_file_is_documented_in_the_deployment_guide():
    text = (DOCKER / "compose.yaml").read_text()
    names = {m.group(1) for m in VARIABLE.finditer(text)}
    guide = (ROOT / "docs" / "deployment.md").read_text()
    assert names and all(f"`{name}`" in guide for name in names), names


@pytest.mark.slow
def test_the_entry_point_runs_bondcal_and_makes_the_cache_folders(tmp_path):
    env = {**os.environ, "PATH": f"{ROOT / '.venv' / 'bin'}:{os.environ['PATH']}",
           "BONDCAL_NUMBA_CACHE": str(tmp_path / "numba"),
           "BONDCAL_SPECIMEN_CACHE": str(tmp_path / "specimens")}
    script = str(DOCKER / "entrypoint.sh")
    shown = subprocess.run([script, "--help"], env=env, capture_output=True, text=True,
                           timeout=60)
    assert shown.returncode == 0 and "calibrate" in shown.stdout
    assert (tmp_path / "numba").is_dir() and (tmp_path / "specimens").is_dir()
    down = subprocess.run([script, "health", "--url", "http://127.0.0.1:9", "--timeout", "1"],
                          env=env, capture_output=True, text=True, timeout=60)
    assert down.returncode == 1
