"""Simulated nail camera: colour images of a fingertip whose nail and skin colour respond to force.

The model follows Lin et al. (sections I and II-B) and the fingernail-imaging work they build on:
pressing the fingertip squeezes blood out of the nail bed (it whitens) and pools it in parts of the
surrounding skin (it darkens and reddens); shear shifts the pattern sideways or fore-aft. Each
finger gets its own random, smooth, saturating response (seeded), so no single pixel is a force
sensor and a linear model of colour against force is only an approximation.

Image formation, per frame (all vectorised over a batch of frames):

1. *Coloration dynamics*: the tissue follows an effective force that lags the true force with a
   first-order time constant, ``tau_load_s`` while a force component is larger in magnitude than
   its lagged value (the tissue is being squeezed) and ``tau_unload_s`` otherwise (the paper:
   "time constants were different ... (loading and unloading) and the typical time constant is
   around 0.2 second").
2. *Exposure*: the camera (30 fps) integrates the effective force over its exposure window; the
   1 kHz force samples are averaged over the same window.
3. *Canonical fingertip*: ``base + r(f) @ fields``: ``M`` random spatial fields (sums of
   Gaussian blobs on the nail and the skin), each with a colour direction (blanching towards
   white, pooling towards dark red) and a saturating response ``r = sat(w_n f_n) + sat(w_x f_x +
   w_y f_y)``, ``sat(z) = tanh(g z) / g``, to random weights (shear weights follow the field's
   place on the fingertip and balance out over the fields: shear moves blood, it does not remove it).
4. *Pose*: translation, rotation and scale jitter (a smooth random walk) maps the canonical
   fingertip into the camera image over a neutral grey backdrop.
5. *Illumination*: per station gain, offset and colour temperature, per-frame flicker and
   vignetting.
6. *Sensor*: an RGGB Bayer mosaic with shot and read noise per photosite, an 8-bit ADC (clipping
   at 255 is where a frame saturates), demosaicing, then JPEG compression (OpenCV's libjpeg).

Units: forces in N (normal, shear x, shear y), times in s, pixel values in DN (0-255).
"""

from __future__ import annotations

import dataclasses
import zlib

import cv2
import numpy as np

from forcelfd.errors import DataError

__all__ = ["FingerModel", "Illumination", "SensorModel", "make_finger", "render_frames", "asymmetric_lag",
           "exposure_average", "ltv_lag", "pose_track", "frame_times", "BACKGROUND_DN", "finger_seed", "entry_pose"]

#: Neutral grey backdrop of both stations (DN, before illumination). The pipeline uses it as white reference.
BACKGROUND_DN = 70.0
#: Force scales (N) that normalise the normal and shear components before the response nonlinearity.
NORMAL_SCALE_N = 8.0
SHEAR_SCALE_N = 3.0


def finger_seed(seed: int, finger: str, stream: str = "finger") -> list[int]:
    """A seed sequence for a named finger and stream (``"finger"``, ``"calib"``, ``"demo"``...)."""
    return [int(seed) & 0xFFFFFFFF, zlib.crc32(finger.encode()), zlib.crc32(stream.encode())]


# --- the finger ------------------------------------------------------------------------------------

