"""Compiled per-pixel loops over whole images: the background's masked median, channel differences and sums,
colour-table lookups and the skin/sleeve likeness (the tracker's evidence and the segmenter's region tests).

Geometry kernels (rasters, the fit's pairing and normal equations, the search's candidate scores) are in
kernels.py.
"""

from __future__ import annotations

import numba
import numpy as np


@numba.njit(cache=True, nogil=True)
def _ranked(values: np.ndarray, count: int, rank: int, lo: int, hi: int) -> int:
    """The rank-th smallest (from 0) of values[:count], which all lie in [lo, hi]: the least v with more than `rank`
    values at or under it, by bisection (a background pixel's values span a few levels: two or three passes
    without the unpredictable branches of a quickselect)."""
    while lo < hi:
        mid = (lo + hi) >> 1
        under = 0
        for s in range(count):
            under += values[s] <= mid
        if under > rank:
            hi = mid
        else:
            lo = mid + 1
    return lo


@numba.njit(cache=True, nogil=True)
def _lower_median(values: np.ndarray, count: int) -> int:
    """The mean (rounded down) of the two middle values of values[:count]."""
    lo = hi = np.int64(values[0])
    for s in range(1, count):
        v = np.int64(values[s])
        lo, hi = min(lo, v), max(hi, v)
    k = (count - 1) // 2
    low = _ranked(values, count, k, lo, hi)
    if count % 2:
        return low
    under = 0
    for s in range(count):
        under += values[s] <= low
    if under > k + 1:  # the upper middle value is the lower's again
        return low
    return (low + _ranked(values, count, k + 1, low + 1, hi)) // 2


@numba.njit(cache=True, nogil=True)
def masked_median(frames: np.ndarray, masks: np.ndarray, need: float, known: np.ndarray,
                  todo: np.ndarray) -> np.ndarray:
    """uint8 [H, W, C]: per pixel and channel the median (the two middle values' mean, rounded down) over the
    frames [N, H, W, C] that the first of `masks` [M, N, H, W] leaving at least `need` of them free leaves
    free; over all frames where none does. Only where `todo` [H, W]: elsewhere the value is `known`'s.
    A row at a time, each frame's row read in order (per pixel, the frames lie an image apart)."""
    n, h, w, channels = frames.shape
    out = known.copy()
    values = np.empty((w, channels, n), np.uint8)  # a row's pixels' free values, gathered frame by frame
    counts = np.empty(w, np.int64)
    free = np.empty(w, np.int64)
    chosen = np.empty(w, np.int64)
    for i in range(h):
        if not todo[i].any():
            continue
        chosen[:] = -1
        for m in range(masks.shape[0]):  # the first mask that leaves enough frames free wins
            free[:] = 0
            for k in range(n):
                for j in range(w):
                    free[j] += not masks[m, k, i, j]
            undecided = False
            for j in range(w):
                if chosen[j] < 0:
                    if free[j] >= need:
                        chosen[j] = m
                    elif todo[i, j]:
                        undecided = True
            if not undecided:  # the later masks would choose for no pixel of the row that is wanted
                break
        counts[:] = 0
        for k in range(n):
            for j in range(w):
                m = chosen[j]
                if todo[i, j] and (m < 0 or not masks[m, k, i, j]):
                    q = counts[j]
                    for c in range(channels):
                        values[j, c, q] = frames[k, i, j, c]
                    counts[j] = q + 1
        for j in range(w):
            if todo[i, j]:
                for c in range(channels):
                    out[i, j, c] = _lower_median(values[j, c], counts[j])
    return out


@numba.njit(cache=True, nogil=True)
def channel_difference(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """uint8 [H, W]: per pixel the largest absolute difference over the channels of two [H, W, C] uint8 images."""
    h, w, channels = a.shape
    out = np.empty((h, w), np.uint8)
    for i in range(h):
        for j in range(w):
            most = 0
            for c in range(channels):
                d = abs(np.int16(a[i, j, c]) - np.int16(b[i, j, c]))
                if d > most:
                    most = d
            out[i, j] = most
    return out


@numba.njit(cache=True, nogil=True)
def colour_lookup(table: np.ndarray, pixels: np.ndarray, shift: int) -> np.ndarray:
    """bool [P]: table[r >> shift, g >> shift, b >> shift] for each of `pixels` [P, 3] uint8."""
    out = np.empty(pixels.shape[0], np.bool_)
    for p in range(pixels.shape[0]):
        out[p] = table[pixels[p, 0] >> shift, pixels[p, 1] >> shift, pixels[p, 2] >> shift]
    return out


@numba.njit(cache=True, nogil=True)
def channel_sum(image: np.ndarray) -> np.ndarray:
    """int32 [H, W]: per pixel the sum of an [H, W, C] uint8 image's channels."""
    h, w, channels = image.shape
    out = np.zeros((h, w), np.int32)
    for i in range(h):
        for j in range(w):
            for c in range(channels):
                out[i, j] += image[i, j, c]
    return out


@numba.njit(cache=True, nogil=True)
def chroma_likeness(image: np.ndarray, albedos: np.ndarray, near: float) -> np.ndarray:
    """uint8 [K, H, W]: per albedo (rows of `albedos` [K, 3], normalised to sum 1) 255 where a pixel's
    chromaticity (its colour over r + g + b) is the albedo's, falling linearly to 0 at distance `near`; float32
    throughout, operation for operation as hand_net.likeness, so the same bytes."""
    h, w, _ = image.shape
    k = albedos.shape[0]
    out = np.empty((k, h, w), np.uint8)
    one, full, reach = np.float32(1.0), np.float32(255.0), np.float32(near)
    for i in range(h):
        for j in range(w):
            r, g, b = np.float32(image[i, j, 0]), np.float32(image[i, j, 1]), np.float32(image[i, j, 2])
            total = max(r + g + b, one)
            cr, cg, cb = r / total, g / total, b / total
            for a in range(k):
                dr, dg, db = cr - albedos[a, 0], cg - albedos[a, 1], cb - albedos[a, 2]
                d = np.sqrt(dr * dr + dg * dg + db * db)
                v = min(max(one - d / reach, np.float32(0.0)), one)
                out[a, i, j] = np.uint8(full * v)
    return out
