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