@dataclasses.dataclass(frozen=True, eq=False)
class FingerModel:
    """One finger's appearance and colour response, on a canonical ``size x size`` image.

    Attributes
    ----------
    name : str
        Finger name ("index", "thumb", ...).
    size : int
        Canonical image size (px), equal to the camera image size.
    alpha : ndarray (size, size) float32
        Fingertip silhouette (1 inside, soft 1-px edge).
    base : ndarray (size, size, 3) float32
        Colour (BGR, DN) at zero force, composited over the grey backdrop.
    fields : ndarray (M, size*size*3) float32
        Colour change of each response field per unit response (DN), zero off the finger.
    weights : ndarray (M, 3)
        Direction in normalised force space each field responds to.
    gains : ndarray (M,)
        Nonlinearity of each field (0: linear), see :meth:`response`.
    nail : ndarray (size, size) float32
        Nail mask (for figures and tests).
    """

    name: str
    size: int
    alpha: np.ndarray
    base: np.ndarray
    fields: np.ndarray
    weights: np.ndarray
    gains: np.ndarray
    nail: np.ndarray

    @property
    def n_fields(self) -> int:
        return int(self.gains.size)

    def response(self, force_n: np.ndarray) -> np.ndarray:
        """Field responses ``(N, M)`` to forces ``(N, 3)`` (N).

        ``sat(w_n f_n) + sat(w_x f_x + w_y f_y)`` on normalised forces, ``sat(z) = tanh(g z) / g``:
        pressing saturates as the nail bed empties, shear shifts blood and saturates on its own.
        The slope at zero force is 1 whatever the gain ``g``; ``g`` only sets how soon it saturates.
        """
        f = np.asarray(force_n, dtype=np.float64) / np.array([NORMAL_SCALE_N, SHEAR_SCALE_N, SHEAR_SCALE_N])
        g = self.gains
        safe = np.where(g > 1e-9, g, 1.0)

        def sat(z):
            return np.where(g > 1e-9, np.tanh(safe * z) / safe, z)

        return sat(f[:, :1] * self.weights[:, 0]) + sat(f[:, 1:] @ self.weights[:, 1:].T)

    @property
    def box(self) -> tuple[int, int, int, int]:
        """Rows ``y0:y1`` and columns ``x0:x1`` of the canonical image that hold the finger."""
        rows = np.flatnonzero(self.alpha.max(axis=1) > 0)
        cols = np.flatnonzero(self.alpha.max(axis=0) > 0)
        y0, x0 = max(rows[0] - 1, 0), max(cols[0] - 1, 0)
        return int(y0), int(min(rows[-1] + 2, self.size)), int(x0), int(min(cols[-1] + 2, self.size))

    def canonical(self, force_n: np.ndarray, crop: bool = False) -> np.ndarray:
        """Canonical colour images ``(N, size, size, 3)`` float32 (DN) at ``force_n``, over the backdrop.

        With ``crop`` only the finger's :attr:`box` is computed (the rest is backdrop).
        """
        r = self.response(force_n).astype(np.float32)
        y0, y1, x0, x1 = self.box if crop else (0, self.size, 0, self.size)
        key = (y0, y1, x0, x1)
        cache = self.__dict__.setdefault("_crop_cache", {})
        if key not in cache:
            f = self.fields.reshape(-1, self.size, self.size, 3)[:, y0:y1, x0:x1]
            cache[key] = (np.ascontiguousarray(f).reshape(f.shape[0], -1),
                          np.ascontiguousarray(self.base[y0:y1, x0:x1]).reshape(1, -1))
        fields, base = cache[key]
        img = r @ fields
        img += base
        return img.reshape(-1, y1 - y0, x1 - x0, 3)


def _sdf_round_box(u, v, cu, cv, half_w, half_h, radius):
    """Signed distance (px) to a rounded box centred at (cu, cv)."""
    qu = np.abs(u - cu) - (half_w - radius)
    qv = np.abs(v - cv) - (half_h - radius)
    outside = np.hypot(np.maximum(qu, 0), np.maximum(qv, 0))
    inside = np.minimum(np.maximum(qu, qv), 0)
    return outside + inside - radius


def _finger_sdf(u, v, half_w, v_tip, v_base):
    """Signed distance (px) to the fingertip silhouette: a bar with a round distal end."""
    vc = v_tip - half_w
    bar = np.maximum(np.abs(u) - half_w, v_base - v)
    cap = np.hypot(u, v - vc) - half_w
    return np.where(v < vc, bar, cap)


