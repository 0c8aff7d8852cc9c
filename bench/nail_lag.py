"""Benchmark of the coloration-lag compensation of the nail_gls source: fitted against true time constant.

Run:  python bench/nail_lag.py [--seeds 0 1 2] [--tau-load 0.15 --tau-unload 0.25] [--fast] [--threads 1]

Per seed: one finger's calibration sets at the simulated station (defaults, or the reduced
``--fast`` settings), the pipeline fitted on the fit sets, then three GLS models fitted on the
same fit sets and validated on the held-out set (held-out RMS, N, all axes):

* ``none``: no lag compensation (``lag_tau_s = 0``);
* ``fitted``: the time constant fitted on the fit sets (``lag_tau_s = auto``, :mod:`sensors.nail_lag`);
* ``true``: the simulated finger's own mean of ``tau_load_s`` and ``tau_unload_s`` (an oracle:
  only this bench reads the simulator's time constants).

Prints the table with the fitted and true time constants, and the wall time.
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
ap.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2])
ap.add_argument("--tau-load", type=float, default=0.15, help="simulated finger's tau_load_s (s)")
ap.add_argument("--tau-unload", type=float, default=0.25, help="simulated finger's tau_unload_s (s)")
ap.add_argument("--finger", default="index")
ap.add_argument("--fast", action="store_true", help="reduced settings (48 px, 8 s sets), as in the tests")
ap.add_argument("--threads", default="1", help="BLAS threads (small matrices: 1 is fastest)")
args = ap.parse_args()
for var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(var, args.threads)

import numpy as np  # noqa: E402

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from forcelfd import registry  # noqa: E402
from forcelfd.runner import format_table  # noqa: E402
from sensors.gls_metrics import force_metrics  # noqa: E402

FAST = {"image_size_px": 48, "calib_duration_s": 8.0, "norm_size_px": 36, "region_grid": 9}


def run_seed(seed: int) -> dict:
    cfg = {"name": "nail_gls", "oracle": False, "tau_load_s": args.tau_load, "tau_unload_s": args.tau_unload,
           **(FAST if args.fast else {})}
    src = registry.build("sensor", cfg)
    finger = src.finger_model(args.finger, seed)
    sets = [src.calibration_set(finger, seed, k) for k in range(src.calib_n_sets)]
    for s in sets:
        s["force_n"] = s["force_reading_n"]
    train, held = sets[:-1], sets[-1]
    true_tau = 0.5 * (src.tau_load_s + src.tau_unload_s)          # the oracle: this bench alone reads it
    row = {"seed": seed, "true_tau_s": true_tau}
    for label, setting in (("none", 0.0), ("fitted", "auto"), ("true", true_tau)):
        src.lag_tau_s = setting
        t0 = time.perf_counter()
        _, est, pred, lag = src.fit_sets(args.finger, train, held)
        row[f"{label}_fit_s"] = time.perf_counter() - t0
        row[f"rms_{label}_n"] = force_metrics(held["label_n"], pred, held["valid"])["rms_n"]
        if label == "fitted":
            row["fitted_tau_s"] = lag.lag_tau_s
            row["cv_rms_fitted_n"] = lag.cv_rms_n
    row["tau_err_pct"] = 100 * (row["fitted_tau_s"] - true_tau) / true_tau
    row["fitted_over_true"] = row["rms_fitted_n"] / row["rms_true_n"]
    return row


def main() -> int:
    t0 = time.perf_counter()
    rows = [run_seed(s) for s in args.seeds]
    cols = ["seed", "true_tau_s", "fitted_tau_s", "tau_err_pct", "rms_none_n", "rms_fitted_n", "rms_true_n",
            "fitted_over_true", "cv_rms_fitted_n", "fitted_fit_s"]
    print(f"nail_gls coloration lag, finger {args.finger!r}, tau_load_s {args.tau_load} s, tau_unload_s "
          f"{args.tau_unload} s, {'reduced' if args.fast else 'default'} settings, BLAS threads "
          f"{os.environ['OPENBLAS_NUM_THREADS']}")
    print(format_table(rows, cols))
    mean = {c: float(np.mean([r[c] for r in rows])) for c in ("rms_none_n", "rms_fitted_n", "rms_true_n")}
    print("mean: " + ", ".join(f"{k} {v:.4f}" for k, v in mean.items()))
    print(f"wall time {time.perf_counter() - t0:.1f} s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
