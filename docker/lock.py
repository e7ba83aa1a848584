"""Write ``docker/requirements.lock``: bondcal's runtime dependencies, pinned to the versions
installed in this environment (run ``python docker/lock.py`` in the project's .venv)."""

import re
from importlib.metadata import distribution
from pathlib import Path

from packaging.requirements import Requirement
from packaging.utils import canonicalize_name

LOCK = Path(__file__).resolve().parent / "requirements.lock"


def runtime_closure(root: str = "bondcal") -> dict[str, str]:
    """Every distribution that ``root`` needs at run time (no extras), with its version."""
    pinned: dict[str, str] = {}
    pending = [Requirement(r) for r in distribution(root).requires or []
               if "extra ==" not in r]
    while pending:
        requirement = pending.pop()
        if requirement.marker is not None and not requirement.marker.evaluate({"extra": ""}):
            continue
        name = canonicalize_name(requirement.name)
        extras = requirement.extras
        if name in pinned and not extras:
            continue
        found = distribution(name)
        pinned[name] = found.version
        for text in found.requires or []:
            child = Requirement(text)
            markers = [{"extra": e} for e in extras] or [{"extra": ""}]
            if child.marker is None or any(child.marker.evaluate(m) for m in markers):
                pending.append(Requirement(re.sub(r";.*", "", text)))
    return dict(sorted(pinned.items()))


if __name__ == "__main__":
    lines = [f"{name}=={version}" for name, version in runtime_closure().items()]
    LOCK.write_text("# bondcal's runtime dependencies, pinned (python docker/lock.py)\n"
                    + "\n".join(lines) + "\n")
    print(f"{len(lines)} pins written to {LOCK}")
