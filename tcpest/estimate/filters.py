"""Linear discrete filters shared by the pipelines: bilinear sections started in steady state.

Every linear stage of tcpest is a cascade of low-order transfer-function sections (b, a) in
z^-1, applied with ``scipy.signal.lfilter`` (transposed direct form II). Each section knows its
exact DC gain ``dc`` (from the continuous design), and is run in *deviation form*:

    y = dc * u_0 + lfilter(b, a, u - u_0)    (zero initial state)

which equals starting the section in the steady state of its first input sample u_0 (no
start-up transient), but keeps the round-off of poles close to z = 1 (w T << 1) at the 1e-15
level instead of amplifying it by the DC gain of the denominator. Higher-order designs are
built from first-order sections for the same reason. :class:`CascadeStepper` runs the very same
coefficients one sample at a time (for :mod:`tcpest.estimate.stream`), with lfilter's
arithmetic.
"""
from __future__ import annotations

import warnings
from dataclasses import dataclass

import numpy as np
from scipy import signal


#: Predicted start-up transient (m of TCP height) above which the complementary filters warn.
START_TRANSIENT_TOL = 1.0


def warn_start_transient(x, fs: float, gain: float, what: str, source: str,
                         window_s: float = 10.0) -> None:
    """Warn when starting in the steady state of the first sample predicts a large transient.

    Every filter starts in the steady state of its first input sample (no start-up transient
    for a log that starts at rest). A log that starts in motion or on a spike has a first sample
    away from the signal's level; the filters then follow the step delta = x_0 - mean(x over
    the next ``window_s`` seconds) with their slowest time constants (tens of seconds, longer
    than a usual warm-up). ``gain`` (the path's largest step response) turns delta into metres
    of TCP height; above START_TRANSIENT_TOL this warns (the mean of a pumping log's first
    10 s is not exactly its level, so the tolerance is generous: it catches gross starts).
    """
    x = np.asarray(x, float)
    m = int(min(x.shape[0] - 1, round(window_s * fs)))
    if m < 10:
        return
    delta = float(x[0] - np.mean(x[1:m + 1]))
    peak = abs(delta) * gain
    if peak > START_TRANSIENT_TOL:
        warnings.warn(f"{source}: the first sample of {what} is {delta:+.3g} from its mean over the "
                      f"next {m / fs:.3g} s; the filters start in its steady state, which predicts "
                      f"a start-up transient of up to {peak:.2g} m in the TCP height (the log does "
                      "not start at rest): drop the first seconds or raise --warmup", stacklevel=3)


def step_peak(path, fs: float, horizon_s: float) -> float:
    """Largest |zero-state step response| of a filter path over horizon_s seconds."""
    u = np.ones(max(2, int(round(horizon_s * fs))))
    u[0] = 0.0
    return float(np.max(np.abs(path.run(u))))


def bilinear_tf(num_s, den_s, fs: float) -> tuple[np.ndarray, np.ndarray]:
    """Bilinear (Tustin) discretisation of num_s(s)/den_s(s) at fs Hz; a[0] = 1, len(b) = len(a)."""
    b, a = signal.bilinear(np.atleast_1d(num_s).astype(float),
                           np.atleast_1d(den_s).astype(float), fs=fs)
    b, a = np.atleast_1d(b) / a[0], np.atleast_1d(a) / a[0]
    if len(b) < len(a):
        b = np.concatenate([np.zeros(len(a) - len(b)), b])
    return b, a


@dataclass(frozen=True)
class Section:
    """One discrete section b(z)/a(z) with its exact DC gain (used for the steady-state start)."""

    b: np.ndarray
    a: np.ndarray
    dc: float

    @classmethod
    def bilinear(cls, num_s, den_s, fs: float) -> Section:
        """Bilinear discretisation of num_s/den_s; dc = num_s(0)/den_s(0) (0 if den_s(0) = 0)."""
        b, a = bilinear_tf(num_s, den_s, fs)
        n0, d0 = float(np.atleast_1d(num_s)[-1]), float(np.atleast_1d(den_s)[-1])
        if d0 == 0.0:
            raise ValueError("section with a pole at s = 0 has no steady state")
        return cls(b, a, n0 / d0)

    def response(self, f_hz, fs: float) -> np.ndarray:
        """Complex frequency response at f_hz (Hz)."""
        _, h = signal.freqz(self.b, self.a, worN=np.atleast_1d(np.asarray(f_hz, float)), fs=fs)
        return h


def run_section(sec: Section, u) -> np.ndarray:
    """Apply one section along axis 0, started in the steady state of u[0] (deviation form)."""
    u = np.asarray(u, float)
    if u.shape[0] == 0:
        return u.copy()
    u0 = u[0]
    return sec.dc * u0 + signal.lfilter(sec.b, sec.a, u - u0, axis=0)


