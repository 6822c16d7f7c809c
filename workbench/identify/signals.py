"""Velocity and acceleration from a measured position: zero-phase filtered differentiation.

The identification literature's recipe (IDIM, Gautier; the EMPS benchmark's reference method):
the position is low-pass filtered forward and backward (``scipy.signal.filtfilt`` of a
Butterworth filter, no phase lag, squared magnitude), then differentiated by central
differences (``numpy.gradient``). Samples within the
filter's start-up transient at both ends (``border``) are not used.

Cutoff from the data (:func:`choose_cutoff`): the motion's bandwidth f_b is the frequency below
which 99.9 % of the power of the velocity (first difference of the position, periodogram of the whole record)
lies; the cutoff is 10·f_b (the "5 to 10 times the bandwidth of the position loop" rule of the
IDIM literature, at its upper end so that the acceleration keeps its content), clipped to
[2/duration, 0.2·f_s]. Quantisation noise of the encoder grows like f² in the acceleration; the
clip keeps the cutoff well below the Nyquist frequency.

Examples
--------
>>> import numpy as np
>>> from workbench.identify.signals import differentiate
>>> t = np.arange(2000) * 1e-3
>>> d = differentiate(t, np.sin(2 * np.pi * t), cutoff_hz=20.0)
>>> bool(abs(d.velocity[1000] - 2 * np.pi * np.cos(2 * np.pi * t[1000])) < 1e-3)
True
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from workbench.errors import DataError

__all__ = ["Derivatives", "choose_cutoff", "differentiate", "motion_bandwidth", "lowpass",
           "quantisation_step", "velocity_noise", "FILTER_ORDER"]

#: order of the Butterworth low-pass (applied twice by filtfilt: 2·order in magnitude)
FILTER_ORDER = 4


@dataclass(frozen=True)
class Derivatives:
    """Filtered position, velocity and acceleration on the record's time grid.

    Attributes
    ----------
    position, velocity, acceleration : (N,) ndarray
        [m, m/s, m/s²] (or rad).
    cutoff_hz : float
        Cutoff of the zero-phase Butterworth filter [Hz].
    cutoff_source : str
        ``"given"`` or the rule that chose it.
    border : int
        Samples at each end inside the filter's transient (not used by the fit).
    bandwidth_hz : float
        The motion's bandwidth f_b of :func:`motion_bandwidth` [Hz].
    """

    position: np.ndarray
    velocity: np.ndarray
    acceleration: np.ndarray
    cutoff_hz: float
    cutoff_source: str
    border: int
    bandwidth_hz: float


def motion_bandwidth(position: np.ndarray, fs: float, fraction: float = 0.999) -> float:
    """Frequency below which ``fraction`` of the velocity power lies (Hann-windowed periodogram
    of the first difference of the position over the whole record) [Hz]."""
    import scipy.signal

    v = np.diff(np.asarray(position, dtype=float)) * fs
    # one periodogram of the whole record (resolution 1/duration: slow motions are resolved)
    f, P = scipy.signal.periodogram(v - np.mean(v), fs=fs, window="hann")
    total = float(np.sum(P))
    if not total > 0:
        raise DataError("position: constant (no motion in the record); nothing to identify")
    c = np.cumsum(P) / total
    return float(f[min(int(np.searchsorted(c, fraction)), len(f) - 1)])


def choose_cutoff(position: np.ndarray, fs: float, duration: float) -> tuple[float, float, str]:
    """``(cutoff, bandwidth, rule)``: cutoff = 10·f_b (f_b: 99.9 % of the velocity power) clipped to [2/duration, 0.2·f_s] (module
    docstring) [Hz]."""
    fb = motion_bandwidth(position, fs)
    fc = min(max(10.0 * fb, 2.0 / duration), 0.2 * fs)
    return fc, fb, "10 x motion bandwidth (99.9 % of the velocity power), clipped to [2/T, 0.2 fs]"


def lowpass(x: np.ndarray, fs: float, cutoff_hz: float) -> np.ndarray:
    """Zero-phase Butterworth low-pass of order :data:`FILTER_ORDER` (``sosfiltfilt``)."""
    import scipy.signal

    x = np.asarray(x, dtype=float)
    # second-order sections (the transfer-function form is ill-conditioned for fc << fs) and an
    # odd extension of ~10 filter time constants at both ends
    sos = scipy.signal.butter(FILTER_ORDER, cutoff_hz / (0.5 * fs), output="sos")
    pad = int(min(x.size - 1, max(27, math.ceil(10.0 * fs / (2.0 * math.pi * cutoff_hz)))))
    return scipy.signal.sosfiltfilt(sos, x, padlen=pad)


def differentiate(t: np.ndarray, position: np.ndarray, cutoff_hz: float | None = None) -> Derivatives:
    """Zero-phase filtered position and its central-difference derivatives (module docstring).

    Parameters
    ----------
    t
        Uniform time grid [s].
    position
        Measured position [m or rad].
    cutoff_hz
        Filter cutoff [Hz]; ``None`` chooses it from the data (:func:`choose_cutoff`).

    Returns
    -------
    Derivatives
    """
    t = np.asarray(t, dtype=float)
    fs = float(1.0 / np.median(np.diff(t)))
    duration = float(t[-1] - t[0])
    fb = motion_bandwidth(position, fs)
    if cutoff_hz is None:
        fc, fb, source = choose_cutoff(position, fs, duration)
    else:
        fc, source = float(cutoff_hz), "given"
        if not (math.isfinite(fc) and 0 < fc < 0.5 * fs):
            raise DataError(f"--cutoff: expected 0 < cutoff < f_s/2 = {0.5 * fs:g} Hz, got {cutoff_hz!r}")
    qf = lowpass(position, fs, fc)
    dt = 1.0 / fs
    v = np.gradient(qf, dt)
    a = np.gradient(v, dt)
    # filter start-up: ~ 3 time constants of the filter's slowest pole, 1/(2π fc) each, both passes
    border = int(min(len(t) // 10, max(2, math.ceil(3.0 * fs / (2.0 * math.pi * fc)) + 2)))
    return Derivatives(position=qf, velocity=v, acceleration=a, cutoff_hz=fc, cutoff_source=source,
                       border=border, bandwidth_hz=fb)


def velocity_noise(position: np.ndarray, fs: float, cutoff_hz: float) -> tuple[float, float, str]:
    """``(sigma_v, sigma_q, source)``: the standard deviation of the velocity error that position
    noise of standard deviation σ_q causes after :func:`differentiate` [m/s].

    σ_q is q/√12 for a position on an encoder grid of step q (:func:`quantisation_step`), else
    the RMS of the position minus its filtered version (the content above the cutoff). The
    differentiator (filtfilt, then central difference) is linear, so
    σ_v = σ_q·‖g‖₂ with g its impulse response (white noise assumed).
    """
    q = quantisation_step(position)
    if q > 0:
        sq, source = q / math.sqrt(12.0), f"encoder step {q:.3g}/sqrt(12)"
    else:
        x = np.asarray(position, dtype=float)
        sq, source = float(np.sqrt(np.mean((x - lowpass(x, fs, cutoff_hz)) ** 2))), "RMS above the cutoff"
    m = int(min(len(position), 2 * (int(40.0 * fs / cutoff_hz) // 2) + 1))
    imp = np.zeros(max(m, 31))
    imp[imp.size // 2] = 1.0
    g = np.gradient(lowpass(imp, fs, cutoff_hz), 1.0 / fs)
    return sq * float(np.linalg.norm(g)), sq, source


def quantisation_step(position: np.ndarray) -> float:
    """The encoder step of a quantised position: the smallest positive difference between
    distinct position values when they lie on a regular grid (all differences within 1 % of a
    multiple of it), else 0 [m or rad]."""
    u = np.unique(np.asarray(position, dtype=float))
    if u.size < 3:
        return 0.0
    d = np.diff(u)
    q = float(np.min(d[d > 0]))
    ratio = d / q
    if np.max(np.abs(ratio - np.round(ratio))) > 0.01:
        return 0.0
    return q
