"""Peer DEM codes (LIGGGHTS, Yade) on the benchmark problems of
``benchmarks/peer_inputs/problems.json``.

``run_peers()`` runs every installed peer's input for each problem in a fresh
temporary directory, under a timeout, and parses the timing the peer prints::

    {"liggghts": {"granular": {"particle_steps_per_s": ..., "wall_s": ..., "version": ...}},
     "yade": {"granular": {...}, "bonded_beam": {"bond_updates_per_s": ..., ...}}}

A peer that is not installed (``shutil.which`` finds none of its binaries) is
absent from the result, and so is a problem a peer has no input for (Debian's
LIGGGHTS 3.8 has no bond model, so it has no ``bonded_beam``).  A run that
fails or times out gives ``{"error": ...}`` for that problem instead of a
figure; nothing here raises for a peer's failure.

``python -m benchmarks.peers [--repeats 3] [--threads 1]`` prints the JSON.
With ``repeats > 1`` each figure is the median of the runs, and ``runs`` holds
every run's figure and sanity output.  ``threads`` is the number of MPI
processes for LIGGGHTS (``mpirun -np``) and of OpenMP threads for Yade (``-j``).
"""

from __future__ import annotations

import argparse
import json
import os
import re
import resource
import shlex
import shutil
import signal
import statistics
import subprocess
import tempfile
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

INPUTS = Path(__file__).resolve().parent / "peer_inputs"
PROBLEMS_FILE = INPUTS / "problems.json"
DEFAULT_TIMEOUT_S = 1800.0

FIGURES = {"granular": "particle_steps_per_s", "bonded_beam": "bond_updates_per_s"}


class PeerRunError(RuntimeError):
    """A peer's run failed, timed out, or printed no timing."""


@dataclass(frozen=True)
class Peer:
    """How to run one peer code and read its timing."""

    name: str
    binaries: tuple[str, ...]
    inputs: dict[str, str]  # problem -> input path relative to peer_inputs/
    command: Callable[[str, Path, int], list[str]]
    parse: Callable[[str, str], dict]

    def binary(self) -> str | None:
        for name in self.binaries:
            found = shutil.which(name)
            if found:
                return found
        return None


# ---------------------------------------------------------------- LIGGGHTS

_LOOP = re.compile(
    r"Loop time of\s+(\S+)\s+on\s+(\d+)\s+procs\s+for\s+(\d+)\s+steps\s+with\s+(\d+)\s+atoms")
_LIGGGHTS_VERSION = re.compile(r"LIGGGHTS\s+\(Version\s+([^,)]+)")
_SANITY = re.compile(r"^BONDCAL_SANITY\s+(.*)$", re.MULTILINE)


def _liggghts_command(binary: str, script: Path, threads: int) -> list[str]:
    base = [binary, "-in", script.name, "-echo", "none", "-log", "log.liggghts", "-nocite"]
    if threads <= 1:
        return base
    mpirun = shutil.which("mpirun") or shutil.which("mpiexec")
    if mpirun is None:
        raise PeerRunError("threads > 1 needs mpirun for LIGGGHTS, and none is installed")
    return [mpirun, "-np", str(threads), *base]


def _liggghts_parse(problem: str, output: str) -> dict:
    loops = _LOOP.findall(output)
    if not loops:
        raise PeerRunError("no 'Loop time of ...' line in LIGGGHTS output")
    loop_s, procs, steps, atoms = loops[-1]  # the last run is the timed one
    wall_s, steps_i, atoms_i = float(loop_s), int(steps), int(atoms)
    version = _LIGGGHTS_VERSION.search(output)
    result = {
        FIGURES[problem]: atoms_i * steps_i / wall_s,
        "wall_s": wall_s,
        "steps": steps_i,
        "particles": atoms_i,
        "threads": int(procs),
        "version": version.group(1).strip() if version else "",
    }
    sanity = _SANITY.findall(output)
    if sanity:
        words = sanity[-1].split()
        fields = {key: float(value) for key, value in zip(words[::2], words[1::2], strict=False)}
        result["mean_contacts"] = fields.get("mean_contacts")
        result["bounds_min"] = [fields.get("xmin"), fields.get("ymin"), fields.get("zmin")]
        result["bounds_max"] = [fields.get("xmax"), fields.get("ymax"), fields.get("zmax")]
        result["inside_box"] = _granular_inside(result["bounds_min"], result["bounds_max"])
    return result


