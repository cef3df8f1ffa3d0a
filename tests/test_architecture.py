"""The packages keep their layers: who may import whom, read from every module's imports with ``ast``.

The README's Layout table and docs/architecture.md state the same rules in words. Imports are
collected everywhere in a module (a function-level import ties two modules as much as one at the
top), and ``from package import name`` counts as an import of ``package.name`` when that is a module.
"""

from __future__ import annotations

import ast
from pathlib import Path

import team_planner

ROOT = Path(team_planner.__file__).parent.parent
PACKAGES = ("team_planner", "transport", "world_model", "agents", "recorder", "team", "benchmarks")
# what each layer may import from the project, by layer (see layer_of) or by module
MAY_IMPORT = {
    "core": {"core"},
    "transport": {"transport", "team_planner.protocol"},
    "world_model": {"world_model", "transport", "core"},
    "agents": {"agents", "transport", "core"},
    "recorder": {"recorder", "transport", "core"},
    "team": {"team", "agents", "world_model", "transport", "core"},
    "benchmarks": {"benchmarks", "client", "team", "recorder", "agents", "world_model", "transport", "core"},
    "client": {"transport", "core"},  # a team's own strategy's library: a shell of its own
    "cli": {"cli", "client", "benchmarks", "team", "recorder", "agents", "world_model", "transport", "core"},
}


def modules() -> dict[str, Path]:
    """Every module of the project by dotted name (a package by its own name)."""
    found = {}
    for package in PACKAGES:
        for path in (ROOT / package).rglob("*.py"):
            parts = path.relative_to(ROOT).with_suffix("").parts
            found[".".join(parts[:-1] if parts[-1] == "__init__" else parts)] = path
    return found


def imported_names(name: str, path: Path):
    """Every dotted name ``name`` imports, anywhere in the module; ``from a import b`` gives ``a.b``
    (which :func:`graph` reads as ``a`` where ``b`` is no module)."""
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            yield from (alias.name for alias in node.names)
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:  # relative: from the module's own package up
                package = name.split(".") if path.name == "__init__.py" else name.split(".")[:-1]
                base = ".".join([*package[: len(package) - node.level + 1], *([base] if base else [])])
            yield from (f"{base}.{alias.name}" for alias in node.names)


def graph() -> dict[str, set[str]]:
    """module -> the project's modules it imports (a name that is no module: its nearest package that is)."""
    found = modules()
    edges = {}
    for name, path in found.items():
        targets = set()
        for imported in imported_names(name, path):
            while imported and imported not in found:
                imported = imported.rpartition(".")[0]
            if imported and imported != name:
                targets.add(imported)
        edges[name] = targets
    return edges


def layer_of(module: str) -> str:
    """The layer a module belongs to: a top-level package, but team_planner is the core and its command shell."""
    if module in ("team_planner.cli", "team_planner.__main__") or module.startswith("team_planner.cli."):
        return "cli"  # `python -m team_planner` only hands over to the command
    if module == "team_planner.client":
        return "client"
    if module.split(".")[0] == "team_planner":
        return "core"
    return module.split(".")[0]


def third_party_importers(root_name: str) -> set[str]:
    """The project's modules that import the top-level package ``root_name``."""
    return {
        name
        for name, path in modules().items()
        if any(n.split(".")[0] == root_name for n in imported_names(name, path))
    }


def circle_from(start: str, edges: dict[str, set[str]]) -> list[str] | None:
    """A path start -> ... -> start through ``edges``, or None."""
    stack, seen = [(start, [start])], set()
    while stack:
        node, path = stack.pop()
        for nxt in sorted(edges.get(node, ())):
            if nxt == start:
                return [*path, start]
            if nxt not in seen:
                seen.add(nxt)
                stack.append((nxt, [*path, nxt]))
    return None


def test_the_graph_sees_every_package_and_its_imports():
    edges = graph()
    assert {layer_of(m) for m in edges} == set(MAY_IMPORT)
    assert "transport.session" in edges["agents.process"] or "transport" in edges["agents.process"]
    assert "team_planner.jit_paper" in edges["team_planner.robust"], "function-level imports count (warm_up's)"


def test_only_transport_imports_zenoh():
    zenoh = third_party_importers("zenoh")
    assert zenoh and all(m.startswith("transport.") for m in zenoh), sorted(zenoh)


def test_only_the_recorder_imports_rerun():
    rerun = third_party_importers("rerun")
    assert rerun and all(m == "recorder" or m.startswith("recorder.") for m in rerun), sorted(rerun)


def test_the_project_has_no_import_circle():
    edges = graph()
    circles = {}  # one path per set of modules: every member of a circle finds it
    for module in sorted(edges):
        if (circle := circle_from(module, edges)) is not None:
            circles.setdefault(frozenset(circle), " -> ".join(circle))
    assert not circles, "import circles:\n" + "\n".join(circles.values())


def test_agents_and_world_model_import_nothing_from_the_command_shell():
    offenders = {
        module: sorted(t for t in targets if layer_of(t) == "cli")
        for module, targets in graph().items()
        if layer_of(module) in ("agents", "world_model")
    }
    assert not {m: t for m, t in offenders.items() if t}


def test_each_package_imports_only_the_layers_below_it():
    offenders = {}
    for module, targets in graph().items():
        allowed = MAY_IMPORT[layer_of(module)]
        bad = sorted(
            t
            for t in targets
            if layer_of(t) not in allowed and not any(t == a or t.startswith(a + ".") for a in allowed)
        )
        if bad:
            offenders[module] = bad
    assert not offenders
