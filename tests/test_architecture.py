"""The import structure of the project's packages, read from the source (ast; nothing is run).

Rules, one test each:

- no import cycle between project modules (module-level, function-level and ``if TYPE_CHECKING:``
  imports all count);
- no private name of one module used in another: ``from m import _x``, an import of another
  package's ``_private`` submodule, or ``obj._x`` where ``_x`` is defined only in other project
  modules (``self``/``cls``/``super()`` attributes are the class's own business);
- tests, benchmarks and example plugins use the packages' public names only (the rule above, from outside);
- the plugin families (``sensors``, ``learners``, ``robots``) never import one another, and the
  core (``forcelfd``) imports none of them at module level.
"""

from __future__ import annotations

import ast
import functools
import dataclasses
from collections.abc import Iterable, Sequence
from pathlib import Path

import pytest

pytestmark = pytest.mark.xdist_group("test_architecture")  # one xdist worker: its module fixtures are made once

REPO = Path(__file__).resolve().parents[1]
CORE = "forcelfd"
PLUGIN_FAMILIES = ("sensors", "learners", "robots")
PACKAGES = (CORE, *PLUGIN_FAMILIES)
USERS = ("tests", "bench", "examples")
"""Folders whose code uses the packages from outside (tests, benchmarks, example plugins): public names only."""
#: Private attributes of third-party objects that some project module also defines: name -> what it is.
THIRD_PARTY_PRIVATE = {"_client": "pybullet_utils' BulletClient._client, the physics server's connection id"}


# --- reading the source ------------------------------------------------------------------------------

@dataclasses.dataclass(frozen=True)
class Module:
    """A project module: dotted name, file, whether it is a package's ``__init__``, its parsed source."""

    name: str
    path: Path
    is_package: bool
    tree: ast.Module


@dataclasses.dataclass(frozen=True)
class Import:
    """One imported project module or name, as written in ``importer`` at ``line``.

    ``module`` is the project module the statement loads; ``name`` the name taken from it with
    ``from module import name`` (None when the statement imports the module itself).
    """

    importer: str
    module: str
    name: str | None
    path: Path
    line: int
    in_function: bool

    def where(self, root: Path) -> str:
        scope = " (in a function)" if self.in_function else ""
        return f"{self.path.relative_to(root)}:{self.line}{scope}"


@dataclasses.dataclass
class Project:
    """The modules under ``root`` of ``packages`` and the imports between them."""

    root: Path
    modules: dict[str, Module]
    imports: list[Import]


def _is_private(name: str) -> bool:
    return name.startswith("_") and not name.startswith("__")


def _family(module: str) -> str:
    return module.partition(".")[0]


@functools.lru_cache(maxsize=None)
def _parse(path: Path) -> ast.Module:
    """The syntax tree of one file, parsed once per test process (the checks only read the trees)."""
    return ast.parse(path.read_text(encoding="utf-8"), str(path))


def load_project(root: Path, packages: Sequence[str] = PACKAGES) -> Project:
    """Parse every ``.py`` under ``root/<package>`` and resolve its imports of project modules."""
    modules = {}
    for package in packages:
        for path in sorted((root / package).rglob("*.py")):
            parts = list(path.relative_to(root).with_suffix("").parts)
            is_package = parts[-1] == "__init__"
            if is_package:
                parts.pop()
            name = ".".join(parts)
            modules[name] = Module(name, path, is_package, _parse(path))
    project = Project(root, modules, [])
    for module in modules.values():
        project.imports += _ImportCollector(module, modules).collect()
    return project