def _granular_inside(lo: list, hi: list) -> bool | None:
    if None in lo or None in hi:
        return None
    problem = json.loads(PROBLEMS_FILE.read_text())["granular"]
    radius = 0.5 * problem["particles"]["diameter"]
    box = max(w["point"][0] for w in problem["walls"])
    return bool(min(lo) >= -radius and hi[0] <= box + radius and hi[1] <= box + radius)


# ---------------------------------------------------------------- Yade

def _yade_command(binary: str, script: Path, threads: int) -> list[str]:
    return [binary, "-n", f"-j{max(1, threads)}", "-x", script.name]


def _yade_parse(problem: str, output: str) -> dict:
    for line in reversed(output.splitlines()):
        line = line.strip()
        if line.startswith("{") and '"code"' in line:
            try:
                record = json.loads(line)
            except json.JSONDecodeError:
                continue
            if record.get("problem") == problem and FIGURES[problem] in record:
                return {key: value for key, value in record.items()
                        if key not in ("code", "problem")}
    raise PeerRunError("no JSON result line in Yade output")


PEERS = (
    Peer("liggghts", ("liggghts", "lmp_liggghts"), {"granular": "liggghts/granular.in"},
         _liggghts_command, _liggghts_parse),
    Peer("yade", ("yade", "yadedaily"),
         {"granular": "yade/granular.py", "bonded_beam": "yade/bonded_beam.py"},
         _yade_command, _yade_parse),
)


# ---------------------------------------------------------------- running

def _cpu_busy_fraction(interval_s: float = 2.0) -> float | None:
    """Share of all this machine's CPU time that was busy over ``interval_s`` (Linux)."""
    def sample() -> tuple[int, int]:
        fields = [int(v) for v in Path("/proc/stat").read_text().split("\n")[0].split()[1:]]
        idle = fields[3] + (fields[4] if len(fields) > 4 else 0)
        return sum(fields[:8]), idle
    try:
        total0, idle0 = sample()
        time.sleep(interval_s)
        total1, idle1 = sample()
    except (OSError, ValueError, IndexError):
        return None
    total = total1 - total0
    return None if total <= 0 else 1.0 - (idle1 - idle0) / total


def _wait_until_idle(settle_s: float, busy_below: float = 0.1) -> float | None:
    """Wait (at most ``settle_s``) until other work uses under ``busy_below`` of the CPUs."""
    deadline = time.monotonic() + settle_s
    busy = _cpu_busy_fraction(0.5)
    while busy is not None and busy >= busy_below and time.monotonic() < deadline:
        busy = _cpu_busy_fraction(2.0)
    return busy


