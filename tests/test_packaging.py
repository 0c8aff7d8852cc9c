"""The distribution ships every package of the source tree and the configs."""

try:  # Python 3.11+
    import tomllib
except ModuleNotFoundError:  # Python 3.10: the same parser as a package (the test extra)
    import tomli as tomllib

from helpers import REPO


def test_pyproject_lists_every_package():
    listed = set(tomllib.loads((REPO / "pyproject.toml").read_text())["tool"]["setuptools"]["packages"])
    found = set()
    for top in ("forcelfd", "sensors", "learners", "robots", "hydra_plugins"):
        for init in (REPO / top).rglob("__init__.py"):
            found.add(".".join(init.parent.relative_to(REPO).parts))
    assert found - listed == set(), f"packages missing from pyproject.toml: {sorted(found - listed)}"


def test_plugin_families_do_not_import_each_other():
    import re

    families = ("sensors", "learners", "robots")
    pattern = re.compile(r"^\s*(from|import)\s+(sensors|learners|robots)\b", re.M)
    for fam in (*families, "forcelfd"):
        for py in (REPO / fam).rglob("*.py"):
            for m in pattern.finditer(py.read_text()):
                assert m.group(2) == fam and fam != "forcelfd", f"{py.relative_to(REPO)} imports {m.group(2)}"


def test_every_library_the_code_imports_is_a_declared_dependency():
    """Each third-party module the shipped packages import (at the top or inside a function) comes from a
    distribution that pyproject.toml names, as a dependency or an extra: a library that only arrives through
    another one (scipy through scikit-learn) can arrive in a version the code cannot use (Python 3.10 gets a
    scipy whose ``solve_triangular`` takes no stacks)."""
    import ast
    import re
    import sys
    from importlib.metadata import distributions, packages_distributions

    project = tomllib.loads((REPO / "pyproject.toml").read_text())["project"]
    wanted = [*project["dependencies"], *(r for extra in project["optional-dependencies"].values() for r in extra)]
    declared = {re.split(r"[<>=!~;\[ ]", r, maxsplit=1)[0].lower().replace("_", "-") for r in wanted}
    dists = packages_distributions()
    own = ("forcelfd", "sensors", "learners", "robots", "hydra_plugins")
    imported = {}
    for top in own:
        for py in (REPO / top).rglob("*.py"):
            for node in ast.walk(ast.parse(py.read_text())):
                if isinstance(node, ast.Import):
                    roots = {a.name.split(".")[0] for a in node.names}
                elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
                    roots = {node.module.split(".")[0]}
                else:
                    continue
                for root in roots - set(own) - set(sys.stdlib_module_names):
                    imported.setdefault(root, str(py.relative_to(REPO)))
    unknown = set(imported) - set(dists)  # Python 3.10 maps only distributions that ship top_level.txt
    for dist in distributions() if unknown else ():
        for root in unknown & {f.parts[0].split(".")[0] for f in dist.files or ()}:
            dists.setdefault(root, []).append(dist.metadata["Name"])
    undeclared = {root: py for root, py in imported.items()
                  if not {d.lower().replace("_", "-") for d in dists.get(root, [root])} & declared}
    assert not undeclared, f"imported but not declared in pyproject.toml (module: first importer): {undeclared}"