class _ImportCollector(ast.NodeVisitor):
    """The project imports of one module, each with its line and whether it sits in a function."""

    def __init__(self, module: Module, modules: dict[str, Module]) -> None:
        self.module, self.modules, self.depth, self.found = module, modules, 0, []

    def collect(self) -> list[Import]:
        self.visit(self.module.tree)
        return self.found

    def _function(self, node: ast.AST) -> None:
        self.depth += 1
        self.generic_visit(node)
        self.depth -= 1

    visit_FunctionDef = visit_AsyncFunctionDef = visit_Lambda = _function

    def _owner(self, dotted: str) -> str | None:
        """The project module that ``import dotted`` loads last: its longest prefix that is a module."""
        while dotted and dotted not in self.modules:
            dotted = dotted.rpartition(".")[0]
        return dotted or None

    def _add(self, node: ast.stmt, module: str | None, name: str | None) -> None:
        if module is not None and module != self.module.name:
            self.found.append(Import(self.module.name, module, name, self.module.path, node.lineno, self.depth > 0))

    def visit_Import(self, node: ast.Import) -> None:
        for alias in node.names:
            self._add(node, self._owner(alias.name), None)

    def visit_ImportFrom(self, node: ast.ImportFrom) -> None:
        base = node.module or ""
        if node.level:
            parts = self.module.name.split(".")
            if not self.module.is_package:
                parts.pop()
            parts = parts[:len(parts) - (node.level - 1)]
            base = ".".join(parts + ([base] if base else []))
        for alias in node.names:
            submodule = f"{base}.{alias.name}"
            if submodule in self.modules:
                self._add(node, submodule, None)
            else:
                self._add(node, self._owner(base), alias.name)


# --- the rules ---------------------------------------------------------------------------------------

def import_cycles(project: Project) -> list[str]:
    """One message per tangle of modules that import one another: a shortest cycle, edge by edge."""
    edges: dict[str, dict[str, Import]] = {m: {} for m in project.modules}
    for imp in project.imports:
        edges[imp.importer].setdefault(imp.module, imp)
    messages = []
    for component in _strongly_connected(edges):
        if len(component) < 2:
            continue
        start = min(component)
        cycle = _shortest_cycle(edges, start, component)
        lines = [f"import cycle: {' -> '.join(cycle)}"]
        lines += [f"    {a} imports {b} at {edges[a][b].where(project.root)}" for a, b in zip(cycle, cycle[1:])]
        if len(component) > len(cycle) - 1:
            lines.append(f"    (the tangle holds {len(component)} modules: {', '.join(sorted(component))})")
        messages.append("\n".join(lines))
    return messages


