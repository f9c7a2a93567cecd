"""The window of the motion filter at a frame rate: the bandwidth mathematics of the local
polynomial fit of :mod:`forcelabel.kinematics` (see its docstring).

The filter is configured by :class:`forcelabel.config.FilterConfig` (its bandwidth
``cutoff_hz`` or a fixed ``window_frames``); this module turns that into a window at each frame
rate (:class:`FilterWindow`: span, sample weights) and holds the fit's weights
(:func:`fit_weights`). It depends on numpy and scipy only, so the configuration can use it
without importing the kinematics (Pinocchio); :mod:`forcelabel.kinematics` re-exports every
name.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from forcelabel.errors import KinematicsError

HALF_GAIN = 0.5
"""The value gain that defines the filter's bandwidth (``cutoff_hz``)."""
DEFAULT_WINDOW_FRAMES_30FPS = 11
"""The default filter's window at 30 fps, frames (it defines :data:`DEFAULT_CUTOFF_HZ`)."""
SNAP_FRAMES = 1e-6
"""A derived span within this many frames of a whole odd number is taken as that number (the
root finder's rounding must not turn the default 30 fps filter's 11 unit weights into 10.99…)."""


@dataclass(frozen=True)
class FilterWindow:
    """A filter's window at one frame rate.

    Attributes
    ----------
    span_frames : the fit's span n, frames (≥ d + 1; whole and odd: N = n samples of weight 1;
        otherwise the two end samples weigh the fraction of their frame interval inside the
        span, :func:`sample_weights`).
    poly_order : degree d.
    fps_hz : frame rate, 1/s.
    """

    span_frames: float
    poly_order: int
    fps_hz: float

    @property
    def frames(self) -> int:
        """N, the number of samples of each fit (odd)."""
        return len(sample_weights(self.span_frames))

    @property
    def window_s(self) -> float:
        """The span in time, s."""
        return self.span_frames / self.fps_hz

    @property
    def weights(self) -> np.ndarray:
        """(N,) sample weights."""
        return sample_weights(self.span_frames)

    def cutoff_hz(self) -> float:
        """The centred fit's half-gain frequency, Hz (below the Nyquist frequency)."""
        return _half_gain_hz(self.span_frames, self.poly_order, self.fps_hz)

    def describe(self) -> dict:
        """JSON-ready: ``window_frames`` (N), ``window_span_frames``, ``window_s`` (s),
        ``poly_order``, ``cutoff_hz`` (Hz), ``fps_hz``."""
        return {
            "window_frames": self.frames,
            "window_span_frames": float(self.span_frames),
            "window_s": float(self.window_s),
            "poly_order": int(self.poly_order),
            "cutoff_hz": float(self.cutoff_hz()),
            "fps_hz": float(self.fps_hz),
        }


def sample_weights(span_frames: float) -> np.ndarray:
    """(N,) least-squares weights of the samples k = −h..h of a fit spanning ``span_frames``.

    Sample k stands for the frame interval [k − ½, k + ½]; its weight is the fraction of that
    interval inside [−n/2, n/2] (n = ``span_frames``): 1 for every sample of a whole odd span,
    and N = 2h + 1 the samples of non-zero weight.
    """
    n = float(span_frames)
    half = int(np.ceil((n + 1) / 2)) - 1
    k = np.abs(np.arange(-half, half + 1))
    return np.clip(n / 2 - (k - 0.5), 0.0, 1.0)


def _centred_value_gain(span_frames: float, order: int, freq_hz: float, fps_hz: float) -> float:
    """Gain of the centred fit's value on a sinusoid of ``freq_hz`` sampled at ``fps_hz``."""
    w = sample_weights(span_frames)
    half = len(w) // 2
    weights = fit_weights(len(w), order, half, 1.0 / fps_hz, w)
    times = (np.arange(len(w)) - half) / fps_hz
    return float(weights[0] @ np.cos(2 * np.pi * freq_hz * times))


@lru_cache(maxsize=256)
def _half_gain_hz(span_frames: float, order: int, fps_hz: float) -> float:
    """The lowest frequency (< Nyquist) at which the centred value gain falls to one half
    (cached: about 200 fits, 0.1 s, and every labelled sequence's ``meta`` reports it)."""
    from scipy.optimize import brentq

    gain = lambda f: _centred_value_gain(span_frames, order, f, fps_hz) - HALF_GAIN  # noqa: E731
    grid = np.linspace(0.0, fps_hz / 2, 201)
    below = np.flatnonzero([gain(f) < 0 for f in grid])
    if below.size == 0:
        return fps_hz / 2
    i = int(below[0])
    return float(brentq(gain, grid[i - 1], grid[i], xtol=1e-13, rtol=1e-15))


@lru_cache(maxsize=256)
def _span_for_cutoff(cutoff_hz: float, order: int, fps_hz: float) -> float:
    """The span (frames) whose centred fit of degree ``order`` halves ``cutoff_hz`` at
    ``fps_hz``: the first root in n ≥ d + 1 (the gain falls from 1 there), snapped to a whole
    odd number within :data:`SNAP_FRAMES`."""
    from scipy.optimize import brentq

    if not cutoff_hz < fps_hz / 2:
        raise KinematicsError(
            f"[filter] cutoff_hz = {cutoff_hz:g} Hz is not below the Nyquist frequency of "
            f"{fps_hz:g} fps ({fps_hz / 2:g} Hz); lower cutoff_hz or set window_frames"
        )
    gain = lambda n: _centred_value_gain(n, order, cutoff_hz, fps_hz) - HALF_GAIN  # noqa: E731
    lo = float(order + 1)
    if gain(lo) <= 0:
        raise KinematicsError(
            f"[filter] cutoff_hz = {cutoff_hz:g} Hz at {fps_hz:g} fps: even the shortest fit "
            f"({order + 1} frames) passes less than half of it; lower cutoff_hz"
        )
    hi = lo + 1.0
    while gain(hi) > 0:
        lo, hi = hi, hi + 1.0
    n = float(brentq(gain, lo, hi, xtol=1e-12, rtol=1e-15))
    whole = round(n)
    if whole % 2 == 1 and abs(n - whole) < SNAP_FRAMES:
        n = float(whole)
    return n


def fit_weights(
    window: int, order: int, shift: int, dt: float, weights: np.ndarray | None = None
) -> np.ndarray:
    """(3, N) weights giving value, first and second derivative at sample ``shift`` of a window.

    Least-squares polynomial of degree d = ``order`` through the N = ``window`` samples at
    spacing ``dt`` (s), sample i weighted by ``weights[i]`` (default 1), evaluated at the
    ``shift``-th sample (``window // 2`` = centred). Row 0 is dimensionless, row 1 in s⁻¹,
    row 2 in s⁻².
    """
    times = (np.arange(window) - shift) * dt
    root = np.ones(window) if weights is None else np.sqrt(np.asarray(weights, dtype=float))
    vander = root[:, None] * np.vander(times, order + 1, increasing=True)
    coeffs = np.linalg.pinv(vander) * root[None, :]  # (d+1, N)
    return coeffs[:3] * np.array([1.0, 1.0, 2.0])[:, None]


DEFAULT_CUTOFF_HZ = _half_gain_hz(float(DEFAULT_WINDOW_FRAMES_30FPS), 2, 30.0)
"""The default bandwidth, Hz (3.5406): the half-gain frequency of d = 2 over 11 frames at
30 fps, the filter of every label before issue #14."""
