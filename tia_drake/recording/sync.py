"""When the second video started on the first's clock, from the motion both cameras saw.

Two phones started by hand start a second or so apart. Every view sees the person's arm and tool move at the
same instants, so each video's motion energy (the mean absolute change between consecutive frames, at a
sixteenth of the pixels) rises and falls together; the start offset is the shift of the second view's energy
that correlates best with the first's, found on a grid a quarter of a frame fine and refined by a parabola
through the peak. Tripod cameras keep the board still, so it adds no motion; the shift works for hand-held
ones too, whose sway both views do not share, as long as the task's motion dominates.
"""

from __future__ import annotations

import cv2
import numpy as np

from tia_drake.perception.task_frame import PerceptionError, read_video

MIN_OVERLAP = 0.5  # of the shorter video: a shift that leaves less is not considered


def motion_energy(video) -> np.ndarray:
    """[n] per frame the mean absolute grey-level change from the frame before (frame 0: that of frame 1)."""
    energy, last = [], None
    for frame in read_video(video):
        grey = cv2.cvtColor(frame, cv2.COLOR_RGB2GRAY)
        small = cv2.resize(grey, (grey.shape[1] // 4, grey.shape[0] // 4), interpolation=cv2.INTER_AREA)
        small = small.astype(np.float32)
        energy.append(0.0 if last is None else float(np.mean(np.abs(small - last))))
        last = small
    if len(energy) < 3:
        raise PerceptionError(f"{video}: {len(energy)} frames; automatic sync needs a few seconds of motion")
    energy[0] = energy[1]
    return np.array(energy)


def _resampled(energy: np.ndarray, rate: float, times: np.ndarray) -> np.ndarray:
    """The energy at `times` (its own clock), linear between frames; a change between frames j-1 and j counts
    at (j - 0.5) / rate; nan outside the video."""
    at = (np.arange(len(energy)) - 0.5) / rate
    out = np.interp(times, at, energy)
    out[(times < at[1]) | (times > at[-1])] = np.nan
    return out


def start_offset(energy0: np.ndarray, rate0: float, energy1: np.ndarray, rate1: float,
                 max_offset_s: float = 5.0) -> tuple[float, float]:
    """(view1's start on view0's clock in seconds, the correlation there) from the two motion energies."""
    dt = 0.25 / max(rate0, rate1)
    grid = np.arange(0.0, len(energy0) / rate0, dt)
    reference = _resampled(energy0, rate0, grid)
    shortest = min(len(energy0) / rate0, len(energy1) / rate1)
    shifts = np.arange(-max_offset_s, max_offset_s + dt / 2, dt)
    scores = np.full(len(shifts), -np.inf)
    for k, shift in enumerate(shifts):  # view1's frame at its own time s shows view0's time s + shift
        other = _resampled(energy1, rate1, grid - shift)
        both = ~np.isnan(reference) & ~np.isnan(other)
        if both.sum() * dt < MIN_OVERLAP * shortest:
            continue
        a, b = reference[both] - reference[both].mean(), other[both] - other[both].mean()
        scale = np.sqrt((a * a).sum() * (b * b).sum())
        scores[k] = (a * b).sum() / scale if scale > 0 else -np.inf
    best = int(np.argmax(scores))
    if not np.isfinite(scores[best]):
        raise PerceptionError(f"no shift within {max_offset_s} s overlaps the videos by half; give --sync SECONDS")
    shift = shifts[best]
    if 0 < best < len(shifts) - 1 and np.isfinite(scores[best - 1]) and np.isfinite(scores[best + 1]):
        y0, y1, y2 = scores[best - 1:best + 2]
        curve = y0 - 2 * y1 + y2
        if curve < 0:
            shift += dt * 0.5 * (y0 - y2) / curve
    return float(shift), float(scores[best])
