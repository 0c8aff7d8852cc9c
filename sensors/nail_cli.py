"""The nail-camera command line: calibrate ``nail_gls`` on recorded sessions, estimate force, record.

Reads and writes the files of :mod:`sensors.nail_recording`; the force source is the
``nail_gls`` sensor plugin (:mod:`sensors.nail_gls`). Exit status 0, or 2 for bad input (the
error printed as one paragraph)::

    python -m sensors.nail_cli calibrate --video a.avi --force a.csv --video b.avi --force b.csv \\
        --video c.avi --force c.csv --finger index --out models/
    python -m sensors.nail_cli estimate --video d.avi --model models/ --out forces.csv [--force d.csv]
    python -m sensors.nail_cli record --camera 0 --duration 20 --out a.avi
"""

from __future__ import annotations

import argparse
import dataclasses
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from forcelfd.errors import DataError, FileFormatError, ForcelfdError
from forcelfd.io import atomic_write
from sensors.gls_metrics import force_metrics
from sensors.nail_recording import (RecordedSession, load_session, read_camera, read_force_log, read_video,
                                    sidecar_path, synchronise, write_frame_times, write_video)

__all__ = ["main"]


def _parse_roi(text: str | None) -> tuple[int, ...] | None:
    if text is None:
        return None
    try:
        roi = tuple(int(v) for v in text.split(","))
    except ValueError:
        raise DataError(f"--roi: expected x,y,width,height in px, got {text!r}") from None
    if len(roi) != 4:
        raise DataError(f"--roi: expected x,y,width,height in px, got {text!r}")
    return roi


def _parse_sets(items: Sequence[str]) -> dict[str, Any]:
    import yaml

    out = {}
    for item in items:
        key, sep, value = item.partition("=")
        if not sep or not key:
            raise DataError(f"--set: expected key=value (a nail_gls parameter), got {item!r}")
        out[key.strip()] = yaml.safe_load(value)
    return out


def _sessions(args: argparse.Namespace, size_px: int) -> list[RecordedSession]:
    videos, forces, offsets = args.video, args.force or [], args.offset or []
    if len(forces) != len(videos):
        raise DataError(f"got {len(videos)} --video and {len(forces)} --force: give one force log per video")
    if offsets and len(offsets) != len(videos):
        raise DataError(f"got {len(offsets)} --offset for {len(videos)} videos: give none or one per video")
    columns = args.force_columns.split(",") if args.force_columns else None
    out = []
    for k, (video, force) in enumerate(zip(videos, forces)):
        s = load_session(video, force, columns=columns, offset_s=offsets[k] if offsets else 0.0, fps=args.fps,
                         roi=_parse_roi(args.roi), size_px=size_px)
        print(f"read {s.name}: {s.video.t_s.size} frames ({s.video.time_source}), force log of "
              f"{s.force.t_s.size} samples at {s.force.rate_hz:.4g} Hz", file=sys.stderr)
        out.append(s)
    names = [s.name for s in out]
    if len(set(names)) != len(names):
        raise DataError(f"two sessions have the same name {names}: give the videos distinct file names")
    return out