def make_finger(name: str, seed: int, size: int, *, n_fields: int = 10, nonlinearity: float = 1.0,
                amplitude_dn: float = 45.0, width_frac: float = 0.40) -> FingerModel:
    """Draw a finger's appearance and random colour response (seeded by ``seed`` and ``name``).

    Parameters
    ----------
    name : str
        Finger name; the thumb is drawn wider and shorter.
    seed : int
        Subject seed: the same seed and name give the same finger.
    size : int
        Image size (px).
    n_fields : int
        Number of random response fields.
    nonlinearity : float
        Scale of the saturating gains: 0 is linear, 1 saturates noticeably by 8 N.
    amplitude_dn : float
        Colour change of a field at full response (DN).
    width_frac : float
        Finger width as a fraction of the image size.
    """
    rng = np.random.default_rng(finger_seed(seed, name))
    thumb = name.lower().startswith("thumb")
    half_w = 0.5 * size * width_frac * (1.15 if thumb else 1.0) * rng.uniform(0.95, 1.05)
    length = 2 * half_w * (1.35 if thumb else 1.6) * rng.uniform(0.96, 1.04)
    v_tip = 0.5 * length
    v_base = -0.5 * length
    # canonical coordinates: u to the right, v towards the tip (image up), origin at the image centre
    c = (size - 1) / 2.0
    yy, xx = np.mgrid[0:size, 0:size].astype(np.float64)
    u, v = xx - c, c - yy
    alpha = np.clip(0.5 - _finger_sdf(u, v, half_w, v_tip, v_base), 0, 1)
    # nail: a rounded box in the distal part, with skin all round it (hyponychium at the tip)
    nail_hw = half_w * rng.uniform(0.62, 0.70)
    nail_top = v_tip - half_w * rng.uniform(0.22, 0.30)
    nail_h = 2 * half_w * rng.uniform(0.78, 0.90)
    nail_cv = nail_top - nail_h / 2
    nail = np.clip(0.5 - _sdf_round_box(u, v, 0.0, nail_cv, nail_hw, nail_h / 2, 0.45 * nail_hw), 0, 1)
    free_edge = np.clip((v - (nail_top - 0.12 * nail_h)) / 2.0, 0, 1) * nail
    # base colours (BGR, DN) with per-finger variation, cylinder shading across the finger
    skin = np.array([105.0, 125.0, 190.0]) * rng.uniform(0.93, 1.07, 3)
    bed = np.array([135.0, 122.0, 200.0]) * rng.uniform(0.95, 1.05, 3)
    edge = np.array([190.0, 200.0, 215.0])
    shade = 0.72 + 0.28 * np.sqrt(np.clip(1 - (u / half_w) ** 2, 0, 1))
    colour = skin * (1 - nail[..., None]) + bed * (nail - free_edge)[..., None] + edge * free_edge[..., None]
    base = colour * (shade * alpha)[..., None] + (1 - alpha[..., None]) * BACKGROUND_DN
    # response fields: half on the nail, half on the surrounding skin
    fields, weights = [], []
    for m in range(n_fields):
        on_nail = m % 2 == 0
        n_blobs = rng.integers(1, 4)
        blob = np.zeros_like(u)
        for _ in range(n_blobs):
            if on_nail:
                bu, bv = rng.uniform(-0.8, 0.8) * nail_hw, nail_cv + rng.uniform(-0.45, 0.45) * nail_h
            else:
                ang = rng.uniform(-np.pi, np.pi)
                bu, bv = 0.9 * half_w * np.cos(ang), nail_cv + 0.7 * nail_h * np.sin(ang)
            sig = half_w * rng.uniform(0.18, 0.40)
            blob += rng.uniform(0.5, 1.0) * np.exp(-((u - bu) ** 2 + (v - bv) ** 2) / (2 * sig ** 2))
        region = nail - free_edge if on_nail else 1 - nail
        spatial = np.clip(blob, 0, 1.5) * region * alpha * shade
        if on_nail or rng.random() < 0.3:   # blanching: towards a pale yellow-white
            direction = np.array([0.85, 1.0, 0.30]) * rng.uniform(0.7, 1.3, 3)
        else:                               # blood pooling: darker, redder
            direction = np.array([-0.75, -0.95, -0.20]) * rng.uniform(0.7, 1.3, 3)
        fields.append((spatial[..., None] * direction * amplitude_dn * rng.uniform(0.6, 1.2)).ravel())
        # shear pushes blood sideways / fore-aft: the response direction follows the field's position
        cu, cv = np.average(u, weights=spatial + 1e-12), np.average(v - nail_cv, weights=spatial + 1e-12)
        w = np.array([rng.uniform(0.6, 1.3),
                      1.1 * cu / half_w + rng.normal(0, 0.35),
                      1.1 * cv / half_w + rng.normal(0, 0.35)])
        weights.append(w)
    gains = nonlinearity * rng.uniform(0.5, 1.5, n_fields)
    weights = np.array(weights)
    # shear moves blood rather than removing it: over the fingertip its effects balance out
    weights[:, 1:] -= weights[:, 1:].mean(axis=0)
    return FingerModel(name=name, size=size, alpha=alpha.astype(np.float32), base=base.astype(np.float32),
                       fields=np.array(fields, dtype=np.float32), weights=weights, gains=gains,
                       nail=nail.astype(np.float32))


