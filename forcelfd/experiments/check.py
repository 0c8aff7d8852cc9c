"""The ``check`` experiment: validate a composed config by building every configured plugin."""

from __future__ import annotations

import dataclasses

from forcelfd.params import param
from forcelfd.registry import register
from forcelfd.runner import RunContext

KINDS = ("sensor", "learner", "robot")


@register("experiment", "check")
@dataclasses.dataclass
class CheckExperiment:
    """Build every configured plugin and the task from config, without running them (a dry run)."""

    kinds: list[str] = param(list(KINDS), doc="config groups whose plugins are built")

    def run(self, ctx: RunContext) -> dict:
        built = {}
        for kind in ctx.progress(self.kinds, desc="check"):
            if kind not in ctx.cfg:
                raise KeyError(f"config has no {kind!r} group; groups: {sorted(ctx.cfg)}")
            obj = ctx.build(kind)
            close = getattr(obj, "close", None)
            if callable(close):
                close()
            built[f"{kind}_plugin"] = str(ctx.cfg[kind].name)
        task = ctx.task()
        return {"success": True, **built, "task_min_grip_force_n": task.min_grip_force_n()}
