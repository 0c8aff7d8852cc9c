"""The experiment runner: seeds, times, records metrics and figures, reports failure clearly.

Experiments are plugins of kind ``experiment``: a class (usually a dataclass of
its parameters, from ``cfg.experiment``) with ``run(ctx: RunContext) -> dict``.
The returned dict becomes ``metrics.json`` together with the keys every run has:
``experiment``, ``seed``, ``success``, ``wall_s``.
"""

from __future__ import annotations

import dataclasses
import json
import logging
import math
import os
import random
import sys
import time
import traceback
import zlib
from collections.abc import Iterable, Mapping
from pathlib import Path
from typing import TYPE_CHECKING, Any, TypeVar

import numpy as np

from forcelfd import registry
from forcelfd.errors import ConfigError, ForcelfdError
from forcelfd.io import save as save_data
from forcelfd.io import write_json
from forcelfd.params import to_plain
from forcelfd.task import TaskConfig, task_from_config

if TYPE_CHECKING:
    from tqdm import tqdm

__all__ = ["RunContext", "run_experiment", "check_seed", "seed_everything", "format_table", "json_safe", "RunFailed"]

log = logging.getLogger("forcelfd")
T = TypeVar("T")


class RunFailed(ForcelfdError, RuntimeError):
    """An experiment failed; the message is the one-paragraph summary printed to the user."""


def seed_everything(seed: int) -> None:
    """Seed Python's, numpy's global and torch's generators (plugins should use :meth:`RunContext.rng`)."""
    random.seed(seed)
    np.random.seed(seed % 2**32)
    if "torch" in sys.modules:  # only if something already imported it: torch is slow to import
        sys.modules["torch"].manual_seed(seed)


@dataclasses.dataclass
class RunContext:
    """What an experiment gets: the config, the run folder, seeded generators and output helpers."""

    cfg: Any
    run_dir: Path
    seed: int
    progress_enabled: bool = True
    metrics: dict = dataclasses.field(default_factory=dict)
    """The run's metrics as its stages finish them: an experiment that fills this as it goes keeps them in a failed
    run's ``metrics.json``."""

    def rng(self, stream: str) -> np.random.Generator:
        """An independent generator per named stream (``"demonstrator"``, ``"camera"``...), from ``seed``."""
        return np.random.default_rng([self.seed, zlib.crc32(stream.encode())])

    def stream_seed(self, stream: str) -> int:
        """An int seed for a named stream (for APIs that take ints, like a backend's ``reset``)."""
        return int(self.rng(stream).integers(2**31 - 1))

    def build(self, kind: str, node: Any = None, *, path: str | None = None) -> Any:
        """Build the configured plugin of ``kind`` (from ``cfg[kind]`` unless ``node`` is given).

        ``path`` is the config path errors name (default ``kind``).
        """
        node = self.cfg[kind] if node is None else node
        log.info("Instantiating %s %s", kind, (to_plain(node) or {}).get("name"))
        return registry.build(kind, node, path=path or kind)

    def task(self) -> TaskConfig:
        """The validated ``task`` config."""
        return task_from_config(self.cfg["task"])

    def path(self, *parts: str) -> Path:
        """A path inside the run folder, parents created."""
        p = self.run_dir.joinpath(*parts)
        p.parent.mkdir(parents=True, exist_ok=True)
        return p

    def save_figure(self, fig: Any, name: str) -> Path:
        """Save a matplotlib figure as ``<run>/figures/<name>.png`` and close it."""
        import matplotlib.pyplot as plt

        path = self.path("figures", f"{name}.png")
        tmp = path.with_name(f".{path.name}.tmp.png")
        fig.savefig(tmp, dpi=110, bbox_inches="tight")
        os.replace(tmp, path)
        plt.close(fig)
        return path

    def save(self, name: str, obj: Any) -> Path:
        """Save a core data object as ``<run>/data/<name>.npz``."""
        return save_data(self.path("data", f"{name}.npz"), obj)

    def progress(self, iterable: Iterable[T], desc: str, total: int | None = None) -> tqdm[T]:
        """A tqdm progress bar on stderr over ``iterable`` (off when not enabled; ``set_postfix_str`` works
        either way)."""
        from tqdm.auto import tqdm

        # bars only on a terminal: a log redirected to a file gets no escape codes
        return tqdm(iterable, desc=desc, total=total, disable=not (self.progress_enabled and sys.stderr.isatty()),
                    leave=False, dynamic_ncols=True, file=sys.stderr)