def _cmd_calibrate(args: argparse.Namespace) -> int:
    from forcelfd import registry
    from forcelfd.io import write_json
    from forcelfd.plots import nail as nplots
    from forcelfd.runner import format_table, json_safe

    params = {"oracle": False, **_parse_sets(args.set or [])}
    src = registry.build("sensor", {"name": "nail_gls", **params})
    sessions = _sessions(args, src.image_size_px)
    report = src.calibrate_recorded(sessions, finger=args.finger, validate=args.validate)
    out = Path(args.out)
    written = src.save(out)
    sensor = {"name": "nail_gls", **{f.name: getattr(src, f.name) for f in dataclasses.fields(src)}}
    written.append(write_json(out / "sensor.json", json_safe(sensor)))
    written.append(write_json(out / f"calibration_report_{args.finger}.json", json_safe(report)))
    figs = {f"fig05_segmentation_{args.finger}": nplots.segmentation_figure(
                src.segmentation_steps(args.finger), f"{args.finger}: held-out frame through the pipeline"),
            f"fig06_gls_validation_{args.finger}": nplots.gls_validation_figure(
                {args.finger: src.calibration_[args.finger]}, "GLS model on the held-out recorded session")}
    import matplotlib.pyplot as plt

    for name, fig in figs.items():
        path = out / f"{name}.png"
        fig.savefig(path, dpi=110)
        plt.close(fig)
        written.append(path)
    m = report["fingers"][args.finger]
    print(format_table(m["sessions"], ["name", "role", "n_frames", "n_synchronised", "n_valid", "force_rate_hz",
                                       "force_axes", "time_source"]))
    print()
    row = {"finger": args.finger, "validate": m["validate_session"], **m}
    print(format_table([row], ["finger", "validate", "n_frames", "n_invalid", "rms_n", "rms_normal_n",
                               "rms_shear_x_n", "rms_shear_y_n", "rms_normal_pct_range", "train_rms_n",
                               "lag_tau_s"]))
    print("\nwrote " + ", ".join(str(p) for p in written))
    return 0


def _load_model(folder: Path, finger: str | None):
    import json

    from forcelfd import registry

    if not (folder / "sensor.json").is_file():
        raise FileFormatError(f"{folder}: no sensor.json (not a folder written by 'calibrate')")
    try:
        node = json.loads((folder / "sensor.json").read_text())
    except ValueError as exc:
        raise FileFormatError(f"{folder / 'sensor.json'}: not valid JSON ({exc})") from None
    src = registry.build("sensor", node)
    fingers = sorted(p.stem[4:] for p in folder.glob("gls_*.npz"))
    if finger is None:
        if len(fingers) != 1:
            raise DataError(f"{folder}: holds the models of {fingers or 'no finger'}; choose one with --finger")
        finger = fingers[0]
    src.load(folder, fingers=(finger,))
    return src, finger


def _cmd_estimate(args: argparse.Namespace) -> int:
    from forcelfd.runner import format_table

    src, finger = _load_model(Path(args.model), args.finger)
    v = read_video(args.video, offset_s=args.offset or 0.0, fps=args.fps,
                   roi=_parse_roi(args.roi), size_px=src.image_size_px)
    m = src.estimate_frames(finger, v.frames, v.t_s)
    sd = np.sqrt(np.diagonal(m.force_cov, axis1=1, axis2=2))
    _write_estimates(Path(args.out), m, sd)
    print(f"{finger}: {m.valid.sum()} of {m.valid.size} frames valid; wrote {args.out}")
    if args.force:
        columns = args.force_columns.split(",") if args.force_columns else None
        session = RecordedSession(video=v, force=read_force_log(args.force, columns))
        sync = synchronise(session, src.exposure_s)
        keep = np.isin(m.t_s, sync["t_s"])
        d = min(sync["label_n"].shape[1], src.estimators_[finger].n_outputs_)
        rep = force_metrics(sync["label_n"][:, :d], m.force_n[keep][:, :d], m.valid[keep])
        print(format_table([{"finger": finger, "against": Path(args.force).name, **rep}],
                           ["finger", "against", "n_frames", "n_invalid", "rms_n", "rms_normal_n", "rms_shear_x_n",
                            "rms_shear_y_n", "rms_normal_pct_range"]))
    return 0


def _write_estimates(path: Path, m: Any, sd: np.ndarray) -> Path:
    """Estimates as CSV: t_s, forces (N), their standard deviations (N), valid, reason (NaN where invalid)."""
    header = ["t_s", "normal_n", "shear_x_n", "shear_y_n", "sd_normal_n", "sd_shear_x_n", "sd_shear_y_n", "valid",
              "reason"]
    rows = [header]
    num = np.column_stack([m.t_s, m.force_n, sd])
    for k in range(m.t_s.size):
        rows.append([f"{num[k, 0]:.6f}", *(f"{x:.4f}" for x in num[k, 1:]), str(int(m.valid[k])), m.reason[k]])
    text = "\n".join(",".join(r) for r in rows) + "\n"
    return atomic_write(path, lambda f: f.write(text.encode()))


