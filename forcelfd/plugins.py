"""``python -m forcelfd.plugins``: list the installed plugins (kind, name, source, description)."""

from __future__ import annotations

import argparse
import sys

from forcelfd import registry
from forcelfd.runner import format_table

__all__ = ["main", "plugin_rows"]


def plugin_rows(kind: str | None = None) -> list[dict[str, str]]:
    """One row per registered plugin, optionally of one kind."""
    return [{"kind": s.kind, "name": s.name, "source": s.source, "description": s.description}
            for s in registry.specs(kind)]


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m forcelfd.plugins", description=__doc__)
    parser.add_argument("--kind", help="only plugins of this kind (sensor, learner, robot, experiment, ...)")
    args = parser.parse_args(argv)
    registry.discover()
    if args.kind is not None and args.kind not in registry.kinds():
        print(f"unknown plugin kind {args.kind!r}; known kinds: {', '.join(registry.kinds())}", file=sys.stderr)
        return 2
    print(format_table(plugin_rows(args.kind), ["kind", "name", "source", "description"]))
    return 0


if __name__ == "__main__":
    sys.exit(main())