def json_safe(value: Any) -> Any:
    """``value`` with numpy scalars/arrays as Python values and non-finite floats as None."""
    if isinstance(value, Mapping):
        return {str(k): json_safe(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [json_safe(v) for v in value]
    if isinstance(value, np.ndarray):
        return json_safe(value.tolist())
    if isinstance(value, np.generic):
        value = value.item()
    if isinstance(value, float) and not math.isfinite(value):
        return None
    if isinstance(value, Path):
        return str(value)
    return value


def format_table(rows: list[Mapping[str, Any]], columns: list[str] | None = None) -> str:
    """Rows as a plain aligned text table (floats to 4 significant digits)."""
    if not rows:
        return "(no rows)"
    columns = columns or list(rows[0])

    def cell(v: Any) -> str:
        if isinstance(v, float):
            return f"{v:.4g}"
        return "-" if v is None else str(v)

    cells = [[cell(r.get(c)) for c in columns] for r in rows]
    widths = [max(len(c), *(len(row[i]) for row in cells)) for i, c in enumerate(columns)]
    lines = ["  ".join(c.ljust(w) for c, w in zip(columns, widths)),
             "  ".join("-" * w for w in widths)]
    lines += ["  ".join(v.ljust(w) for v, w in zip(row, widths)) for row in cells]
    return "\n".join(lines)


def _summary(metrics: Mapping[str, Any], width: int = 80) -> str:
    """The run's metrics as a two-column table, long texts cut at ``width`` characters (metrics.json has them whole)."""
    rows = [{"metric": k, "value": (v[:width - 3] + "..." if isinstance(v, str) and len(v) > width else v)}
            for k, v in metrics.items() if not isinstance(v, (dict, list)) and k != "config_sha256"]
    return format_table(rows)


def check_seed(value: Any) -> int:
    """``value`` as a run seed: an integer >= 0 (a ConfigError naming ``seed`` and the value otherwise)."""
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < 0:
        raise ConfigError(f"seed: got {value!r}, expected an integer >= 0 (e.g. seed=7)")
    return int(value)


def config_digest(cfg: Any) -> str:
    """A digest of the run's config (``hydra`` and ``resume`` left out; interpolations as written): two runs of the
    same command and overrides share it."""
    import hashlib

    from omegaconf import OmegaConf

    node = OmegaConf.to_container(cfg, resolve=False) if OmegaConf.is_config(cfg) else dict(cfg)
    node = {k: v for k, v in node.items() if k not in ("hydra", "resume")}
    return hashlib.sha256(json.dumps(node, sort_keys=True, default=str).encode()).hexdigest()


def completed_run(cfg: Any, run_dir: str | os.PathLike) -> dict | None:
    """The metrics of ``run_dir`` if a run completed there with this config (its ``metrics.json`` whole, without an
    ``error``, of the same :func:`config_digest`), else None: what a resumed sweep skips."""
    path = Path(run_dir) / "metrics.json"
    try:
        metrics = json.loads(path.read_text())
    except (OSError, ValueError):
        return None
    if not isinstance(metrics, dict) or "error" in metrics or "success" not in metrics:
        return None
    return metrics if metrics.get("config_sha256") == config_digest(cfg) else None


def run_experiment(cfg: Any, run_dir: str | os.PathLike, *, progress: bool = True) -> dict:
    """Run ``cfg.experiment`` and write ``metrics.json`` into ``run_dir``; returns the metrics.

    On failure the full traceback goes to the log, ``metrics.json`` records
    ``success: false`` with the error, and :class:`RunFailed` is raised with a
    one-paragraph message.
    """
    seed = check_seed(cfg.get("seed") if hasattr(cfg, "get") else cfg.seed)
    run_dir = Path(run_dir)
    run_dir.mkdir(parents=True, exist_ok=True)
    name = str(cfg.experiment.name)
    base = {"experiment": name, "seed": seed}
    t0 = time.perf_counter()
    ctx = RunContext(cfg=cfg, run_dir=run_dir, seed=seed, progress_enabled=progress)
    try:
        experiment = registry.build("experiment", cfg.experiment, path="experiment")
        seed_everything(seed)
        metrics = dict(experiment.run(ctx) or {})
    except Exception as exc:
        wall = time.perf_counter() - t0
        message = f"{type(exc).__name__}: {exc}" if not isinstance(exc, ForcelfdError) else str(exc)
        tb_path = run_dir / "traceback.txt"
        tb_path.write_text(traceback.format_exc())
        log.error("experiment %s failed: %s (traceback in %s)", name, message, tb_path)
        # the failure schema: what the finished stages measured, then success, error and message
        finished = {k: v for k, v in ctx.metrics.items() if k not in ("success", "error", "message")}
        write_json(run_dir / "metrics.json", json_safe({**base, **finished, "success": False, "error": message,
                                                         "message": message, "wall_s": wall,
                                                         "config_sha256": config_digest(cfg)}))
        raise RunFailed(f"experiment {name!r} (seed {seed}) failed: {message.rstrip('.')}. The full "
                        f"traceback is in {tb_path}; partial results are in {run_dir}.") from exc
    metrics = {**base, "success": bool(metrics.pop("success", True)), **metrics,
               "wall_s": time.perf_counter() - t0, "config_sha256": config_digest(cfg)}
    metrics = json_safe(metrics)
    write_json(run_dir / "metrics.json", metrics)
    print(f"\n{name} (seed {seed}) -> {run_dir}\n{_summary(metrics)}", flush=True)
    return metrics