def _cmd_record(args: argparse.Namespace) -> int:
    device = int(args.camera) if str(args.camera).isdigit() else args.camera
    rec = read_camera(device, duration_s=args.duration, fps=args.fps)
    span = rec.t_s[-1] - rec.t_s[0]
    rate = (rec.t_s.size - 1) / span if span > 0 else (args.fps or 30.0)
    out = Path(args.out)
    write_video(out, rec.frames, rate)
    side = write_frame_times(sidecar_path(out), rec.t_s)
    print(f"wrote {out} ({rec.t_s.size} frames at {rate:.4g} fps) and {side} (clock time stamps, s)")
    return 0


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="python -m sensors.nail_cli",
                                description="Calibrate nail_gls on recorded sessions and estimate force from video.")
    sub = p.add_subparsers(dest="command", required=True)

    def video_args(q: argparse.ArgumentParser, many: bool) -> None:
        q.add_argument("--video", action="append" if many else None, required=True,
                       help="video file or image folder" + (" (repeat, one per session)" if many else ""))
        q.add_argument("--force", action="append" if many else None, required=many,
                       help="force log CSV (t_s, normal_n[, shear_x_n, shear_y_n])" + (", one per --video" if many
                                                                                        else ", to compare with"))
        q.add_argument("--offset", action="append" if many else None, type=float,
                       help="added to the frame times (s): without a sidecar <video>.frames.csv the time of the "
                            "first frame on the force log's clock, with one a latency correction"
                            + (" (none or one per --video)" if many else ""))
        q.add_argument("--fps", type=float, help="frame rate (Hz) of an image folder without frames.csv")
        q.add_argument("--roi", help="crop x,y,width,height (px) before the centre square crop")
        q.add_argument("--force-columns", help="names of the time,normal[,shear_x,shear_y] columns of another layout")
        q.add_argument("--finger", default="index" if many else None,
                       help="finger name (default: " + ("index)" if many else "the model folder's only finger)"))

    cal = sub.add_parser("calibrate", help="fit the GLS model on recorded sessions; writes models, report, figures")
    video_args(cal, True)
    cal.add_argument("--validate", default="-1", help="held-out session: index or name (default: the last)")
    cal.add_argument("--set", action="append", metavar="KEY=VALUE", help="a nail_gls parameter (repeatable)")
    cal.add_argument("--out", required=True, help="output folder for gls_<finger>.npz, sensor.json, figures")
    cal.set_defaults(run=_cmd_calibrate)
    est = sub.add_parser("estimate", help="force from a video with a calibrated model; writes a CSV")
    video_args(est, False)
    est.add_argument("--model", required=True, help="folder written by 'calibrate'")
    est.add_argument("--out", required=True, help="output CSV of the estimates")
    est.set_defaults(run=_cmd_estimate)
    rec = sub.add_parser("record", help="record a camera to a video plus its frame times (clock, s)")
    rec.add_argument("--camera", default="0", help="OpenCV camera index or stream URL (default 0)")
    rec.add_argument("--duration", type=float, required=True, help="seconds to record")
    rec.add_argument("--fps", type=float, help="frame rate to request (Hz)")
    rec.add_argument("--out", required=True, help="output video (.avi MJPG or .mp4)")
    rec.set_defaults(run=_cmd_record)
    return p


def main(argv: Sequence[str] | None = None) -> int:
    """The command line; returns the exit status (2 for bad input, printed as one paragraph)."""
    args = _parser().parse_args(argv)
    try:
        return args.run(args)
    except ForcelfdError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
