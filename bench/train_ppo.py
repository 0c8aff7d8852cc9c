"""Train Stable-Baselines3's PPO on ``forcelfd/CupGrasp-v0`` and draw its learning curve against the Hebbian
policy of Tada et al. on the same evaluation seeds (``pip install ".[rl]"``).

The env: the cup_water hold with a random cup each episode (mass 0.15-0.35 kg, friction 0.4-1.0, 0-0.2 kg of
water; the env's defaults), a shorter hold than the experiment's (``task.duration_s=4``, the water poured 2 s
after lift-off for 1 s; change with the positional overrides). Training: PPO (``MlpPolicy``, 64x64) on
:class:`forcelfd.rl.SB3VecEnv` (``--envs`` processes, default one per core), observations and rewards
normalised by SB3's ``VecNormalize``, the policy's initial action spread ``exp(-1)`` (a wide one clips at the
action's bounds, where it no longer tells better grips from worse), single-threaded torch. Every ``--eval-every`` steps the policy (its mean
action) holds the cups of the evaluation seeds (``--eval-seeds``, reset seeds 1000, 1001, ...) in an env of its
own; so does the Hebbian policy (:class:`forcelfd.gym.HebbianPolicy`, its learning lifts on the cup of seed 0),
and a fixed grip (``squeeze``: the grip command straight to 6 N, then held). Prints the curve as a table and
saves the figure (``--out``, default ``docs/img/ppo_learning_curve.png``: the median return over the cups
with its quartiles, and the cups held with their hold-force ratio) and its numbers beside it (``.json``).

Usage::

    python bench/train_ppo.py [--timesteps 300000] [--envs N] [--eval-every 25000] [--eval-seeds 8] [--seed 0]
                              [--out docs/img/ppo_learning_curve.png] [overrides ...]
"""

from __future__ import annotations

import os

for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import argparse  # noqa: E402
import json  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402

OVERRIDES = ["task.duration_s=4", "task.water.start_s=2", "task.water.duration_s=1"]
EVAL_SEED0 = 1000
SQUEEZE_N = 6.0   # N, the fixed grip of the squeeze baseline


def run_episodes(env, policy, seeds) -> list[dict]:
    """One episode per reset seed with ``policy(obs) -> action``; the env's episode summaries."""
    out = []
    for seed in seeds:
        obs, _ = env.reset(seed=int(seed))
        while True:
            obs, _, terminated, truncated, info = env.step(policy(obs))
            if terminated or truncated:
                out.append(info["episode"])
                break
    return out


