"""OpenCV pipeline from fingertip frames to the colour vector ``h`` (Lin et al. II-B, fig. 5).

Per frame:

1. **Segment**: the brightness (largest channel) thresholded with Otsu's method: the dark grey
   backdrop against the lit skin and nail, whatever the station's light. The largest outer
   contour is the fingertip; its filled outline is the mask, so a detail inside it (the nail's
   free edge, a blanched patch) cannot open a hole.
2. **Register**: the contour's moments give the centroid, the principal axis (the finger's
   direction, taken tip-up) and the area. An affine map sends the centroid to the centre of a
   ``norm_size x norm_size`` image, the axis to vertical and the area to a fixed fraction of the
   image: translation, rotation and scale jitter are undone and the size is normalised.
   *A finger entering from an image edge* (``finger_enters_from``): a camera close to the nail
   sees the finger reach in from one border, cut by it wherever the finger happens to be. Then
   only the **distal part** is registered: the pixels within ``distal_widths`` finger widths of
   the tip. The axis (pointing away from the entry border) comes from the finger ahead of the
   border cut, squared off, the width from a band behind the round tip, and the distal part's
   centroid and area give the map; the reference mask and the regions are cut at the same
   place, so a frame looks the same however much of the finger lies beyond the border (as long
   as its distal part is in view). A part is smaller than the whole fingertip, so its edges are
   taken to a fraction of a pixel from the brightness across them (whole pixels would make its
   scale jitter by about 1.5 % at 64 px) and its cut is soft; its normalised mask is where its
   warped coverage exceeds one half.
3. **Check**: a frame is invalid, with a reason, when no fingertip is found, it touches the image
   border (with ``finger_enters_from``: any border other than the entry side, or the entry side
   with its distal part: too little of the finger in view), too many of its pixels are clipped
   (saturated) or too dark, or its normalised mask overlaps the finger's reference mask too
   little (bad registration).
4. **Colour**: white balance on the backdrop (its mean colour is scaled to the calibration
   station's), HSV (hue rotated by 180 deg so that skin reds do not wrap around 0/360), and the mean
   H (deg), S (%) and V (%) of fixed cells of a ``grid x grid`` partition that lie inside the
   reference mask: ``h = [H cells, S cells, V cells]``.

Invalid frames get NaN rows in ``h``: never a colour, hence never a force, of zero.
"""

from __future__ import annotations

import dataclasses

import cv2
import numpy as np

from forcelfd.errors import DataError

__all__ = ["NailPipeline", "PipelineResult", "REASONS", "ENTRY_SIDES", "check_frames"]

#: Reasons a frame can be invalid.
REASONS = ("finger not found", "finger out of view", "saturated", "underexposed", "bad registration")
#: Values of ``finger_enters_from``.
ENTRY_SIDES = ("none", "top", "bottom", "left", "right", "auto")
_SIDES = ("top", "bottom", "left", "right")
#: Unit vector (x right, y down) pointing from each border into the image: the tip's direction.
_AWAY = np.array([[0.0, 1.0], [0.0, -1.0], [1.0, 0.0], [-1.0, 0.0]])
_CHANNELS = ("H", "S", "V")


def check_frames(frames: np.ndarray, name: str = "frames") -> np.ndarray:
    """``frames`` as ``(N, S, S, 3)`` uint8 BGR, or a :class:`DataError` naming what is wrong."""
    arr = np.asarray(frames)
    if arr.ndim == 3 and arr.shape[-1] == 3:
        arr = arr[None]
    if arr.ndim != 4 or arr.shape[-1] != 3 or arr.shape[1] != arr.shape[2]:
        raise DataError(f"{name}: expected square BGR images of shape (N, S, S, 3), got {arr.shape}")
    if arr.dtype != np.uint8:
        raise DataError(f"{name}: expected dtype uint8 (8-bit camera frames), got {arr.dtype}")
    if arr.shape[1] < 16:
        raise DataError(f"{name}: images of {arr.shape[1]} px are too small (at least 16 px)")
    return arr