def _run_once(peer: Peer, binary: str, problem: str, threads: int, timeout_s: float,
              settle_s: float = 0.0) -> dict:
    with tempfile.TemporaryDirectory(prefix=f"bondcal-{peer.name}-{problem}-") as tmp:
        work = Path(tmp)
        script = work / Path(peer.inputs[problem]).name
        shutil.copy(INPUTS / peer.inputs[problem], script)
        shutil.copy(PROBLEMS_FILE, work / "problems.json")
        command = peer.command(binary, script, threads)
        busy_before = _wait_until_idle(settle_s) if settle_s > 0 else _cpu_busy_fraction(0.5)
        env = dict(os.environ, BONDCAL_PROBLEMS=str(work / "problems.json"),
                   OMP_NUM_THREADS=str(max(1, threads)),
                   OMPI_ALLOW_RUN_AS_ROOT="1", OMPI_ALLOW_RUN_AS_ROOT_CONFIRM="1")
        usage0, start = resource.getrusage(resource.RUSAGE_CHILDREN), time.perf_counter()
        with subprocess.Popen(command, cwd=work, env=env, stdin=subprocess.DEVNULL,
                              stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
                              start_new_session=True) as process:
            try:
                output, _ = process.communicate(timeout=timeout_s)
            except subprocess.TimeoutExpired:
                os.killpg(process.pid, signal.SIGKILL)
                process.communicate()
                raise PeerRunError(f"timed out after {timeout_s:g} s") from None
        elapsed = time.perf_counter() - start
        usage1 = resource.getrusage(resource.RUSAGE_CHILDREN)
        if process.returncode != 0:
            tail = "\n".join(output.splitlines()[-5:])
            raise PeerRunError(f"exit status {process.returncode}: {tail}")
        result = peer.parse(problem, output)
        cpu_s = (usage1.ru_utime - usage0.ru_utime) + (usage1.ru_stime - usage0.ru_stime)
        # Other work on this machine skews the figures: the machine's busy share just
        # before the run, and the peer's CPU seconds per elapsed second over its whole
        # process (about 1 per thread when it had its cores to itself).
        result["machine_busy_before"] = busy_before
        result["process_cpu_per_elapsed"] = cpu_s / elapsed if elapsed > 0 else None
        result["command"] = shlex.join(
            [Path(command[0]).name, *command[1:]]).replace(script.name, peer.inputs[problem])
        return result


def _median_result(problem: str, runs: list[dict]) -> dict:
    figure = FIGURES[problem]
    ordered = sorted(runs, key=lambda run: run[figure])
    middle = ordered[len(ordered) // 2]
    result = dict(middle)
    result[figure] = statistics.median(run[figure] for run in runs)
    result["wall_s"] = statistics.median(run["wall_s"] for run in runs)
    if len(runs) > 1:
        result["runs"] = runs
    return result


def run_peer(name: str, problem: str, threads: int = 1,
             timeout_s: float = DEFAULT_TIMEOUT_S) -> dict | None:
    """One run of peer ``name`` on ``problem`` (None where it is not installed or has no
    input for it); raises :class:`PeerRunError` when the run fails."""
    peer = next(peer for peer in PEERS if peer.name == name)
    binary = peer.binary()
    if binary is None or problem not in peer.inputs:
        return None
    return _run_once(peer, binary, problem, threads, timeout_s)


def run_peers(problems: tuple[str, ...] | list[str] = ("granular", "bonded_beam"),
              threads: int = 1, *, repeats: int = 1,
              timeout_s: float = DEFAULT_TIMEOUT_S, settle_s: float = 0.0) -> dict:
    """Run every installed peer on ``problems``; see the module docstring for the shape.

    ``settle_s > 0`` waits, before each run, up to that many seconds for the
    machine's CPUs to be idle (under 10 % busy), so that other work skews less.
    """
    results: dict[str, dict] = {}
    for peer in PEERS:
        binary = peer.binary()
        if binary is None:
            continue
        for problem in problems:
            if problem not in peer.inputs:
                continue
            try:
                runs = [_run_once(peer, binary, problem, threads, timeout_s, settle_s)
                        for _ in range(max(1, repeats))]
                entry = _median_result(problem, runs)
            except (PeerRunError, OSError) as error:
                entry = {"error": str(error)}
            results.setdefault(peer.name, {})[problem] = entry
    return results


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--problems", nargs="+", default=list(FIGURES), choices=list(FIGURES))
    parser.add_argument("--threads", type=int, default=1)
    parser.add_argument("--repeats", type=int, default=1)
    parser.add_argument("--timeout", type=float, default=DEFAULT_TIMEOUT_S,
                        help="seconds one run may take (default %(default)s)")
    parser.add_argument("--settle", type=float, default=0.0,
                        help="seconds to wait at most for idle CPUs before each run")
    args = parser.parse_args(argv)
    print(json.dumps(run_peers(tuple(args.problems), args.threads, repeats=args.repeats,
                               timeout_s=args.timeout, settle_s=args.settle), indent=2))


if __name__ == "__main__":
    main()