def summarise(episodes: list[dict]) -> dict:
    returns = np.array([e["return"] for e in episodes])
    ratios = [e["hold_force_ratio"] for e in episodes if e["hold_force_ratio"] is not None and e["outcome"] == "held"]
    q1, median, q3 = np.percentile(returns, [25, 50, 75])
    return {"mean_return": float(returns.mean()), "sd_return": float(returns.std()), "median_return": float(median),
            "q1_return": float(q1), "q3_return": float(q3), "returns": returns.tolist(),
            "held": sum(e["outcome"] == "held" for e in episodes), "episodes": len(episodes),
            "outcomes": [e["outcome"] for e in episodes],
            "median_hold_force_ratio": float(np.median(ratios)) if ratios else None}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--timesteps", type=int, default=300_000, help="PPO's environment steps (all envs together)")
    ap.add_argument("--envs", type=int, default=os.cpu_count() or 1, help="envs (one process each)")
    ap.add_argument("--eval-every", type=int, default=25_000, help="steps between evaluations")
    ap.add_argument("--eval-seeds", type=int, default=8, help="evaluation episodes (reset seeds 1000, 1001, ...)")
    ap.add_argument("--seed", type=int, default=0, help="PPO's seed (and the training envs', seed + i)")
    ap.add_argument("--lr", type=float, default=1e-4, help="PPO's learning rate")
    ap.add_argument("--out", type=Path, default=Path(__file__).resolve().parents[1] / "docs/img/ppo_learning_curve.png")
    ap.add_argument("--figure-only", action="store_true", help="draw the figure again from the .json beside --out")
    ap.add_argument("overrides", nargs="*", help=f"Hydra overrides of the env (default {' '.join(OVERRIDES)})")
    args = ap.parse_args()
    if args.figure_only:
        figure(json.loads(args.out.with_suffix(".json").read_text()), args.out)
        return

    import gymnasium
    import torch
    from stable_baselines3 import PPO
    from stable_baselines3.common.callbacks import BaseCallback
    from stable_baselines3.common.vec_env import VecNormalize

    import forcelfd.gym as fgym
    from forcelfd.rl import SB3VecEnv

    torch.set_num_threads(1)
    overrides = args.overrides or OVERRIDES
    seeds = list(range(EVAL_SEED0, EVAL_SEED0 + args.eval_seeds))
    t_start = time.perf_counter()

    # the baselines, on the same evaluation cups
    env = fgym.CupGraspEnv(overrides=overrides)
    hebbian = fgym.HebbianPolicy(env).learn(env, seed=0)
    baselines = {"hebbian": summarise(run_episodes(env, hebbian, seeds)),
                 "squeeze": summarise(run_episodes(env, lambda o: np.array(
                     [np.clip((SQUEEZE_N - o["grip_cmd_n"][0]) / env.params.max_step_n, -1, 1)], np.float32), seeds))}
    flat = gymnasium.wrappers.FlattenObservation(env)

    venv = VecNormalize(SB3VecEnv(args.envs, overrides=overrides), norm_obs=True, norm_reward=True, gamma=0.995)
    model = PPO("MlpPolicy", venv, n_steps=1024, batch_size=256, n_epochs=10, gamma=0.995, gae_lambda=0.95,
                learning_rate=args.lr, use_sde=True, policy_kwargs={"squash_output": True, "log_std_init": -1.0},
                seed=args.seed, device="cpu", verbose=0)
    curve: list[dict] = []

    def evaluate(steps: int) -> None:
        def act(obs):
            return model.predict(venv.normalize_obs(obs[None]), deterministic=True)[0][0]
        row = {"timesteps": steps, "wall_s": time.perf_counter() - t_start, **summarise(run_episodes(flat, act, seeds))}
        curve.append(row)
        ratio = row["median_hold_force_ratio"]
        print(f"{steps:>10} {row['median_return']:>10.1f} {row['mean_return']:>10.1f} {row['held']:>3}/{row['episodes']:<3} "
              f"{'-' if ratio is None else f'{ratio:.2f}':>7} {row['wall_s']:>8.0f}", flush=True)

    class Every(BaseCallback):
        def _on_step(self) -> bool:
            if self.num_timesteps // args.eval_every > (self.num_timesteps - self.training_env.num_envs) // args.eval_every:
                evaluate(self.num_timesteps)
            return True

    print(f"# PPO on forcelfd/CupGrasp-v0 ({' '.join(overrides)}), {args.envs} envs, seed {args.seed}; "
          f"evaluation on reset seeds {seeds[0]}-{seeds[-1]}")
    for name, b in baselines.items():
        print(f"# {name}: median return {b['median_return']:.1f} (mean {b['mean_return']:.1f}), held "
              f"{b['held']}/{b['episodes']}, median hold force ratio "
              f"{'-' if b['median_hold_force_ratio'] is None else format(b['median_hold_force_ratio'], '.2f')}")
    print(f"{'timesteps':>10} {'median':>10} {'mean':>10} {'held':>7} {'ratio':>7} {'wall s':>8}")
    evaluate(0)
    t0 = time.perf_counter()
    model.learn(args.timesteps, callback=Every())
    train_s = time.perf_counter() - t0
    if model.num_timesteps - curve[-1]["timesteps"] > args.eval_every // 4:
        evaluate(model.num_timesteps)
    venv.close()
    env.close()
    print(f"# training: {model.num_timesteps} steps in {train_s:.0f} s ({model.num_timesteps / train_s:.0f} steps/s, "
          f"evaluations included)")

    args.out.parent.mkdir(parents=True, exist_ok=True)
    data = {"overrides": overrides, "envs": args.envs, "seed": args.seed, "lr": args.lr, "eval_seeds": seeds, "curve": curve,
            "baselines": baselines, "train_s": train_s}
    args.out.with_suffix(".json").write_text(json.dumps(data, indent=1))
    figure(data, args.out)
    print(f"# figure: {args.out}")


