"""The import rules of docs/architecture.md, as tests that can fail.

* The agent, link, vision and world sides never import the simulator (the same agent flies a
  real drone), and importing the package configures nothing.
* The link and the flying side of the agent import neither gymnasium nor torch (they run on a
  drone's companion computer; training is a separate side).
* Only ``uasnav.missions`` may import both the simulator and the link (it assembles them);
  the simulator never imports the link, nor the link the simulator.
* No module in ``src/`` is over 600 lines without a line in docs/architecture.md saying why.

The static rules read every ``import`` in the source, including imports inside functions: a
lazy import is still a dependency.
"""

from __future__ import annotations

import ast
import re
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
SRC = ROOT / "src" / "uasnav"
MAX_MODULE_LINES = 600

AGENT_SIDE = [
    "uasnav.agent.navigator",
    "uasnav.agent.estimator",
    "uasnav.agent.arrival",
    "uasnav.agent.policy",
    "uasnav.agent.training",
    "uasnav.link.vehicle",
    "uasnav.link.mavsdk_vehicle",
    "uasnav.link.frame_source",
    "uasnav.vision.recognizer",
    "uasnav.vision.relocalise",
    "uasnav.world.folder",
    "uasnav.world.builder",
    "uasnav.world.cache",
]

#: what flies a real drone: the link and the agent's flying side
FLYING_SIDE = [
    "uasnav.link",
    "uasnav.link.vehicle",
    "uasnav.link.mavsdk_vehicle",
    "uasnav.link.frame_source",
    "uasnav.agent",
    "uasnav.agent.navigator",
    "uasnav.agent.navigation_log",
    "uasnav.agent.estimator",
    "uasnav.agent.arrival",
    "uasnav.agent.sighting",
    "uasnav.agent.safety",
    "uasnav.agent.vision_link",
]


def _imported_modules(code: str) -> str:
    """Run ``code`` in a fresh interpreter; it prints the offending module names."""
    result = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, timeout=120, check=True
    )
    return result.stdout.strip()


def test_agent_vision_and_world_never_import_the_simulator() -> None:
    code = (
        "import importlib, sys\n"
        f"for name in {AGENT_SIDE!r}:\n"
        "    importlib.import_module(name)\n"
        "leaked = sorted(m for m in sys.modules if m == 'uasnav.sim' or m.startswith('uasnav.sim.') or m == 'pybullet')\n"
        "print(','.join(leaked))\n"
    )
    leaked = _imported_modules(code)
    assert leaked == "", f"simulator modules imported by the agent side: {leaked}"


def test_the_link_and_the_flying_agent_import_neither_gymnasium_nor_torch() -> None:
    code = (
        "import importlib, sys\n"
        f"for name in {FLYING_SIDE!r}:\n"
        "    importlib.import_module(name)\n"
        "heavy = ('gymnasium', 'torch', 'uasnav.sim', 'pybullet')\n"
        "leaked = sorted(m for m in sys.modules if m in heavy or m.startswith(tuple(h + '.' for h in heavy)))\n"
        "print(','.join(sorted({m.split('.')[0] if not m.startswith('uasnav') else m for m in leaked})))\n"
    )
    leaked = _imported_modules(code)
    assert leaked == "", f"the flying side imports {leaked}"


def test_importing_uasnav_configures_no_logging() -> None:
    code = (
        "import logging, uasnav, uasnav.agent, uasnav.link, uasnav.vision, uasnav.world, uasnav.missions\n"
        "print(len(logging.getLogger().handlers))\n"
    )
    assert _imported_modules(code) == "0"


def _module_name(path: Path) -> str:
    parts = path.relative_to(SRC.parent).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def _uasnav_imports(path: Path) -> set[str]:
    """Every ``uasnav.*`` module ``path`` imports, at any depth (absolute imports only)."""
    tree = ast.parse(path.read_text(encoding="utf-8"), filename=str(path))
    found: set[str] = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            found.update(alias.name for alias in node.names if alias.name.startswith("uasnav"))
        elif isinstance(node, ast.ImportFrom) and node.module and node.module.startswith("uasnav"):
            found.add(node.module)
            # ``from uasnav import ports`` names a module too
            found.update(f"{node.module}.{alias.name}" for alias in node.names)
    return found


def _subpackage(module: str) -> str | None:
    parts = module.split(".")
    return parts[1] if len(parts) > 1 else None


def _modules() -> dict[str, set[str]]:
    return {_module_name(path): _uasnav_imports(path) for path in sorted(SRC.rglob("*.py"))}


def test_only_missions_import_both_the_simulator_and_the_link() -> None:
    offenders = []
    for module, imports in _modules().items():
        touched = {_subpackage(name) for name in imports}
        if {"sim", "link"} <= touched and _subpackage(module) != "missions":
            offenders.append(module)
    assert offenders == [], f"modules outside uasnav.missions that import both sim and link: {offenders}"


