"""Benchmark: GMM fit time and GMR throughput against scikit-learn and the ``gmr`` package.

Data: a synthetic 4-phase pick-and-place task (grasp, lift, place, release), several
demonstrations of ``[t, pose (6), force (3)]`` -- a 10-D joint space with 1-D time in and
9-D out, K = 4 (Lin et al. section IV-B). Peers are measured side by side in the same run,
interleaved, best of several repeats, under the same thread limits.

Usage::

    python bench/gmr.py [--threads 1] [--repeats 7] [--demos 5] [--samples 1000]

Needs the ``bench`` extra (``pip install -e .[bench]``) for the ``gmr`` package.
"""

from __future__ import annotations

import argparse
import importlib.metadata as im
import platform
import sys
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np

# Run as a script, this file's folder comes first on sys.path and its name would shadow the
# ``gmr`` package measured here.
_HERE = Path(__file__).resolve().parent
sys.path[:] = [p for p in sys.path if Path(p or ".").resolve() != _HERE]


def synthetic_task(n_demos: int, n_samples: int, seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """``(t (n, 1) s, Y (n, 9))``: height and normal force follow 4 phases, with trial noise."""
    rng = np.random.default_rng(seed)
    ts, ys = [], []
    for _ in range(n_demos):
        dur = 10.0 * rng.uniform(0.9, 1.1)
        t = np.linspace(0.0, dur, n_samples)
        u = t / dur
        lift = np.clip((u - 0.25) / 0.25, 0, 1) - np.clip((u - 0.5) / 0.25, 0, 1)  # up then down
        grip = np.clip(u / 0.1, 0, 1) * np.clip((1.0 - u) / 0.1, 0, 1)
        pose = np.column_stack([0.4 + 0.01 * u, 0.02 * np.sin(np.pi * u), 0.05 + 0.15 * lift,
                                0.02 * lift, 0.01 * u, 0.1 * np.sin(2 * np.pi * u)])
        force = np.column_stack([6.0 * grip, 0.5 * grip * lift, 0.2 * grip])
        y = np.hstack([pose, force])
        y += rng.normal(scale=np.r_[[1e-3] * 3, [1e-2] * 3, [0.2] * 3], size=y.shape)
        ts.append(t)
        ys.append(y)
    return np.concatenate(ts)[:, None], np.vstack(ys)


def best_time(fn: Callable[[], object], number: int) -> float:
    """Seconds per call of ``fn`` over ``number`` calls (one measurement)."""
    t0 = time.perf_counter()
    for _ in range(number):
        fn()
    return (time.perf_counter() - t0) / number


def interleaved(fns: dict[str, Callable[[], object]], number: int, repeats: int) -> dict[str, float]:
    """Best seconds per call of each function, measured round-robin ``repeats`` times."""
    for fn in fns.values():  # warm-up (caches, lazy imports, torch kernels)
        fn()
    best = {k: float("inf") for k in fns}
    for _ in range(repeats):
        for k, fn in fns.items():
            best[k] = min(best[k], best_time(fn, number))
    return best


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--threads", type=int, default=1, help="BLAS and torch threads (same for all peers)")
    ap.add_argument("--repeats", type=int, default=7)
    ap.add_argument("--demos", type=int, default=5)
    ap.add_argument("--samples", type=int, default=1000, help="samples per demonstration")
    args = ap.parse_args()

    import torch
    from gmr import GMM
    from sklearn.mixture import GaussianMixture
    from threadpoolctl import threadpool_limits

    from learners import GMMRegressor

    torch.set_num_threads(args.threads)
    with threadpool_limits(limits=args.threads):
        X, Y = synthetic_task(args.demos, args.samples)
        D = np.hstack([X, Y])
        K = 4
        print(f"# machine: {platform.processor() or platform.machine()}, threads={args.threads}, "
              f"numpy {np.__version__}, torch {torch.__version__}")
        print(f"# data: {args.demos} demos x {args.samples} samples, joint dim {D.shape[1]}, K={K}\n")

        # ---- fit time ------------------------------------------------------------------------
        fits = interleaved({
            "GMMRegressor (time init, standardised)": lambda: GMMRegressor(K, random_state=0).fit(X, Y),
            "GMMRegressor (kmeans init)": lambda: GMMRegressor(K, init="kmeans", random_state=0).fit(X, Y),
            "sklearn GaussianMixture (kmeans init)": lambda: GaussianMixture(K, covariance_type="full",
                                                                             random_state=0).fit(D),
        }, number=1, repeats=max(3, args.repeats // 2))
        ref = fits["sklearn GaussianMixture (kmeans init)"]
        print("| fit | time (ms) | vs GaussianMixture |")
        print("| --- | ---: | ---: |")
        for k, v in fits.items():
            print(f"| {k} | {v * 1e3:.1f} | {v / ref:.2f}x |")

        # ---- GMR throughput ------------------------------------------------------------------
        est = GMMRegressor(K, random_state=0).fit(X, Y)
        ref_gmm = GMM(n_components=K, priors=est.weights_, means=est.means_, covariances=est.covariances_)
        rng = np.random.default_rng(1)
        gmr_name = f"gmr {im.version('gmr')}"
        devices = ["cpu"] + (["cuda"] if torch.cuda.is_available() else [])
        summary = {}
        print("\n| batch | path | time per call (us) | queries/s | vs gmr |")
        print("| ---: | --- | ---: | ---: | ---: |")
        for n in (1, 1000, 100_000):
            q = rng.uniform(X.min(), X.max(), size=(n, 1))
            qts = {dev: torch.as_tensor(q, device=dev) for dev in devices}
            got, want = est.predict(q), ref_gmm.predict([0], q)
            assert np.allclose(got, want, rtol=1e-9, atol=1e-9), "numpy GMR disagrees with gmr"
            for dev, qt in qts.items():
                assert np.allclose(est.predict_torch(qt).cpu().numpy(), got, rtol=1e-10, atol=1e-12)
            number = {1: 2000, 1000: 50, 100_000: 3}[n]
            fns = {"numpy": lambda: est.predict(q), "numpy + cov": lambda: est.predict(q, return_cov=True)}
            for dev, qt in qts.items():
                fns[f"torch ({dev}, float64)"] = _synced(torch, lambda qt=qt: est.predict_torch(qt))
            fns[gmr_name] = lambda: ref_gmm.predict([0], q)
            res = interleaved(fns, number=number, repeats=args.repeats)
            base = res[gmr_name]
            for k, v in res.items():
                print(f"| {n} | {k} | {v * 1e6:.1f} | {n / v:.3g} | {base / v:.1f}x |")
            summary[n] = (res["numpy"], base / res["numpy"])
        t1, r1 = summary[1]
        r5 = summary[100_000][1]
        print(f"\ntargets: batch 1e5 >= 20x gmr: {'met' if r5 >= 20 else 'MISSED'} ({r5:.1f}x); "
              f"single query >= 20x gmr and < 25 us: {'met' if r1 >= 20 and t1 < 25e-6 else 'MISSED'} "
              f"({r1:.1f}x, {t1 * 1e6:.1f} us)")


def _synced(torch, fn: Callable[[], object]) -> Callable[[], object]:
    """``fn`` followed by a device synchronisation (honest GPU timings)."""
    if not torch.cuda.is_available():
        return fn

    def run():
        out = fn()
        torch.cuda.synchronize()
        return out

    return run


if __name__ == "__main__":
    main()
