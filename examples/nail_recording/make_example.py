"""Regenerate the recorded-looking nail-camera example in this folder (made by the simulator).

Four sessions of one finger (``index``, subject seed 0), each a video (MJPG ``.avi``, 64 px,
29.97 fps), its frame time stamps (``.frames.csv``, s on the lab clock) and the force sensor's log
(``.force.csv``, s and N): three at the calibration station (force logs at 1000, 500 and 250 Hz)
and one grasp at the demonstration station (other light, more pose jitter, occlusions). Written
through the same writers a real recording uses (``sensors.nail_recording``)::

    python examples/nail_recording/make_example.py
"""

from __future__ import annotations

from pathlib import Path

from sensors.nail_recording import make_example

if __name__ == "__main__":
    folder = Path(__file__).resolve().parent
    paths = make_example(folder, seed=0)
    total = sum(p.stat().st_size for p in paths)
    print(f"wrote {len(paths)} files, {total / 1e6:.2f} MB, to {folder}")