def cascade_sos(sections) -> np.ndarray | None:
    """The sections as one ``sosfilt`` matrix (first-order ones padded), or None if any is > 2nd order."""
    rows = []
    for sec in sections:
        k = len(sec.a) - 1
        if k > 2 or len(sec.b) != k + 1:
            return None
        row = np.zeros(6)
        row[:k + 1], row[3:4 + k] = sec.b, sec.a
        rows.append(row)
    return np.array(rows)


def run_cascade(sections, u) -> np.ndarray:
    """Apply sections in series along axis 0, each started in steady state.

    Equivalent to :func:`run_section` one after the other: the deviation of every section's
    input from its first sample is the zero-state output of the previous sections, so the
    deviation is formed once and the DC gains multiply. Several sections of order <= 2 run in
    one ``scipy.signal.sosfilt`` call (the same transposed direct form II arithmetic as lfilter,
    a padded first-order section adds exact zeros; one pass over the data instead of one per
    section, which costs hardly more than a single section).
    """
    u = np.asarray(u, float)
    if u.shape[0] == 0 or not sections:
        return u.copy()
    u0 = u[0]
    y = u - u0
    sos = cascade_sos(sections) if len(sections) > 1 else None
    if sos is not None:
        y = signal.sosfilt(sos, y, axis=0)
    else:
        for sec in sections:
            y = signal.lfilter(sec.b, sec.a, y, axis=0)
    dc = float(np.prod([sec.dc for sec in sections]))
    if dc != 0.0:
        y += dc * u0
    return y


def cascade_response(sections, f_hz, fs: float) -> np.ndarray:
    """Complex frequency response of sections in series."""
    h = np.ones(np.atleast_1d(f_hz).shape, dtype=complex)
    for sec in sections:
        h = h * sec.response(f_hz, fs)
    return h


class CascadeStepper:
    """Sample-by-sample :func:`run_cascade` (same coefficients, lfilter's arithmetic).

    Initialised with the first input sample u0 (scalar or array, one filter per element).
    """

    def __init__(self, sections, u0):
        self.sections = list(sections)
        self.u0 = np.asarray(u0, float)
        self.z = [[np.zeros_like(self.u0) for _ in range(len(sec.a) - 1)] for sec in self.sections]
        self.dc = float(np.prod([sec.dc for sec in self.sections]))

    def step(self, u):
        x = np.asarray(u, float) - self.u0
        for sec, z in zip(self.sections, self.z):
            b, a = sec.b, sec.a
            n = len(a) - 1
            y = b[0] * x + z[0] if n else b[0] * x
            for i in range(n):
                nxt = z[i + 1] if i + 1 < n else 0.0
                z[i] = nxt + x * b[i + 1] - y * a[i + 1]
            x = y
        return x + self.dc * self.u0 if self.dc != 0.0 else x


def miso_lfilter(nums, a, inputs, zi0) -> np.ndarray:
    """sum_j nums[j](z)/a(z) u_j along axis 0 for inputs u_j (n,), initial lfilter states zi0[j]."""
    y = 0.0
    for b, u, zi in zip(nums, inputs, zi0):
        y = y + signal.lfilter(b, a, np.asarray(u, float), axis=0, zi=zi)[0]
    return y


class MisoStepper:
    """Sample-by-sample transposed direct form II of sum_j nums[j]/a u_j, summed state ``zi``."""

    def __init__(self, nums, a, zi):
        self.nums = [np.asarray(b, float) for b in nums]
        self.a = np.asarray(a, float)
        self.z = [float(v) for v in np.asarray(zi, float)]

    def step(self, *inputs):
        n = len(self.a) - 1
        y = self.z[0] + sum(b[0] * u for b, u in zip(self.nums, inputs))
        for i in range(n):
            nxt = self.z[i + 1] if i + 1 < n else 0.0
            self.z[i] = nxt + sum(b[i + 1] * u for b, u in zip(self.nums, inputs)) - self.a[i + 1] * y
        return y


@dataclass(frozen=True)
class Path:
    """A filter path: sections in series, or (complement=True) u minus that cascade."""

    sections: tuple[Section, ...]
    complement: bool = False

    def run(self, u) -> np.ndarray:
        u = np.asarray(u, float)
        y = run_cascade(self.sections, u)
        return u - y if self.complement else y

    def response(self, f_hz, fs: float) -> np.ndarray:
        h = cascade_response(self.sections, f_hz, fs)
        return 1.0 - h if self.complement else h

    def stepper(self, u0) -> PathStepper:
        return PathStepper(self, u0)


class PathStepper:
    """Sample-by-sample :meth:`Path.run`."""

    def __init__(self, path: Path, u0):
        self.complement = path.complement
        self.cascade = CascadeStepper(path.sections, u0)

    def step(self, u):
        y = self.cascade.step(u)
        return u - y if self.complement else y