def test_the_simulator_and_the_link_never_import_each_other() -> None:
    offenders = []
    for module, imports in _modules().items():
        side = _subpackage(module)
        other = {"sim": "link", "link": "sim"}.get(side or "")
        if other is not None and any(_subpackage(name) == other for name in imports):
            offenders.append(module)
    assert offenders == [], f"sim <-> link imports: {offenders}"


def test_lower_layers_never_import_upper_ones() -> None:
    # world and vision know no agent, link, sim or missions; agent and link no missions.
    forbidden = {
        "world": {"vision", "agent", "link", "sim", "missions"},
        "vision": {"agent", "link", "sim", "missions"},
        "link": {"agent", "missions"},
        "agent": {"sim", "missions"},
        "sim": {"agent", "vision", "missions"},
    }
    offenders = []
    for module, imports in _modules().items():
        banned = forbidden.get(_subpackage(module) or "", set())
        bad = sorted(name for name in imports if _subpackage(name) in banned)
        if bad:
            offenders.append(f"{module} -> {', '.join(bad)}")
    assert offenders == [], f"upward imports: {offenders}"


def test_long_modules_are_explained_in_the_architecture_doc() -> None:
    doc = (ROOT / "docs" / "architecture.md").read_text(encoding="utf-8")
    unexplained = []
    for path in sorted(SRC.rglob("*.py")):
        lines = len(path.read_text(encoding="utf-8").splitlines())
        relative = path.relative_to(SRC.parent.parent).as_posix()  # src/uasnav/...
        if lines > MAX_MODULE_LINES and not re.search(rf"`{re.escape(relative)}`", doc):
            unexplained.append(f"{relative} ({lines} lines)")
    assert unexplained == [], (
        f"modules over {MAX_MODULE_LINES} lines without a line in docs/architecture.md saying why "
        f"(name them as `src/uasnav/...`): {unexplained}"
    )


def _import_cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """The strongly connected groups of more than one module (Tarjan's algorithm, iteratively)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    cycles: list[list[str]] = []
    for root in sorted(graph):
        if root in index:
            continue
        work = [(root, iter(sorted(graph[root])))]
        index[root] = low[root] = len(index)
        stack.append(root)
        on_stack.add(root)
        while work:
            node, children = work[-1]
            child = next(children, None)
            if child is not None:
                if child not in index:
                    index[child] = low[child] = len(index)
                    stack.append(child)
                    on_stack.add(child)
                    work.append((child, iter(sorted(graph[child]))))
                elif child in on_stack:
                    low[node] = min(low[node], index[child])
                continue
            work.pop()
            if work:
                low[work[-1][0]] = min(low[work[-1][0]], low[node])
            if low[node] == index[node]:
                group = []
                while True:
                    member = stack.pop()
                    on_stack.discard(member)
                    group.append(member)
                    if member == node:
                        break
                if len(group) > 1:
                    cycles.append(sorted(group))
    return cycles


def test_no_import_circles() -> None:
    """Two modules that import each other (at any depth) are one concept split badly: a shared
    record module, or the function moved down, breaks the circle (issue 18: ``missions/sweep`` <->
    ``missions/sweep_exec`` through ``SweepJob``, now in ``missions/sweep_job``)."""
    modules = _modules()
    graph = {
        name: {dep for dep in imports if dep in modules and dep != name} for name, imports in modules.items()
    }
    cycles = _import_cycles(graph)
    assert cycles == [], f"import circles: {cycles}"


def test_test_module_names_are_unique() -> None:
    """The tests have no package root (rootdir imports): two ``test_x.py`` in different folders stop
    pytest at collection ("import file mismatch"), which only a whole-suite run shows."""
    seen: dict[str, Path] = {}
    clashes = []
    for path in sorted((ROOT / "tests").rglob("*.py")):
        if "third_party" in path.parts:
            continue
        if path.name in seen and path.name not in ("__init__.py", "conftest.py"):
            clashes.append(f"{seen[path.name].relative_to(ROOT)} and {path.relative_to(ROOT)}")
        seen.setdefault(path.name, path)
    assert clashes == [], f"test modules with the same name: {clashes}"


#: the base layer (docs/architecture.md): modules every subpackage may import, importing none of them
BASE_LAYER = {
    "frames",
    "errors",
    "config",
    "ports",
    "signals",
    "perturbation",
    "image_effects",
    "image_decode",
    "results_folder",
    "run_lock",
}


def test_the_base_layer_imports_no_subpackage() -> None:
    """``uasnav.results_folder`` (every command's ``--out`` rule) sits below every command's package."""
    offenders = []
    for module, imports in _modules().items():
        if _subpackage(module) not in BASE_LAYER:
            continue
        bad = sorted(name for name in imports if _subpackage(name) not in BASE_LAYER | {None, "__version__"})
        if bad:
            offenders.append(f"{module} -> {', '.join(bad)}")
    assert offenders == [], f"base modules importing a subpackage: {offenders}"