# --- time: dynamics, exposure, frames ----------------------------------------------------------

def ltv_lag(t_s: np.ndarray, x: np.ndarray, tau: np.ndarray, x0: np.ndarray) -> np.ndarray:
    """First-order lag with a time constant per sample: ``s_k = a_k s_{k-1} + (1 - a_k) x_k``.

    Vectorised as a product-scan in log space, in chunks short enough not to underflow.
    """
    dt = np.diff(t_s, prepend=t_s[0])[:, None]
    log_a = -dt / tau                                   # (T, d), <= 0
    out = np.empty_like(x)
    state = x0.astype(np.float64)
    start, T = 0, x.shape[0]
    cum_all = np.cumsum(log_a, axis=0)
    while start < T:
        base = cum_all[start - 1] if start > 0 else np.zeros(x.shape[1])
        # a chunk decays by at most e^-300 (far from float64 underflow); decay is monotone in time
        decay = np.min(cum_all[start:] - base, axis=1)
        stop = start + max(1, int(np.searchsorted(-decay, 300.0, side="right")))
        la = cum_all[start:stop] - base                 # log prod a_1..a_k within the chunk
        A = np.exp(la)
        w = (1 - np.exp(log_a[start:stop])) * x[start:stop] * np.exp(-la)
        out[start:stop] = A * (state + np.cumsum(w, axis=0))
        state = out[stop - 1]
        start = stop
    return out


def asymmetric_lag(t_s: np.ndarray, force_n: np.ndarray, tau_load_s: float, tau_unload_s: float,
                   n_iter: int = 3) -> np.ndarray:
    """Effective force ``(T, d)`` that follows ``force_n`` with a loading/unloading first-order lag.

    A component is *loading* while the true force is farther from zero than the lagged one
    (``|f| > |s|``, the tissue is being squeezed) and *unloading* otherwise. The switching is
    resolved by a few fixed-point passes of a vectorised time-varying filter.

    Parameters
    ----------
    t_s : ndarray (T,)
        Sample times (s), strictly increasing.
    force_n : ndarray (T, d)
        True force (N).
    tau_load_s, tau_unload_s : float
        Time constants (s) while loading and unloading; 0 means no lag.
    """
    x = np.asarray(force_n, dtype=np.float64)
    if max(tau_load_s, tau_unload_s) <= 0:
        return x.copy()
    tl, tu = max(tau_load_s, 1e-6), max(tau_unload_s, 1e-6)
    tau = np.full_like(x, 0.5 * (tl + tu))
    s = x
    for _ in range(n_iter):
        s = ltv_lag(t_s, x, tau, x[0])
        prev = np.vstack([x[:1], s[:-1]])
        tau = np.where(np.abs(x) > np.abs(prev), tl, tu)
    return ltv_lag(t_s, x, tau, x[0])


