"""The layers, read from the source with `ast`: the contract at the bottom, the two nodes on it,
the tools on top, and no import circle anywhere (imports inside functions count too: a lazy
import is still a dependency)."""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
PACKAGES = ("swarm_contract", "swarm_runtime", "robot_agent", "world_server", "quietswarm", "benchmarks", "deploy")
# What each package may import of ours (itself included).
ALLOWED = {
    "swarm_contract": {"swarm_contract"},
    "swarm_runtime": {"swarm_contract", "swarm_runtime"},   # process plumbing, beside the contract
    "robot_agent": {"swarm_contract", "swarm_runtime", "robot_agent"},
    "world_server": {"swarm_contract", "swarm_runtime", "world_server"},
    "quietswarm": {"swarm_contract", "swarm_runtime", "robot_agent", "world_server", "quietswarm"},
    "benchmarks": set(PACKAGES),
    "deploy": set(PACKAGES),        # the deployment demos and their faults, on top of everything
}


def _module_name(path: Path) -> str:
    parts = list(path.relative_to(ROOT).with_suffix("").parts)
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def _modules() -> dict[str, Path]:
    return {_module_name(p): p for pkg in PACKAGES for p in sorted((ROOT / pkg).rglob("*.py"))}


def _imports(path: Path, modules: dict[str, Path]) -> set[str]:
    """Our modules this file imports, anywhere in it."""
    found = set()
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        if isinstance(node, ast.Import):
            names = [alias.name for alias in node.names]
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            # `from a import b` imports the module a.b where there is one, else a
            names = [f"{node.module}.{alias.name}" if f"{node.module}.{alias.name}" in modules
                     else node.module for alias in node.names]
        else:
            continue
        found.update(name for name in names if name.split(".")[0] in PACKAGES)
    return found


GRAPH = {name: _imports(path, _modules()) for name, path in _modules().items()}


@pytest.mark.parametrize("package", PACKAGES)
def test_each_package_imports_only_the_layers_below_it(package):
    wrong = sorted(f"{module} imports {target}" for module, targets in GRAPH.items()
                   if module.split(".")[0] == package
                   for target in targets if target.split(".")[0] not in ALLOWED[package])
    assert not wrong, "an arrow from a lower layer to a higher one:\n" + "\n".join(wrong)


def test_no_import_circle_between_modules():
    # Depth-first search; a back edge closes a circle, reported with its path.
    state: dict[str, int] = {}      # 1: on the current path, 2: done
    path: list[str] = []

    def visit(module: str) -> list[str] | None:
        state[module] = 1
        path.append(module)
        for target in sorted(GRAPH.get(module, ())):
            if state.get(target) == 1:
                return path[path.index(target):] + [target]
            if target not in state and (circle := visit(target)):
                return circle
        path.pop()
        state[module] = 2
        return None

    for module in sorted(GRAPH):
        if module not in state and (circle := visit(module)):
            pytest.fail("import circle: " + " -> ".join(circle))


def test_the_contract_is_self_contained():
    """The bottom package names what it holds, and a robot's path through it needs no numpy."""
    robot_side = {"swarm_contract.wire", "swarm_contract.keys", "swarm_contract.specs",
                  "swarm_runtime.zenoh_session", "swarm_runtime.zenoh_threads", "swarm_runtime.drop_counter"}
    for module in robot_side:
        text = _modules()[module].read_text()
        assert "import numpy" not in text, f"{module} imports numpy: robots load no numpy"
