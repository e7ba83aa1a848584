"""The layout as documented: every path the README's Layout section and docs/architecture.md
name exists, and the packages import one way only (docs/architecture.md)."""

import ast
import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
FILE = re.compile(r"(?<![\w/{])[\w.-]+(?:/[\w.-]*)+|[\w.-]+\.(?:py|md|yaml|json|lock|sh|png|j2)\b")

# Top to bottom: a module may import its own layer and those below it, never one above.
LAYERS = ["service.cli", "service.api", "service.reports", "service.workflows",
          "service.runner"]
BOTTOM = {"doe": {"doe"}, "storage": {"storage"}, "dem_core": {"dem_core"}}
OURS = ("service", "doe", "storage", "dem_core", "benchmarks", "tests")


def layout_paths() -> list[Path]:
    """Paths of the README's Layout block: names in a folder's line are inside that folder,
    names with an inner slash are from the repository root."""
    readme = (ROOT / "README.md").read_text()
    block = readme.split("## Layout\n", 1)[1].split("```\n", 2)[1]
    paths, folder = [], ROOT
    for line in block.splitlines():
        if not line.startswith(" "):
            first, _, line = line.partition(" ")
            folder = ROOT / first
            paths.append(folder)
        for name in FILE.findall(line):
            paths.append(ROOT / name if "/" in name.rstrip("/") else folder / name)
    return paths


def architecture_paths() -> list[Path]:
    """Every path in backticks in docs/architecture.md (from the repository root)."""
    text = (ROOT / "docs" / "architecture.md").read_text()
    return [ROOT / quoted for quoted in re.findall(r"`([^`]+)`", text)
            if FILE.fullmatch(quoted) and "/" in quoted]


@pytest.mark.parametrize("source", [layout_paths, architecture_paths])
def test_every_path_the_layout_docs_name_exists(source):
    paths = source()
    assert len(paths) > 10
    missing = [str(p.relative_to(ROOT)) for p in paths if not p.exists()]
    assert not missing, missing


def imports_of(path: Path) -> set[str]:
    """The modules of this repository that ``path`` imports, at any depth of its code."""
    names = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            names |= {alias.name for alias in node.names}
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            names.add(node.module)
    return {n for n in names if n.split(".")[0] in OURS}


def allowed(module: str) -> set[str]:
    """The packages and layers that ``module`` may import."""
    top = module.split(".")[0]
    if top in BOTTOM:
        return BOTTOM[top]
    layer = next(i for i, name in enumerate(LAYERS) if f"{module}.".startswith(f"{name}."))
    return {*LAYERS[layer:], *BOTTOM}


def layer_of(name: str) -> str:
    """The layer (or bottom package) that the imported ``name`` belongs to."""
    for layer in [*LAYERS, *BOTTOM]:
        if f"{name}.".startswith(f"{layer}."):
            return layer
    return name


def test_imports_point_down_the_layers_only():
    wrong = []
    for package in ["service", *BOTTOM]:
        for path in (ROOT / package).rglob("*.py"):
            module = ".".join(path.relative_to(ROOT).with_suffix("").parts)
            if module in ("service.__init__", "service"):
                continue
            permitted = allowed(module.removesuffix(".__init__"))
            wrong += [f"{module} imports {name}" for name in imports_of(path)
                      if layer_of(name) not in permitted]
    assert not wrong, wrong
