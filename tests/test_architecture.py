"""The layers of team_planner keep their floors: who may import whom, read from every module's imports with ``ast``.

Every layer is a subpackage of the one import root ``team_planner``: ``planning`` (the pure core) on
the ground, the process shells above it, ``cli`` (the ``team-planner`` command) on the top floor.
docs/layout.md's table and docs/architecture.md state the same rules in words. Imports are
collected everywhere in a module (a function-level import ties two modules as much as one at the
top), and ``from package import name`` counts as an import of ``package.name`` when that is a module.
"""

from __future__ import annotations

import ast
from pathlib import Path

import team_planner

ROOT = Path(team_planner.__file__).parent.parent
PACKAGE = "team_planner"  # the one import root: every module of the project is under it
# what each layer may import from the project, by layer (see layer_of) or by module; "root" is
# team_planner/__init__.py, which imports nothing
MAY_IMPORT = {
    "root": set(),
    "planning": {"planning"},
    "transport": {"transport", "team_planner.planning.protocol"},
    "world_model": {"world_model", "transport", "planning"},
    "agents": {"agents", "transport", "planning"},
    "recorder": {"recorder", "transport", "planning"},
    "team": {"team", "agents", "world_model", "transport", "planning"},
    "benchmarks": {"benchmarks", "client", "team", "recorder", "agents", "world_model", "transport", "planning"},
    "client": {"transport", "planning"},  # a team's own strategy's library: a shell of its own
    "cli": {"cli", "client", "benchmarks", "team", "recorder", "agents", "world_model", "transport", "planning"},
}


def modules() -> dict[str, Path]:
    """Every module of the project by dotted name (a package by its own name)."""
    found = {}
    for path in (ROOT / PACKAGE).rglob("*.py"):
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
    """The layer a module belongs to: the subpackage of team_planner it is in."""
    parts = module.split(".")
    assert parts[0] == PACKAGE, module
    if len(parts) == 1:
        return "root"
    if parts[1] == "__main__":
        return "cli"  # `python -m team_planner` only hands over to the command
    return parts[1]


def in_layer(module: str, layer: str) -> bool:
    return module.split(".")[:2] == [PACKAGE, layer]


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
    assert "team_planner.transport" in edges["team_planner.agents.process"]
    robust = edges["team_planner.planning.robust"]
    assert "team_planner.planning.jit_paper" in robust, "function-level imports count (warm_up's)"


OLD_ROOTS = {"agents", "world_model", "transport", "recorder", "team", "benchmarks"}  # before they were nested


def test_every_module_is_under_the_one_import_root():
    """No top-level package beside team_planner (a wheel installs one name: see test_wheel), and no
    import of a layer by its old top-level name."""
    beside = sorted(
        p.name for p in ROOT.iterdir() if (p / "__init__.py").is_file() and p.name not in (PACKAGE, "tests")
    )
    assert not beside, f"packages beside {PACKAGE}/: {beside}"
    old = {m: sorted(n for n in imported_names(m, p) if n.split(".")[0] in OLD_ROOTS) for m, p in modules().items()}
    assert not {m: n for m, n in old.items() if n}


def test_only_transport_imports_zenoh():
    zenoh = third_party_importers("zenoh")
    assert zenoh and all(in_layer(m, "transport") for m in zenoh), sorted(zenoh)


def test_only_the_recorder_imports_rerun():
    rerun = third_party_importers("rerun")
    assert rerun and all(in_layer(m, "recorder") for m in rerun), sorted(rerun)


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


def test_the_core_imports_nothing_above_it():
    """planning is the ground floor: it imports only its own modules (and test_purity: no I/O)."""
    offenders = {
        module: sorted(t for t in targets if not in_layer(t, "planning"))
        for module, targets in graph().items()
        if in_layer(module, "planning")
    }
    assert not {m: t for m, t in offenders.items() if t}


def test_the_command_room_imports_down_only():
    """cli is the top floor: nothing else imports it, and it imports only itself and the layers below."""
    edges = graph()
    into_cli = {m: sorted(t for t in ts if layer_of(t) == "cli") for m, ts in edges.items() if layer_of(m) != "cli"}
    assert not {m: t for m, t in into_cli.items() if t}, "imports of the command layer from below it"
    below = set(MAY_IMPORT) - {"root", "cli"}
    assert MAY_IMPORT["cli"] == below | {"cli"}
    assert all("cli" not in allowed for layer, allowed in MAY_IMPORT.items() if layer != "cli")


def test_the_layers_themselves_stand_on_floors():
    """The rule table is a stack, not a web: no two layers may import each other, round any loop."""
    layers = {layer: {a for a in allowed if a in MAY_IMPORT} - {layer} for layer, allowed in MAY_IMPORT.items()}
    assert all(circle_from(layer, layers) is None for layer in layers)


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