def figure(data: dict, path: Path) -> None:
    """The learning curve: PPO's median return over the evaluation cups with its quartiles, against the
    baselines' medians; below, how many cups each held to the end and at what hold-force ratio."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    curve = data["curve"]
    x = np.array([r["timesteps"] for r in curve]) / 1e3
    med = np.array([r["median_return"] for r in curve])
    q1, q3 = np.array([r["q1_return"] for r in curve]), np.array([r["q3_return"] for r in curve])
    names = {"hebbian": "Hebbian networks (Tada et al.)", "squeeze": f"fixed grip {SQUEEZE_N:g} N"}
    fig, (ax, bx) = plt.subplots(2, 1, figsize=(7.5, 5.6), sharex=True, height_ratios=[3, 1.3],
                                 constrained_layout=True)
    ax.plot(x, med, "o-", color="C0", label="PPO (its mean action): median")
    ax.fill_between(x, q1, q3, color="C0", alpha=0.2, label="PPO: quartiles over the cups")
    for (name, b), color, style in zip(data["baselines"].items(), ("C3", "0.4"), ("--", ":")):
        ax.axhline(b["median_return"], color=color, ls=style, label=f"{names.get(name, name)}: {b['median_return']:.0f}")
    low = min(-150.0, float(np.min(q1)) - 20)
    ax.set_ylim(max(low, -400.0), max(float(np.max(q3)), *(b["q3_return"] for b in data["baselines"].values())) + 40)
    for xi, r in zip(x, curve):  # a median below the axis: say where it is
        if r["median_return"] < ax.get_ylim()[0]:
            ax.annotate(f"{r['median_return']:.0f}", (xi, ax.get_ylim()[0]), xytext=(0, 8), textcoords="offset points",
                        ha="center", fontsize=7, color="C0")
    ax.set_ylabel(f"return per episode ({len(data['eval_seeds'])} cups)")
    ax.set_title(f"PPO on forcelfd/CupGrasp-v0, {data['envs']} envs ({' '.join(data['overrides'])})", fontsize=9)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8, loc="lower right")
    held = np.array([r["held"] for r in curve])
    bx.bar(x, held, width=(x[1] - x[0]) * 0.5 if len(x) > 1 else 5, color="C0", alpha=0.6)
    bx.set_ylim(0, len(data["eval_seeds"]) + 0.5)
    bx.set_ylabel("cups held")
    spacing = np.median(np.diff(x)) if len(x) > 1 else 1.0
    for k, (xi, r) in enumerate(zip(x, curve)):  # (a last evaluation just after another: one label)
        if r["median_hold_force_ratio"] is not None and (k + 1 == len(x) or x[k + 1] - xi > 0.5 * spacing):
            bx.annotate(f"{r['median_hold_force_ratio']:.1f}x", (xi, r["held"]), xytext=(0, 2), textcoords="offset points",
                        ha="center", fontsize=6)
    hb = data["baselines"]["hebbian"]["median_hold_force_ratio"]
    bx.set_xlabel("PPO training steps (thousands; all envs). Labels: median hold force / least force of the held"
                  + (f" (Hebbian: {hb:.1f}x)" if hb else ""), fontsize=8)
    fig.savefig(path, dpi=110)
    plt.close(fig)


if __name__ == "__main__":
    main()
