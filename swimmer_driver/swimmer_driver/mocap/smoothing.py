"""Causal smoothing over the last frames of a stream: moving average and least-squares rate.

The window counts frames, not samples: a dropped or untracked frame leaves a hole rather
than stretching the window back in time. Missing values are NaN. Angles must be pushed
unwrapped (continuous), so that their average is meaningful across +-pi.
"""

from __future__ import annotations

import numpy as np

MIN_RATE_FRAMES = 3
"""Rates span at least three frames, so that one dropped frame leaves two samples for a rate
(with a 1-frame window the rate is then the slope over the last three frames)."""
MIN_RATE_SAMPLES = 2

_EMPTY = np.iinfo(np.int64).min  # the frame number of a slot that holds nothing


class FrameWindow:
    """The last frames of C channels in a ring indexed by frame number.

    `mean()` averages each channel over the last `window` frames (the paper's 25-sample
    moving average at 100 Hz has window 25; window 1 passes values through). `rate()` is the
    least-squares slope over the last max(window, 3) frames, in channel units per second:
    the derivative at the same (centre) time the moving average describes.
    """

    def __init__(self, channels: int, window: int) -> None:
        if window < 1 or channels < 1:
            raise ValueError(f'need window >= 1 and channels >= 1, got {window}, {channels}')
        self.window = window
        self.span = max(window, MIN_RATE_FRAMES)
        self._values = np.full((self.span, channels), np.nan)
        self._times = np.zeros(self.span)
        self._frames = np.full(self.span, _EMPTY, dtype=np.int64)
        self._latest = 0

    def clear(self) -> None:
        """Forget every sample (the stream restarted)."""
        self._frames.fill(_EMPTY)

    def push(self, frame_number: int, time: float, values: np.ndarray) -> None:
        """Add frame `frame_number` (increasing from push to push) sampled at `time` [s]."""
        slot = frame_number % self.span
        self._values[slot] = values
        self._times[slot] = time
        self._frames[slot] = frame_number
        self._latest = frame_number

    def _mask(self, frames: int) -> np.ndarray:
        """(span, C) True where a channel has a value within the last `frames` frames."""
        recent = self._frames > self._latest - frames
        return recent[:, None] & np.isfinite(self._values)

    def mean(self) -> np.ndarray:
        """Per channel, the average over the last `window` frames (NaN where none)."""
        mask = self._mask(self.window)
        count = mask.sum(axis=0)
        total = np.where(mask, self._values, 0.0).sum(axis=0)
        with np.errstate(invalid='ignore', divide='ignore'):
            return np.where(count > 0, total / count, np.nan)

    def rate(self) -> np.ndarray:
        """Per channel, the least-squares slope over the last max(window, 3) frames [1/s]
        (NaN with fewer than two samples)."""
        mask = self._mask(self.span)
        count = mask.sum(axis=0)
        times = np.where(mask, (self._times - self._times[self._latest % self.span])[:, None], 0.0)
        with np.errstate(invalid='ignore', divide='ignore'):
            centred = np.where(mask, times - times.sum(axis=0) / count, 0.0)
            spread = (centred * centred).sum(axis=0)
            slope = (centred * np.where(mask, self._values, 0.0)).sum(axis=0) / spread
        return np.where((count >= MIN_RATE_SAMPLES) & (spread > 0.0), slope, np.nan)