def frame_times(t_s: np.ndarray, fps: float, exposure_s: float) -> np.ndarray:
    """Mid-exposure time stamps (s) of the frames a camera at ``fps`` takes during ``t_s``."""
    t0, t1 = float(t_s[0]) + exposure_s / 2, float(t_s[-1]) - exposure_s / 2
    if t1 < t0:
        return np.empty(0)
    n = int(np.floor((t1 - t0) * fps + 1e-9)) + 1
    return t0 + np.arange(n) / fps


def exposure_average(t_s: np.ndarray, x: np.ndarray, t_frames: np.ndarray, exposure_s: float) -> np.ndarray:
    """Mean of ``x`` (T, d) over each exposure ``[t - e/2, t + e/2]`` (trapezoid integral, vectorised)."""
    x = np.asarray(x, dtype=np.float64)
    if exposure_s <= 0:
        return np.stack([np.interp(t_frames, t_s, x[:, j]) for j in range(x.shape[1])], axis=1)
    seg = 0.5 * (x[1:] + x[:-1]) * np.diff(t_s)[:, None]
    cum = np.vstack([np.zeros((1, x.shape[1])), np.cumsum(seg, axis=0)])

    def integral(t):
        return np.stack([np.interp(t, t_s, cum[:, j]) for j in range(x.shape[1])], axis=1)

    return (integral(t_frames + exposure_s / 2) - integral(t_frames - exposure_s / 2)) / exposure_s


def pose_track(n: int, fps: float, rng: np.random.Generator, *, shift_px: float, rot_deg: float,
               scale: float, corr_s: float = 0.3) -> np.ndarray:
    """Fingertip pose jitter ``(n, 4)``: shift x, shift y (px), rotation (rad), log scale.

    A stationary AR(1) random walk per coordinate with standard deviations ``shift_px``,
    ``rot_deg`` (deg) and ``scale`` (relative) and correlation time ``corr_s`` (s).
    """
    from scipy.signal import lfilter

    std = np.array([shift_px, shift_px, np.deg2rad(rot_deg), scale])
    rho = float(np.exp(-1.0 / (fps * corr_s))) if corr_s > 0 else 0.0
    z = rng.standard_normal((n, 4))
    z[0] /= np.sqrt(1 - rho ** 2) if rho < 1 else 1.0     # start in the stationary distribution
    walk = lfilter([np.sqrt(1 - rho ** 2)], [1, -rho], z, axis=0)
    return walk * std


def entry_pose(finger: FingerModel, side: str, cut_frac: float = 0.2, scale: float = 1.0) -> np.ndarray:
    """A pose ``(4,)`` (see :func:`pose_track`) that shows ``finger`` entering the image from ``side``.

    The finger is turned so that its tip points away from ``side`` (``"top"``, ``"bottom"``,
    ``"left"`` or ``"right"``), zoomed by ``scale`` and pushed towards that border until the
    proximal ``cut_frac`` of its length lies beyond it: the view of a camera that the finger
    reaches into from one edge. Add it to a :func:`pose_track` jitter for a moving finger.
    """
    turn = {"bottom": 0.0, "right": np.pi / 2, "top": np.pi, "left": -np.pi / 2}
    if side not in turn:
        raise DataError(f"entry_pose: side must be one of {', '.join(turn)}, got {side!r}")
    if not 0 <= cut_frac < 1 or scale <= 0:
        raise DataError(f"entry_pose: expected 0 <= cut_frac < 1 and scale > 0, got cut_frac={cut_frac}, "
                        f"scale={scale}")
    rows = np.flatnonzero(finger.alpha.max(axis=1) > 0)
    c = (finger.size - 1) / 2.0
    base_px = scale * (rows[-1] + 0.5 - c)              # proximal end below the image centre (px)
    length_px = scale * (rows[-1] - rows[0] + 1)
    push = c + 0.5 + cut_frac * length_px - base_px
    dx, dy = {"bottom": (0, push), "right": (push, 0), "top": (0, -push), "left": (-push, 0)}[side]
    return np.array([dx, dy, turn[side], np.log(scale)])


