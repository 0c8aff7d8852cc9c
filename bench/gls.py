"""Benchmark of the nail-imaging force source: GLS throughput, image pipeline throughput, accuracy.

Run:  python bench/gls.py [--threads 1] [--repeats 7] [--accuracy]

1. GLS batch estimate (``GLSForceEstimator.predict``: one product with the precomputed 3 x P
   projection) against a naive per-frame ``numpy.linalg.lstsq`` of the whitened system and against
   a bare ``H @ M.T`` of the same size (the physical limit), for colour vectors of P = 100, 300 and
   1000 values; and one frame's latency. Peers are timed interleaved, best of ``--repeats``, under
   the same BLAS thread limit. Targets: batch GLS >= 0.5x the bare product, one frame < 20 us.
2. The image pipeline per frame (segment, register, white balance, HSV, regions, GLS) against
   the camera simulation and the whole calibrate() + measure() budget of a pick-and-place run.
   Target: pipeline >= 300 fps (ten times the paper's 30 fps camera).
3. ``--accuracy``: held-out calibration RMS with the defaults (target <= 0.30 N, the paper 0.3012
   N) and its ratio to the oracle GLS (target <= 1.15), diag vs full Sigma, and the error at the
   demonstration station under the default and larger light shifts and pose jitter.
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from threadpoolctl import threadpool_limits  # noqa: E402

from forcelfd import registry  # noqa: E402
from forcelfd.runner import format_table  # noqa: E402
from sensors import GLSForceEstimator  # noqa: E402
from sensors.nail_camera import exposure_average  # noqa: E402
from sensors.nail_gls import force_metrics  # noqa: E402


def best_of(fns: dict, repeats: int) -> dict:
    """Best wall time (s) of each callable, the peers run interleaved ``repeats`` times."""
    best = {k: np.inf for k in fns}
    for _ in range(repeats):
        for k, fn in fns.items():
            t0 = time.perf_counter()
            fn()
            best[k] = min(best[k], time.perf_counter() - t0)
    return best


def model(P: int, n: int, seed: int = 0):
    rng = np.random.default_rng(seed)
    F = np.column_stack([rng.uniform(0, 8, n), rng.uniform(-2, 2, (n, 2))])
    B = rng.normal(0, 2, (P, 3))
    H = 100 + F @ B.T + rng.normal(0, 1, (n, P)) * rng.uniform(0.3, 1.5, P)
    return GLSForceEstimator().fit(H, F), H


def gls_table(repeats: int) -> list[dict]:
    rows = []
    n_batch, n_naive = 20000, 300
    for P in (100, 300, 1000):
        est, H = model(P, n_batch)
        M = np.ascontiguousarray(est.M_)
        Wh = 1 / np.sqrt(est.Sigma_)
        A = est.B_ * Wh[:, None]

        def naive():
            for h in H[:n_naive]:   # the per-frame solve the precomputed projection avoids
                np.linalg.lstsq(A, (h - est.a_) * Wh, rcond=None)

        one = H[:1].copy()

        def single():
            for _ in range(200):
                est.predict(one)

        t = best_of({"gls": lambda: est.predict(H), "bare": lambda: H @ M.T, "naive": naive, "single": single},
                    repeats)
        gls, bare, naive_fps = n_batch / t["gls"], n_batch / t["bare"], n_naive / t["naive"]
        rows.append({"P": P, "gls_fps": gls, "bare_HMt_fps": bare, "naive_lstsq_fps": naive_fps,
                     "gls/bare": gls / bare, "gls/naive": gls / naive_fps, "one_frame_us": t["single"] / 200 * 1e6})
    return rows


def pipeline_table(repeats: int) -> tuple[list[dict], list[dict]]:
    src = registry.build("sensor", {"name": "nail_gls", "oracle": False})
    t0 = time.perf_counter()
    src.calibrate(("index", "thumb"), seed=0)
    t_cal = time.perf_counter() - t0
    finger = src.fingers_["index"]
    cal = src.calibration_set(finger, 0, 0)
    frames, pipe, est = cal["frames"], src.pipelines_["index"], src.estimators_["index"]
    n = frames.shape[0]

    def pipeline():
        res = pipe.transform(frames)
        est.predict(res.h, t_s=cal["t_s"])

    def camera():
        src.calibration_set(finger, 0, 1)

    t = best_of({"pipeline": pipeline, "camera": camera}, max(2, repeats // 2))
    rows = [{"stage": "image pipeline + GLS (segment, register, HSV, regions, estimate)", "frames": n,
             "fps": n / t["pipeline"], "us_per_frame": t["pipeline"] / n * 1e6},
            {"stage": "camera simulation (lag, exposure, render, Bayer noise, JPEG)", "frames": n,
             "fps": n / t["camera"], "us_per_frame": t["camera"] / n * 1e6}]
    # the pick-and-place budget: calibrate 2 fingers, measure 3 demonstrations of 10 s per finger
    tt = np.arange(0, 10, 0.001)
    force = np.column_stack([4 + 2 * np.sin(tt), 0.3 * np.sin(0.5 * tt), 0.2 * np.cos(0.7 * tt)])
    t0 = time.perf_counter()
    for seed in range(3):
        for fin in ("index", "thumb"):
            src.measure(fin, tt, force, seed)
    t_meas = time.perf_counter() - t0
    src_oracle = registry.build("sensor", {"name": "nail_gls"})
    t0 = time.perf_counter()
    src_oracle.calibrate(("index", "thumb"), seed=0)
    t_cal_oracle = time.perf_counter() - t0
    budget = [{"step": "calibrate 2 fingers (3 x 20 s sets each), oracle off", "wall_s": t_cal},
              {"step": "calibrate 2 fingers, oracle on (default)", "wall_s": t_cal_oracle},
              {"step": "measure 2 fingers x 3 demonstrations of 10 s", "wall_s": t_meas},
              {"step": "total with the default oracle", "wall_s": t_cal_oracle + t_meas}]
    return rows, budget


def demo_error(src, seeds=(0, 1, 2)) -> float:
    t = np.arange(0, 10, 0.001)
    s = np.clip((t - 1) / 1.0, 0, 1)
    grip = 5 * s * s * (3 - 2 * s) * (1 - np.clip((t - 8) / 1.0, 0, 1)) + 0.6 * np.sin(2 * np.pi * 0.3 * t) * (t > 2)
    F = np.column_stack([grip, 0.25 * grip * np.sin(0.6 * t), 0.15 * grip])
    err = []
    for seed in seeds:
        for fin in src.estimators_:
            m = src.measure(fin, t, F, seed)
            truth = exposure_average(t, F, m.t_s, src.exposure_s)
            err.append((m.force_n - truth)[m.valid])
    return float(np.sqrt(np.mean(np.concatenate(err) ** 2)))


def accuracy_table() -> list[dict]:
    rows = []
    base = {"name": "nail_gls"}
    big_light = {"demo_gain": 0.7, "demo_offset_dn": 3.0, "demo_colour_temp": 0.12}
    big_jitter = {"demo_jitter_px": 6.0, "demo_jitter_deg": 12.0, "demo_jitter_scale": 0.10,
                  "calib_jitter_px": 2.0, "calib_jitter_deg": 4.0, "calib_jitter_scale": 0.04}
    cases = [("defaults (full Sigma, lag compensation)", {}),
             ("sigma=diag", {"sigma": "diag"}),
             ("no lag compensation", {"lag_compensation": False}),
             ("larger light shift at the demo (gain 0.7, offset 3 DN, colour 0.12)", big_light),
             ("larger pose jitter (demo 6 px, 12 deg, 10 %; calib doubled)", big_jitter),
             ("larger light shift and jitter", {**big_light, **big_jitter})]
    for name, over in cases:
        src = registry.build("sensor", {**base, **over})
        rep = src.calibrate(("index", "thumb"), seed=0)
        rows.append({"case": name, "calib_rms_n": rep["rms_n"], "calib_normal_rms_n": rep["rms_normal_n"],
                     "normal_pct_range": rep["rms_normal_pct_range"], "oracle_rms_n": rep["oracle_rms_n"],
                     "rms/oracle": rep["rms_over_oracle"], "demo_rms_n": demo_error(src)})
    return rows


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--threads", type=int, default=1, help="BLAS threads for every peer (default 1)")
    ap.add_argument("--repeats", type=int, default=7)
    ap.add_argument("--accuracy", action="store_true", help="also run the accuracy study (about a minute)")
    args = ap.parse_args(argv)
    import cv2

    cv2.setNumThreads(args.threads)
    print(f"# bench/gls.py  threads={args.threads}  repeats={args.repeats}  cpus={os.cpu_count()}  "
          f"numpy {np.__version__}  opencv {cv2.__version__}")
    with threadpool_limits(args.threads):
        print("\n## GLS estimate: batch of 20000 frames (frames/s), one frame (us)")
        print(format_table(gls_table(args.repeats)))
        rows, budget = pipeline_table(args.repeats)
        print("\n## Image pipeline and camera, 600 frames of 64 x 64 px")
        print(format_table(rows))
        print("\n## Budget of a pick-and-place run (default settings)")
        print(format_table(budget))
        if args.accuracy:
            print("\n## Accuracy: held-out calibration set and demonstration station (index + thumb, seed 0)")
            print(format_table(accuracy_table()))


if __name__ == "__main__":
    main()