def _strongly_connected(edges: dict[str, dict[str, Import]]) -> list[set[str]]:
    """Tarjan's strongly connected components, iteratively."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    components = []
    for root in edges:
        if root in index:
            continue
        work = [(root, iter(edges[root]))]
        index[root] = low[root] = len(index)
        stack.append(root)
        on_stack.add(root)
        while work:
            v, children = work[-1]
            w = next(children, None)
            if w is not None:
                if w not in index:
                    index[w] = low[w] = len(index)
                    stack.append(w)
                    on_stack.add(w)
                    work.append((w, iter(edges[w])))
                elif w in on_stack:
                    low[v] = min(low[v], index[w])
                continue
            work.pop()
            if work:
                low[work[-1][0]] = min(low[work[-1][0]], low[v])
            if low[v] == index[v]:
                component = set()
                while True:
                    w = stack.pop()
                    on_stack.discard(w)
                    component.add(w)
                    if w == v:
                        break
                components.append(component)
    return components


def _shortest_cycle(edges: dict[str, dict[str, Import]], start: str, within: set[str]) -> list[str]:
    """``[start, ..., start]``: a shortest path from ``start`` back to itself inside ``within`` (BFS)."""
    came_from: dict[str, str] = {}
    frontier = [start]
    while frontier:
        following = []
        for v in frontier:
            for w in edges[v]:
                if w not in within:
                    continue
                if w == start:
                    back = [v]
                    while back[-1] != start:
                        back.append(came_from[back[-1]])
                    return [*reversed(back), start]
                if w not in came_from:
                    came_from[w] = v
                    following.append(w)
        frontier = following
    raise AssertionError(f"no cycle through {start} in its strongly connected component")


def private_imports(project: Project) -> list[str]:
    """``from m import _x`` of another module's name, and imports of another package's ``_private`` module."""
    messages = []
    for imp in project.imports:
        where = imp.where(project.root)
        if imp.name is not None and _is_private(imp.name):
            messages.append(f"{where}: imports the private name {imp.name} from {imp.module}")
        parts = imp.module.split(".")
        for k, part in enumerate(parts):
            package = ".".join(parts[:k])
            if _is_private(part) and not (imp.importer == package or imp.importer.startswith(package + ".")):
                messages.append(f"{where}: imports {'.'.join(parts[:k + 1])}, a private module of the package "
                                f"{package}, from outside it")
                break
    return messages


def _defined_names(tree: ast.Module) -> set[str]:
    """Names a module defines: functions, classes, assigned names, imported names, ``self.x``/``cls.x`` attributes."""
    names = set()
    for node in ast.walk(tree):
        if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef, ast.ClassDef)):
            names.add(node.name)
        elif isinstance(node, ast.Name) and isinstance(node.ctx, ast.Store):
            names.add(node.id)
        elif (isinstance(node, ast.Attribute) and isinstance(node.ctx, ast.Store) and isinstance(node.value, ast.Name)
              and node.value.id in ("self", "cls")):
            names.add(node.attr)
        elif isinstance(node, (ast.Import, ast.ImportFrom)):
            names.update((alias.asname or alias.name).partition(".")[0] for alias in node.names)
    return names


def _own_attribute(node: ast.Attribute) -> bool:
    """``self._x``, ``cls._x`` or ``super()._x``: a class reaching its own (or its bases') members."""
    value = node.value
    if isinstance(value, ast.Name):
        return value.id in ("self", "cls")
    return isinstance(value, ast.Call) and isinstance(value.func, ast.Name) and value.func.id == "super"


def private_attribute_uses(project: Project, third_party: Iterable[str] = THIRD_PARTY_PRIVATE) -> list[str]:
    """``obj._x`` where ``_x`` is defined only in other project modules and ``obj`` is not self/cls/super()."""
    defined = {name: _defined_names(m.tree) for name, m in project.modules.items()}
    owners: dict[str, set[str]] = {}
    for module, names in defined.items():
        for name in names:
            if _is_private(name):
                owners.setdefault(name, set()).add(module)
    third_party = set(third_party)
    found = []
    for name, module in project.modules.items():
        for node in ast.walk(module.tree):
            if (not isinstance(node, ast.Attribute) or not _is_private(node.attr) or _own_attribute(node)
                    or node.attr in third_party or node.attr in defined[name]):
                continue
            if node.attr in owners:
                found.append((module.path.relative_to(project.root), node.lineno,
                              f"uses {ast.unparse(node)}, private to {', '.join(sorted(owners[node.attr]))}"))
    return [f"{path}:{line}: {what}" for path, line, what in sorted(found)]


def plugin_family_imports(project: Project, families: Sequence[str] = PLUGIN_FAMILIES) -> list[str]:
    """Imports from one plugin family into another (at any level, in functions too)."""
    return [f"{imp.where(project.root)}: {imp.importer} imports {imp.module}: plugin families stay apart "
            f"(share code through the core, {CORE})"
            for imp in project.imports
            if _family(imp.importer) in families and _family(imp.module) in families
            and _family(imp.importer) != _family(imp.module)]


def core_plugin_imports(project: Project, core: str = CORE, families: Sequence[str] = PLUGIN_FAMILIES) -> list[str]:
    """Module-level imports of a plugin package by the core (the registry finds plugins at run time)."""
    return [f"{imp.where(project.root)}: the core module {imp.importer} imports the plugin module {imp.module} at "
            f"module level"
            for imp in project.imports
            if _family(imp.importer) == core and _family(imp.module) in families and not imp.in_function]


def _report(findings: list[str], what: str) -> str:
    return f"{len(findings)} {what}:\n" + "\n".join(findings)


# --- the project -------------------------------------------------------------------------------------

@pytest.fixture(scope="module")
def project() -> Project:
    return load_project(REPO)


def test_the_checker_sees_the_project(project):
    assert len(project.modules) > 40, f"found only {len(project.modules)} modules under {PACKAGES} in {REPO}"
    assert {_family(m) for m in project.modules} == set(PACKAGES)
    assert len(project.imports) > len(project.modules), "too few project imports found: is the resolution broken?"


def test_no_import_cycles(project):
    cycles = import_cycles(project)
    assert not cycles, _report(cycles, "import cycle(s); make the imports go one way")


def test_no_private_imports_across_modules(project):
    found = private_imports(project)
    assert not found, _report(found, "import(s) of another module's private names")


def test_no_private_attribute_uses_across_modules(project):
    found = private_attribute_uses(project)
    assert not found, _report(found, "use(s) of another module's private attributes")


def test_tests_benchmarks_and_examples_use_only_public_names():
    everything = load_project(REPO, (*PACKAGES, *USERS))
    found = [m for m in private_imports(everything) + private_attribute_uses(everything)
             if m.partition("/")[0] in USERS]
    assert not found, _report(found, "use(s) of a private name from tests, benchmarks or examples (make it public)")


def test_plugin_families_do_not_import_each_other(project):
    found = plugin_family_imports(project)
    assert not found, _report(found, "import(s) between plugin families")


def test_core_does_not_import_plugins_at_module_level(project):
    found = core_plugin_imports(project)
    assert not found, _report(found, "module-level import(s) of plugins by the core")


# --- the checker on a synthetic tree -----------------------------------------------------------------

SYNTHETIC = {
    "core/__init__.py": "",
    "core/base.py": "def helper():\n    from plug1 import x  # in a function: allowed\n    return x\n",
    "core/eager.py": "import plug1.x\n",
    "plug1/__init__.py": "",
    "plug1/x.py": "from plug2.y import Y\n",
    "plug1/_impl.py": "VALUE = 1\n",
    "plug1/uses_impl.py": "from plug1 import _impl\nfrom ._impl import VALUE\n",
    "plug2/__init__.py": "",
    "plug2/y.py": "from plug1._impl import VALUE\n\n\nclass Y:\n    pass\n",
    "pkg/__init__.py": "",
    "pkg/a.py": ("from typing import TYPE_CHECKING\n\nif TYPE_CHECKING:\n    from pkg.b import B\n\n_secret = 1\n\n\n"
                 "class A:\n    def __init__(self):\n        self._state, self._client = 0, None\n\n"
                 "    def _run(self):\n        return 0\n\n    def peek(self, other):\n"
                 "        return other._state + self._state\n"),
    "pkg/b.py": ("class B:\n    def make(self):\n        from pkg import a\n        return a.A()._state\n\n"
                 "    def run(self):\n        return super()._run() + self._run()\n"),
    "pkg/c.py": "from pkg.a import _secret\n\n\ndef f(client):\n    return client._client\n",
}


@pytest.fixture
def synthetic(tmp_path) -> Project:
    for rel, text in SYNTHETIC.items():
        (tmp_path / rel).parent.mkdir(parents=True, exist_ok=True)
        (tmp_path / rel).write_text(text)
    return load_project(tmp_path, ("core", "plug1", "plug2", "pkg"))


def test_checker_finds_the_synthetic_findings(synthetic):
    assert len(synthetic.modules) == len(SYNTHETIC)
    cycles = import_cycles(synthetic)
    assert len(cycles) == 1 and cycles[0].startswith("import cycle: pkg.a -> pkg.b -> pkg.a"), cycles
    assert "pkg/a.py:4" in cycles[0] and "pkg/b.py:3 (in a function)" in cycles[0], cycles

    imports = private_imports(synthetic)
    assert any("pkg/c.py:1" in m and "_secret from pkg.a" in m for m in imports), imports
    assert any("plug2/y.py:1" in m and "plug1._impl" in m for m in imports), imports
    assert not any("uses_impl" in m for m in imports), "a package's own private submodule was flagged"
    assert len(imports) == 2, imports

    uses = private_attribute_uses(synthetic, third_party=())
    assert any(m.startswith("pkg/b.py:4: uses a.A()._state, private to pkg.a") for m in uses), uses
    assert any(m.startswith("pkg/c.py:5: uses client._client") for m in uses), uses
    assert len(uses) == 2, "self._x, super()._x and a module's own private attributes must not count: " + str(uses)
    assert len(private_attribute_uses(synthetic, third_party=("_client",))) == 1

    families = plugin_family_imports(synthetic, families=("plug1", "plug2"))
    assert [m.split(":")[0] for m in families] == ["plug1/x.py", "plug2/y.py"], families
    core = core_plugin_imports(synthetic, core="core", families=("plug1", "plug2"))
    assert len(core) == 1 and core[0].startswith("core/eager.py:1:"), core