# --- image formation -----------------------------------------------------------------------------

@dataclasses.dataclass(frozen=True)
class Illumination:
    """A station's light: gain, offset (DN), colour temperature (+ warmer: more red, less blue)."""

    gain: float = 1.0
    offset_dn: float = 0.0
    colour_temp: float = 0.0
    flicker: float = 0.0        # per-frame relative gain noise (std)
    vignetting: float = 0.12    # relative fall-off at the image corner

    def channel_gains(self) -> np.ndarray:
        return self.gain * np.array([1 - self.colour_temp, 1.0, 1 + self.colour_temp])


@dataclasses.dataclass(frozen=True)
class SensorModel:
    """Camera sensor: Bayer (RGGB) photosites with read noise (DN) and shot noise (DN^2 per DN of
    signal), 8-bit ADC, demosaicing, then JPEG at ``jpeg_quality`` (0 = uncompressed)."""

    read_noise_dn: float = 1.5
    shot_noise: float = 0.04
    jpeg_quality: int = 90


def _pose_matrices(size: int, poses: np.ndarray) -> np.ndarray:
    """Forward affine maps ``(N, 2, 3)`` canonical -> camera for poses ``(N, 4)``."""
    c = (size - 1) / 2.0
    s = np.exp(poses[:, 3])
    cos, sin = s * np.cos(poses[:, 2]), s * np.sin(poses[:, 2])
    M = np.empty((poses.shape[0], 2, 3))
    # image y points down: a positive angle turns the finger counter-clockwise on screen
    M[:, 0, 0], M[:, 0, 1] = cos, sin
    M[:, 1, 0], M[:, 1, 1] = -sin, cos
    M[:, 0, 2] = c - cos * c - sin * c + poses[:, 0]
    M[:, 1, 2] = c + sin * c - cos * c + poses[:, 1]
    return M


_BAYER = getattr(cv2, "COLOR_BayerRGGB2BGR", cv2.COLOR_BayerBG2BGR)


def _encode_decode(bgr: np.ndarray, quality: int) -> np.ndarray:
    """One frame through the camera's JPEG codec (OpenCV's libjpeg) at ``quality``."""
    ok, buf = cv2.imencode(".jpg", bgr, [cv2.IMWRITE_JPEG_QUALITY, int(quality)])
    if not ok:  # pragma: no cover - libjpeg does not fail on a valid uint8 image
        raise RuntimeError("JPEG encoding failed")
    return cv2.imdecode(buf, cv2.IMREAD_COLOR)


def _vignette(size: int, strength: float) -> np.ndarray:
    c = (size - 1) / 2.0
    yy, xx = np.mgrid[0:size, 0:size]
    r2 = ((xx - c) ** 2 + (yy - c) ** 2) / (2 * c ** 2)
    return (1 - strength * r2).astype(np.float32)