@dataclasses.dataclass(frozen=True, eq=False)
class PipelineResult:
    """Output of :meth:`NailPipeline.transform` for ``N`` frames.

    Attributes
    ----------
    h : ndarray (N, P)
        Colour vectors (NaN rows where invalid).
    valid : ndarray (N,) bool
    reason : tuple of str
        "" for valid frames, else one of :data:`REASONS`.
    affine : ndarray (N, 2, 3)
        Camera -> normalised image maps (NaN where no fingertip was found).
    iou : ndarray (N,)
        Overlap of the normalised mask with the reference mask (NaN where not computed).
    """

    h: np.ndarray
    valid: np.ndarray
    reason: tuple[str, ...]
    affine: np.ndarray
    iou: np.ndarray


class NailPipeline:
    """Segment, register, normalise and read out the colour vector of fingertip frames.

    Parameters
    ----------
    norm_size_px : int
        Side of the normalised fingertip image (px); a multiple of ``grid``.
    grid : int
        The normalised image is cut into ``grid x grid`` cells; those inside the reference mask
        are the fixed regions of ``h``.
    fill : float
        Fraction of the normalised image the fingertip's area is scaled to.
    white_balance : bool
        Scale each channel so that the backdrop matches its calibration-station colour.
    min_iou : float
        Least overlap of a frame's normalised mask with the reference mask; below it the frame is
        "bad registration".
    max_saturated_frac : float
        Largest fraction of fingertip pixels with a clipped channel (>= 250 DN) before the frame
        is "saturated".
    min_value : float
        Least mean brightness (DN) of the fingertip before the frame is "underexposed".
    min_area_frac : float
        Least fingertip area, as a fraction of the image, for it to count as found (at most 70 %).
    min_contrast : float
        Least brightness (DN) of the fingertip above the backdrop for it to count as found.
    hsv_of : {"regions", "pixels"}
        HSV of each region's mean colour (the default: averaging first keeps pixel noise out of
        the nonlinear hue), or the mean of each region's per-pixel HSV.
    finger_enters_from : {"none", "top", "bottom", "left", "right", "auto"}
        The image border the finger reaches in from. ``"none"`` (the default): the whole
        fingertip is in view, a contour touching any border is "finger out of view", and the
        whole fingertip is registered (tip up the image). A side: a contour may touch that
        border (not the others), the tip points away from it, and the distal part is registered
        (see the module notes), in every frame, cut or not. ``"auto"``: per frame the one border
        the contour touches (two or more: out of view); a frame touching none is registered as
        if the finger came from the side most calibration frames came from (``"bottom"`` if none
        touched a border).
    distal_widths : float
        Length of the registered distal part in finger widths, with ``finger_enters_from`` (a
        human nail is about one finger width long; the default keeps the nail and its rim).
    """

    def __init__(self, norm_size_px: int = 48, grid: int = 12, fill: float = 0.30, white_balance: bool = True,
                 min_iou: float = 0.90, max_saturated_frac: float = 0.02, min_value: float = 20.0,
                 min_area_frac: float = 0.04, min_contrast: float = 15.0, hsv_of: str = "regions",
                 finger_enters_from: str = "none", distal_widths: float = 1.2) -> None:
        if norm_size_px % grid:
            raise DataError(f"norm_size_px ({norm_size_px}) must be a multiple of grid ({grid})")
        if finger_enters_from not in ENTRY_SIDES:
            raise DataError(f"finger_enters_from must be one of {', '.join(ENTRY_SIDES)}, got {finger_enters_from!r}")
        if not distal_widths >= 1.0:
            raise DataError(f"distal_widths must be at least 1 (finger widths; the width is measured 0.6-1 widths "
                            f"behind the tip), got {distal_widths}")
        self.norm_size_px = int(norm_size_px)
        self.grid = int(grid)
        self.fill = float(fill)
        self.white_balance = bool(white_balance)
        self.min_iou = float(min_iou)
        self.max_saturated_frac = float(max_saturated_frac)
        self.min_value = float(min_value)
        self.min_area_frac = float(min_area_frac)
        self.min_contrast = float(min_contrast)
        if hsv_of not in ("regions", "pixels"):
            raise DataError(f"hsv_of must be 'regions' or 'pixels', got {hsv_of!r}")
        self.hsv_of = hsv_of
        self.finger_enters_from = finger_enters_from
        self.distal_widths = float(distal_widths)

    # --- fitted state ------------------------------------------------------------------------

    @property
    def fitted(self) -> bool:
        return hasattr(self, "cells_")

    @property
    def n_features(self) -> int:
        """Length ``P`` of the colour vector (3 channels x number of cells)."""
        self._check_fitted()
        return 3 * int(self.cells_.size)

    def _check_fitted(self) -> None:
        if not self.fitted:
            raise DataError("NailPipeline: call fit(frames) on calibration frames first (it sets the "
                            "reference mask, the regions and the backdrop's white reference)")

    def fit(self, frames: np.ndarray) -> NailPipeline:
        """Set the reference mask, the fixed regions and the white reference from calibration frames."""
        frames = check_frames(frames)
        geo = self._register(frames, fitting=True)
        self._fit_reference(geo, self._warp(frames, geo)[1])
        return self

    def fit_transform(self, frames: np.ndarray) -> PipelineResult:
        """:meth:`fit` on ``frames``, then :meth:`transform` them (each frame registered once)."""
        frames = check_frames(frames)
        geo = self._register(frames, fitting=True)
        aligned, norm_masks = self._warp(frames, geo)
        self._fit_reference(geo, norm_masks)
        return self._finish(geo, aligned, norm_masks)

    def _fit_reference(self, geo: dict, norm_masks: np.ndarray) -> None:
        ok = geo["reason"] == ""
        if not np.any(ok):
            reasons, counts = np.unique(geo["reason"], return_counts=True)
            seen = ", ".join(f"{r} ({c})" for r, c in zip(reasons, counts))
            hint = ("; a finger that enters the image from an edge needs finger_enters_from (top, bottom, left, "
                    "right or auto)" if "finger out of view" in reasons and self.finger_enters_from == "none" else "")
            raise DataError(f"NailPipeline.fit: no fingertip was found in view in any calibration frame "
                            f"(frames: {seen}){hint}")
        ref_mask = (norm_masks[ok].mean(axis=0) >= 0.5).astype(np.float32)
        n, g = self.norm_size_px, self.grid
        inside = cv2.erode(ref_mask, np.ones((3, 3), np.uint8))
        cell_min = inside.reshape(g, n // g, g, n // g).min(axis=(1, 3))
        cells = np.flatnonzero(cell_min.ravel() >= 1.0)
        if cells.size < 2:
            raise DataError(f"NailPipeline.fit: only {cells.size} grid cells lie inside the fingertip; "
                            f"use a finer grid (grid={g}) or a larger fill ({self.fill})")
        self.ref_mask_, self.bg_ref_, self.cells_ = ref_mask, np.median(geo["bg"][ok], axis=0), cells
        if self.finger_enters_from == "auto":
            self.entry_ = int(geo["default_side"])

    def state(self) -> dict[str, np.ndarray]:
        """The fitted state as arrays (for saving)."""
        self._check_fitted()
        out = {"ref_mask": self.ref_mask_, "bg_ref": self.bg_ref_, "cells": self.cells_}
        if self.finger_enters_from == "auto":
            out["entry_side"] = np.array(self.entry_)
        return out

    def set_state(self, arrays: dict[str, np.ndarray]) -> NailPipeline:
        """Restore a state saved with :meth:`state`."""
        try:
            ref = np.asarray(arrays["ref_mask"], dtype=np.float32)
            bg = np.asarray(arrays["bg_ref"], dtype=np.float64)
            cells = np.asarray(arrays["cells"], dtype=np.int64)
        except KeyError as exc:
            raise DataError(f"NailPipeline state: missing array {exc}") from None
        if ref.shape != (self.norm_size_px,) * 2 or bg.shape != (3,) or cells.ndim != 1 or \
                np.any((cells < 0) | (cells >= self.grid ** 2)):
            raise DataError(f"NailPipeline state does not fit this pipeline (norm_size_px={self.norm_size_px}, "
                            f"grid={self.grid}): ref_mask {ref.shape}, bg_ref {bg.shape}, cells {cells.shape}")
        self.ref_mask_, self.bg_ref_, self.cells_ = ref, bg, cells
        if self.finger_enters_from == "auto":
            side = int(np.asarray(arrays.get("entry_side", _SIDES.index("bottom"))))
            if not 0 <= side < len(_SIDES):
                raise DataError(f"NailPipeline state: entry_side {side} is not one of 0-3 ({', '.join(_SIDES)})")
            self.entry_ = side
        return self

    # --- per-frame geometry ------------------------------------------------------------------

    @staticmethod
    def _skin_map(frames: np.ndarray) -> np.ndarray:
        """Brightness (largest channel, DN, uint8): the fingertip is brighter than the backdrop."""
        return np.maximum(np.maximum(frames[..., 0], frames[..., 1]), frames[..., 2])

    def _register(self, frames: np.ndarray, fitting: bool = False) -> dict[str, np.ndarray]:
        """Segment and register every frame: masks, affine maps, backdrop colour, exposure, reasons.

        ``fitting``: the frames are calibration frames (with ``"auto"`` the side of frames touching
        no border is taken from them rather than from the fitted state).
        """
        N, S = frames.shape[:2]
        skin = self._skin_map(frames)
        masks = np.zeros((N, S, S), dtype=np.uint8)
        affine = np.full((N, 2, 3), np.nan)
        bg = np.full((N, 3), np.nan)
        value = np.full(N, np.nan)
        clipped = np.full(N, np.nan)
        reason = np.full(N, "", dtype=object)
        n = self.norm_size_px
        c_n = (n - 1) / 2.0
        target_area = self.fill * n * n
        min_area, max_area = self.min_area_frac * S * S, 0.7 * S * S
        k = max(3, (S // 16) | 1)
        grow = np.ones((k, k), np.uint8)
        hot = (skin >= 250).view(np.uint8)
        touched = np.zeros((N, len(_SIDES)), dtype=bool)
        for i in range(N):   # one contour search per frame (OpenCV), never a loop over pixels
            _, binary = cv2.threshold(skin[i], 0, 255, cv2.THRESH_BINARY + cv2.THRESH_OTSU)
            contours, _ = cv2.findContours(binary, cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_SIMPLE)
            if not contours:
                reason[i] = "finger not found"
                continue
            contour = max(contours, key=cv2.contourArea)
            m = cv2.moments(contour)
            if not min_area <= m["m00"] <= max_area:
                reason[i] = "finger not found"
                continue
            mask = masks[i]
            cv2.drawContours(mask, [contour], -1, 1, thickness=cv2.FILLED)
            area = max(cv2.countNonZero(mask), 1)
            value[i] = cv2.mean(skin[i], mask)[0]
            clipped[i] = cv2.countNonZero(hot[i] & mask) / area
            bg[i] = cv2.mean(frames[i], 1 - cv2.dilate(mask, grow))[:3]
            if value[i] >= self.min_value and value[i] - bg[i].max() < self.min_contrast:
                reason[i] = "finger not found"      # Otsu split noise: nothing stands out of the backdrop
                mask[:] = 0
                continue
            x, y, w, h = cv2.boundingRect(contour)
            touched[i] = (y <= 0, y + h >= S, x <= 0, x + w >= S)     # top, bottom, left, right
            if self.finger_enters_from != "none":
                continue                     # registered on the distal part below
            if x <= 0 or y <= 0 or x + w >= S or y + h >= S:
                reason[i] = "finger out of view"
            cx, cy = m["m10"] / m["m00"], m["m01"] / m["m00"]
            theta = 0.5 * np.arctan2(2 * m["mu11"], m["mu20"] - m["mu02"])   # major axis vs +x (y down)
            ex, ey = np.cos(theta), np.sin(theta)
            if ey > 0:                       # take the axis pointing up the image: towards the tip
                ex, ey = -ex, -ey
            s = np.sqrt(target_area / m["m00"])
            # rotate (ex, ey) onto (0, -1): rows of R are the new x (right) and y (down) directions
            R = np.array([[-ey, ex], [-ex, -ey]]) * s
            affine[i, :, :2] = R
            affine[i, :, 2] = np.array([c_n, c_n]) - R @ np.array([cx, cy])
        geo = {"mask": masks, "affine": affine, "reason": reason, "bg": bg, "skin": skin, "value": value,
               "clipped": clipped, "alpha": None}
        if self.finger_enters_from != "none":
            self._register_distal(geo, touched, hot, fitting)
        return geo

    def _entry_sides(self, touched: np.ndarray, found: np.ndarray, fitting: bool
                     ) -> tuple[np.ndarray, np.ndarray, int]:
        """Per frame the side (index into top, bottom, left, right) the finger enters from, whether
        the contour touches a border it may not, and the side of frames that touch none."""
        n_touched = touched.sum(axis=1)
        if self.finger_enters_from != "auto":
            k = _SIDES.index(self.finger_enters_from)
            others = np.delete(touched, k, axis=1).any(axis=1)
            return np.full(touched.shape[0], k), others, k
        if not fitting:
            default = self.entry_
        else:                                # fitting: the side most frames that touch one border enter from
            counts = touched[found & (n_touched == 1)].sum(axis=0)
            default = int(np.argmax(counts)) if counts.any() else _SIDES.index("bottom")
        side = np.where(n_touched == 1, np.argmax(touched, axis=1), default)
        return side, n_touched > 1, default

    def _register_distal(self, geo: dict, touched: np.ndarray, hot: np.ndarray, fitting: bool) -> None:
        """Register the distal part of each found fingertip (``finger_enters_from`` set): fills
        ``geo``'s affine maps, part masks, exposure and reasons in place."""
        masks, reason = geo["mask"], geo["reason"]
        N, S = masks.shape[:2]
        found = reason != "finger not found"
        side, out_of_view, geo["default_side"] = self._entry_sides(touched, found, fitting)
        alpha = np.zeros_like(masks)
        n = self.norm_size_px
        c_n = (n - 1) / 2.0
        target_area = self.fill * n * n
        for i in np.flatnonzero(found):   # per frame a few moments of its mask pixels (vectorised over them)
            ys, xs, cover = _coverage(geo["skin"][i], masks[i])
            centre, axis, share = _distal_part(xs.astype(float), ys.astype(float), cover, S, _AWAY[side[i]],
                                               self.distal_widths)
            weight = cover * share               # the part's coverage, subpixel at its edges and its cut
            alpha[i, ys, xs] = np.rint(255 * weight).astype(np.uint8)
            py, px = ys[weight >= 0.5], xs[weight >= 0.5]
            if out_of_view[i] or py.size == 0 or py.min() <= 0 or px.min() <= 0 or py.max() >= S - 1 or \
                    px.max() >= S - 1:           # another border, or the distal part itself cut: too little in view
                reason[i] = "finger out of view"
            part = (alpha[i] >= 128).view(np.uint8)
            geo["value"][i] = cv2.mean(geo["skin"][i], part)[0]
            geo["clipped"][i] = cv2.countNonZero(hot[i] & part) / max(cv2.countNonZero(part), 1)
            ex, ey = axis
            R = np.array([[-ey, ex], [-ex, -ey]]) * np.sqrt(target_area / max(weight.sum(), 1.0))
            geo["affine"][i, :, :2] = R
            geo["affine"][i, :, 2] = np.array([c_n, c_n]) - R @ centre
        geo["alpha"] = alpha

    # --- the colour vector -------------------------------------------------------------------

    def transform(self, frames: np.ndarray) -> PipelineResult:
        """Colour vectors and validity of ``frames`` ``(N, S, S, 3)`` uint8 BGR."""
        self._check_fitted()
        frames = check_frames(frames)
        geo = self._register(frames)
        return self._finish(geo, *self._warp(frames, geo))

    def _finish(self, geo: dict, aligned: np.ndarray, norm_masks: np.ndarray) -> PipelineResult:
        """Checks and colour vectors of registered, normalised frames."""
        reason = geo["reason"].copy()
        N = reason.size
        found = reason != "finger not found"
        reason[(reason == "") & (geo["clipped"] > self.max_saturated_frac)] = "saturated"
        reason[(reason == "") & (geo["value"] < self.min_value)] = "underexposed"
        iou = np.full(N, np.nan)
        iou[found] = self._soft_iou(norm_masks[found])
        reason[(reason == "") & ~(iou >= self.min_iou)] = "bad registration"
        valid = reason == ""
        h = np.full((N, self.n_features), np.nan)
        if np.any(valid):
            h[valid] = self._colour_vector(aligned[valid], geo["bg"][valid])
        return PipelineResult(h=h, valid=valid, reason=tuple(str(r) for r in reason), affine=geo["affine"],
                              iou=iou)

    def _warp(self, frames: np.ndarray, geo: dict) -> tuple[np.ndarray, np.ndarray]:
        """Normalised BGR images (N, n, n, 3) uint8 and masks (N, n, n) in [0, 1]; zeros where not found."""
        N, S = frames.shape[:2]
        n = self.norm_size_px
        rgba = np.empty((N, S, S, 4), dtype=np.uint8)
        rgba[..., :3] = frames
        if geo["alpha"] is None:             # the whole fingertip
            np.multiply(geo["mask"], 255, out=rgba[..., 3])
        else:                                # its distal part, with a soft cut
            rgba[..., 3] = geo["alpha"]
        out = np.zeros((N, n, n, 4), dtype=np.uint8)
        affine = geo["affine"]
        for i in np.flatnonzero(geo["reason"] != "finger not found"):   # one OpenCV warp per frame
            cv2.warpAffine(rgba[i], affine[i], (n, n), dst=out[i], flags=cv2.INTER_LINEAR)
        if geo["alpha"] is not None:         # the distal part's coverage: its mask is where it is over half
            return out[..., :3], (out[..., 3] >= 128).astype(np.float32)
        return out[..., :3], out[..., 3].astype(np.float32) * np.float32(1 / 255.0)

    def _soft_iou(self, norm_masks: np.ndarray) -> np.ndarray:
        """Fuzzy intersection over union of normalised masks (N, n, n) in [0, 1] with the reference."""
        m = norm_masks.reshape(norm_masks.shape[0], -1)
        ref = self.ref_mask_.ravel()
        inter = m @ ref
        union = m.sum(axis=1) + ref.sum() - inter
        return inter / np.maximum(union, 1e-9)

    def _cell_means(self, img: np.ndarray) -> np.ndarray:
        """Mean of each grid cell, ``(N, grid*grid, C)``, of float32 images ``(N, n, n, C)``."""
        N, n, _, C = img.shape
        g = self.grid
        # block averaging of the frames stacked into one tall image: one OpenCV call for the batch
        small = cv2.resize(img.reshape(N * n, n, C), (g, N * g), interpolation=cv2.INTER_AREA)
        return small.reshape(N, g * g, C)

    def _colour_vector(self, aligned: np.ndarray, bg: np.ndarray) -> np.ndarray:
        """``h`` (N, P) from normalised uint8 BGR images and their backdrop colours (N, 3)."""
        N = aligned.shape[0]
        img = aligned.astype(np.float32) * np.float32(1 / 255.0)
        wb = (self.bg_ref_ / np.maximum(bg, 1.0)).astype(np.float32)[:, None, :] if self.white_balance else None
        if self.hsv_of == "regions":     # HSV of each region's mean colour (white balance commutes with the mean)
            cells = self._cell_means(img)[:, self.cells_, :]
            if wb is not None:
                cells = np.clip(cells * wb, 0, 1)
            hsv = _hsv(cells)
        else:                            # mean of each region's per-pixel HSV
            if wb is not None:
                img = np.clip(img * wb[:, None], 0, 1)
            hsv = self._cell_means(_hsv(img))[:, self.cells_, :]
        return hsv.transpose(0, 2, 1).reshape(N, -1).astype(np.float64)

    def feature_names(self) -> list[str]:
        """Names of the entries of ``h``: ``"H[r,c]"``, ``"S[r,c]"``, ``"V[r,c]"`` (cell row, column)."""
        self._check_fitted()
        rc = [divmod(int(c), self.grid) for c in self.cells_]
        return [f"{ch}[{r},{c}]" for ch in _CHANNELS for r, c in rc]

    # --- figure 5 ----------------------------------------------------------------------------

    def steps(self, frame: np.ndarray) -> dict[str, np.ndarray]:
        """The intermediate images of one frame, for the segmentation figure (Lin et al. fig. 5).

        Returns ``original`` (BGR), ``skin`` (brightness map that is thresholded), ``mask`` (filled outline),
        ``part`` (the registered part of the mask: all of it, or the distal part with ``finger_enters_from``),
        ``aligned`` (normalised BGR), ``hsv`` (normalised H deg rotated, S %, V %), ``regions``
        (cell index map of the fixed regions, -1 outside) and ``affine`` (2x3).
        """
        self._check_fitted()
        frames = check_frames(frame, "frame")[:1]
        geo = self._register(frames)
        found = geo["reason"] != "finger not found"
        aligned, _ = self._warp(frames, geo)
        n, g = self.norm_size_px, self.grid
        img = aligned[0].astype(np.float32) / 255.0
        if self.white_balance and found[0]:
            img = np.clip(img * (self.bg_ref_ / np.maximum(geo["bg"][0], 1.0)).astype(np.float32), 0, 1)
        hsv = _hsv(img)
        cell_map = np.full(g * g, -1)
        cell_map[self.cells_] = np.arange(self.cells_.size)
        regions = np.kron(cell_map.reshape(g, g), np.ones((n // g, n // g), dtype=int))
        part = geo["mask"][0] if geo["alpha"] is None else geo["alpha"][0] / 255.0
        return {"original": frames[0], "skin": geo["skin"][0], "mask": geo["mask"][0], "part": part,
                "aligned": aligned[0], "hsv": hsv, "regions": regions, "affine": geo["affine"][0],
                "reason": str(geo["reason"][0])}


def _coverage(skin: np.ndarray, mask: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Pixels ``(ys, xs)`` of a fingertip with their coverage in [0, 1]: subpixel edges from brightness.

    Inside the mask (eroded by 1 px) the coverage is 1; across its edge (a 2-px band) it is the
    brightness scaled from the backdrop's (0) to that just inside the edge (1), so the area, width
    and tip of the fingertip move smoothly with it rather than in whole pixels.
    """
    k3 = np.ones((3, 3), np.uint8)
    inner = cv2.erode(mask, k3)
    core = cv2.erode(inner, k3)
    band = (cv2.dilate(mask, k3) > 0) & (inner == 0)
    rim = (inner > 0) & (core == 0)
    far = cv2.dilate(mask, np.ones((7, 7), np.uint8)) == 0
    cover = mask.astype(np.float32)
    if rim.any() and far.any():
        lo, hi = float(np.median(skin[far])), float(np.median(skin[rim]))
        if hi - lo > 1.0:
            cover = inner.astype(np.float32)
            cover[band] = np.clip((skin[band] - lo) / (hi - lo), 0.0, 1.0)
    ys, xs = np.nonzero(cover > 0)
    return ys, xs, cover[ys, xs].astype(np.float64)


def _distal_part(xs: np.ndarray, ys: np.ndarray, cover: np.ndarray, size: int, away: np.ndarray, widths: float,
                 n_iter: int = 2) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The distal part of a fingertip's pixels ``(xs, ys)`` (px) of ``cover`` (0-1) in a ``size`` image.

    *Axis*: the principal direction (signed along ``away``, towards the tip) of the finger ahead
    of its most distal pixel on the image border (all of it if none is): the finger cut square
    to its axis, so a border that cuts it aslant does not tilt the axis. *Tip*: the farthest edge
    along the axis. *Width* ``w``: the mean width (area over length) of the band 0.6-1.0 widths
    behind the tip, past the round end. *Part*: what lies within ``widths`` widths of the tip,
    each pixel taken as a 1-px slab along the axis so that the ones the cut line crosses weigh
    the fraction ahead of it (area and moments vary smoothly with the pose). The axis and the
    width are re-estimated ``n_iter`` times. Returns the part's centroid ``(2,)`` (x, y), the unit
    axis ``(2,)`` and each pixel's share in the part ``(n,)`` in [0, 1] (its weight: share x cover).
    """
    pts = np.column_stack([xs, ys])
    on_border = ((xs <= 0) | (ys <= 0) | (xs >= size - 1) | (ys >= size - 1)) & (cover >= 0.5)
    ahead = cover
    for _ in range(n_iter + 1):
        axis, minor = _principal_axis(pts, ahead, away)
        proj = pts @ axis
        if on_border.any():
            ahead = cover * _slab_weight(proj, proj[on_border].max() + 0.5)
            if ahead.sum() < 0.25 * cover.sum():  # hardly any finger ahead of the border: use all of it
                ahead = cover                     # (its distal part then reaches the border: out of view)
    tip = float(np.max(proj + cover - 0.5))           # a pixel of coverage c: its edge c - 1/2 px past its centre
    width = np.sqrt(12.0 * minor)                      # a first guess: exact for a bar
    for _ in range(n_iter):
        width = max((cover * _slab_weight(proj, tip - width, tip - 0.6 * width)).sum() / (0.4 * width), 1.0)
    share = _slab_weight(proj, tip - widths * width)
    weight = cover * share
    return weight @ pts / weight.sum(), axis, share


def _principal_axis(pts: np.ndarray, weight: np.ndarray, away: np.ndarray) -> tuple[np.ndarray, float]:
    """Unit major axis of weighted points, signed along ``away``, and the minor variance (px^2)."""
    total = weight.sum()
    d = pts - weight @ pts / total
    evals, evecs = np.linalg.eigh((d * weight[:, None]).T @ d / total)
    axis = evecs[:, 1] if evecs[:, 1] @ away >= 0 else -evecs[:, 1]
    return axis, max(float(evals[0]), 1e-12)


def _slab_weight(proj: np.ndarray, lo: float, hi: float = np.inf) -> np.ndarray:
    """Fraction of each pixel, a 1-px slab ``[p - 0.5, p + 0.5]`` along the axis, inside ``[lo, hi]``."""
    return np.clip(np.minimum(proj + 0.5, hi) - np.maximum(proj - 0.5, lo), 0.0, 1.0)


def _hsv(img: np.ndarray) -> np.ndarray:
    """HSV of float BGR in [0, 1] (any leading shape): hue (deg) rotated by 180, S and V in %."""
    shape = img.shape
    flat = np.ascontiguousarray(img, dtype=np.float32).reshape(-1, 1, 3)
    hsv = cv2.cvtColor(flat, cv2.COLOR_BGR2HSV).reshape(shape)
    hsv[..., 0] = (hsv[..., 0] + 180.0) % 360.0     # skin reds away from the 0/360 wrap
    hsv[..., 1:] *= 100.0
    return hsv
