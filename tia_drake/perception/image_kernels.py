"""Compiled per-pixel loops over whole images: the background's masked median, channel differences and sums,
colour-table lookups and the skin/sleeve likeness (the tracker's evidence and the segmenter's region tests).

Geometry kernels (rasters, the fit's pairing and normal equations, the search's candidate scores) are in
kernels.py.
"""

from __future__ import annotations

import numba
import numpy as np


@numba.njit(cache=True, nogil=True)
def _lower_median(values: np.ndarray, count: int) -> int:
    """The mean (rounded down) of the two middle values of values[:count], which it reorders: a quickselect
    of the lower middle, then the least value above it."""
    k = (count - 1) // 2
    lo, hi = 0, count - 1
    while lo < hi:
        pivot = values[(lo + hi) // 2]
        i, j = lo, hi
        while i <= j:
            while values[i] < pivot:
                i += 1
            while values[j] > pivot:
                j -= 1
            if i <= j:
                values[i], values[j] = values[j], values[i]
                i += 1
                j -= 1
        if k <= j:
            hi = j
        elif k >= i:
            lo = i
        else:
            break
    low = values[k]
    if count % 2:
        return low
    high = values[k + 1]
    for s in range(k + 2, count):
        if values[s] < high:
            high = values[s]
    return (low + high) // 2


@numba.njit(cache=True, nogil=True)
def masked_median(frames: np.ndarray, masks: np.ndarray, need: float, known: np.ndarray,
                  todo: np.ndarray) -> np.ndarray:
    """uint8 [H, W, C]: per pixel and channel the median (the two middle values' mean, rounded down) over the
    frames [N, H, W, C] that the first of `masks` [M, N, H, W] leaving at least `need` of them free leaves
    free; over all frames where none does. Only where `todo` [H, W]: elsewhere the value is `known`'s."""
    n, h, w, channels = frames.shape
    out = known.copy()
    values = np.empty((channels, n), np.int64)
    for i in range(h):
        for j in range(w):
            if not todo[i, j]:
                continue
            chosen = -1
            for m in range(masks.shape[0]):
                free = 0
                for k in range(n):
                    if not masks[m, k, i, j]:
                        free += 1
                if free >= need:
                    chosen = m
                    break
            count = 0
            for k in range(n):  # one pass over the frames gathers every channel
                if chosen < 0 or not masks[chosen, k, i, j]:
                    for c in range(channels):
                        values[c, count] = frames[k, i, j, c]
                    count += 1
            for c in range(channels):
                out[i, j, c] = _lower_median(values[c], count)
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