def render_frames(finger: FingerModel, force_n: np.ndarray, poses: np.ndarray, illumination: Illumination,
                  sensor: SensorModel | None, rng: np.random.Generator | None, *,
                  occlusion: np.ndarray | None = None, batch: int = 256) -> np.ndarray:
    """Camera frames ``(N, size, size, 3)`` uint8 BGR of ``finger`` under effective forces ``(N, 3)``.

    Parameters
    ----------
    finger : FingerModel
    force_n : ndarray (N, 3)
        Effective (lagged, exposure-averaged) force per frame (N).
    poses : ndarray (N, 4)
        Pose jitter per frame (see :func:`pose_track`); zeros for the canonical pose.
    illumination : Illumination
    sensor : SensorModel or None
        None renders the scene itself (no mosaic, noise or compression); a sensor with zero noise
        gives the camera's deterministic output (mosaic, demosaicing, JPEG) without randomness.
    rng : numpy Generator or None
        Noise and flicker source (needed unless ``sensor`` is None and there is no flicker).
    occlusion : ndarray (N, 4) or None
        Per frame an occluder rectangle (x0, y0, x1, y1) in px, NaN for none: a dark object edge
        that hides part of the fingertip (demonstration station).
    """
    force_n = np.asarray(force_n, dtype=np.float64)
    poses = np.asarray(poses, dtype=np.float64)
    N, S = force_n.shape[0], finger.size
    if poses.shape != (N, 4):
        raise DataError(f"render_frames: poses must have shape ({N}, 4), got {poses.shape}")
    out = np.empty((N, S, S, 3), dtype=np.uint8)
    mats = _pose_matrices(S, poses)
    y0, _, x0, _ = finger.box                                   # warp from the finger's crop
    mats[:, :, 2] += mats[:, :, :2] @ np.array([x0, y0], dtype=float)
    vig = _vignette(S, illumination.vignetting)
    gains = illumination.channel_gains().astype(np.float32)
    if sensor is None:
        gain_map = vig[..., None] * gains                         # (S, S, 3)
    else:
        gain_map = _mosaic(np.broadcast_to(gains, (1, S, S, 3)))[0] * vig   # per photosite (S, S)
    border = (BACKGROUND_DN,) * 3
    for start in range(0, N, batch):
        stop = min(start + batch, N)
        n = stop - start
        canon = finger.canonical(force_n[start:stop], crop=True)
        img = np.empty((n, S, S, 3), dtype=np.float32)
        for i in range(n):   # one OpenCV warp per frame (never per pixel)
            cv2.warpAffine(canon[i], mats[start + i], (S, S), dst=img[i], flags=cv2.INTER_LINEAR,
                           borderMode=cv2.BORDER_CONSTANT, borderValue=border)
        if occlusion is not None:
            _occlude(img, occlusion[start:stop])
        sig = img if sensor is None else _mosaic(img)
        g = gain_map[None]
        if illumination.flicker > 0 and rng is not None:
            flick = 1 + illumination.flicker * rng.standard_normal(n, dtype=np.float32)
            g = g * flick.reshape((n,) + (1,) * (g.ndim - 1))
        sig *= g
        sig += np.float32(illumination.offset_dn)
        if sensor is None:
            out[start:stop] = np.clip(np.rint(sig), 0, 255)
            continue
        if sensor.read_noise_dn > 0 or sensor.shot_noise > 0:   # sd = sqrt(read^2 + shot * signal)
            sd = np.maximum(sig, 0)
            sd *= np.float32(sensor.shot_noise)
            sd += np.float32(sensor.read_noise_dn ** 2)
            np.sqrt(sd, out=sd)
            sd *= rng.standard_normal(sig.shape, dtype=np.float32)
            sig += sd
        np.rint(sig, out=sig)
        np.clip(sig, 0, 255, out=sig)
        raw = sig.astype(np.uint8)
        for i in range(n):
            bgr = cv2.cvtColor(raw[i], _BAYER)
            out[start + i] = _encode_decode(bgr, sensor.jpeg_quality) if sensor.jpeg_quality > 0 else bgr
    return out


def _mosaic(img: np.ndarray) -> np.ndarray:
    """RGGB Bayer samples ``(N, S, S)`` of BGR images ``(N, S, S, 3)``: what each photosite sees."""
    raw = np.empty(img.shape[:3], dtype=np.float32)
    raw[:, 0::2, 0::2] = img[:, 0::2, 0::2, 2]
    raw[:, 0::2, 1::2] = img[:, 0::2, 1::2, 1]
    raw[:, 1::2, 0::2] = img[:, 1::2, 0::2, 1]
    raw[:, 1::2, 1::2] = img[:, 1::2, 1::2, 0]
    return raw


def _occlude(img: np.ndarray, rects: np.ndarray) -> None:
    """Paint dark occluders (an object edge, DN 25) into the frames that have one."""
    S = img.shape[1]
    for i in np.flatnonzero(np.all(np.isfinite(rects), axis=1)):
        x0, y0, x1, y1 = np.clip(np.round(rects[i]).astype(int), 0, S)
        img[i, y0:y1, x0:x1] = 25.0
