"""Linear discrete filters shared by the pipelines: bilinear sections, two ways to start them.

Every linear stage of tcpest is a cascade of low-order transfer-function sections (b, a) in
z^-1, applied with ``scipy.signal.lfilter`` (transposed direct form II). Each section knows its
exact DC gain ``dc`` (from the continuous design), and is run in *deviation form*:

    y = dc * r + lfilter(b, a, u - r)    (zero initial state)

which equals starting the section in the steady state of the constant input r before the first
sample (r = u_0 unless told otherwise), but keeps the round-off of poles close to z = 1
(w T << 1) at the 1e-15 level instead of amplifying it by the DC gain of the denominator.
Higher-order designs are built from first-order sections for the same reason.

Start of the batch pipelines (:meth:`FilterPath.run` with ``mirror=m``): the filter is run
over the mirror image of the m samples after the first, u_m, ..., u_1, before u_0, starting in
the steady state of their median; the output for those m samples is dropped. That is the
state the filter would have had if the signal before the log had been the time-reversed first
m samples (an even extension about t = 0, as ``scipy.signal.filtfilt`` pads), instead of the
first sample held forever, so a log that starts in motion or on a spike no longer starts on a
transient. m = :data:`MIRROR_TIME_CONSTANTS` slowest time constants of the filter
(:func:`mirror_samples`).

:class:`CascadeStepper` runs the very same coefficients one sample at a time (for
:mod:`tcpest.estimate.stream`, causal, started in the steady state of its first sample), with
lfilter's arithmetic.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy import signal

from tcpest.estimate.gyro_bias import BIAS_FIT_WINDOW_S

#: Length of the mirrored start window in slowest time constants of the filter (see
#: docs/estimators.md#gaps-and-start-up for the measurement behind it).
MIRROR_TIME_CONSTANTS = 8.0


def mirror_samples(tau_s: float, fs: float, n: int) -> int:
    """Samples m of the mirrored start window: MIRROR_TIME_CONSTANTS * tau_s, at most n - 1."""
    if n < 2 or not tau_s > 0:
        return 0
    return int(min(n - 1, round(MIRROR_TIME_CONSTANTS * tau_s * fs)))


def mirrors(rule: str) -> bool:
    """Whether the filters start from the mirrored first samples under start rule ``rule``
    (every rule but "first": "fit" differs from "robust" in the observers only)."""
    return rule != "first"


def start_info(rule: str, tau_s: float | None, observers=()) -> dict:
    """How a pipeline started (for run.json): the rule and, for "fit" and "robust", the nominal
    windows in s (the mirrored window of filters with slowest time constant tau_s, if any; the
    observers' carried-median window; with "fit" the gyro-bias fit window; each at most the
    length of a gap-free piece)."""
    if not mirrors(rule):
        return {"rule": rule}
    out = {"rule": rule}
    if tau_s is not None:
        out["filter_window_s"] = MIRROR_TIME_CONSTANTS * tau_s
    if observers:
        out["observer_window_s"] = max(o.start_window_s() for o in observers)
        if rule == "fit":
            out["bias_fit_window_s"] = BIAS_FIT_WINDOW_S
    return out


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

    def time_constant(self, fs: float) -> float:
        """Slowest time constant -1 / (fs ln|z|) of the discrete poles z, in s (0 without poles)."""
        return _time_constant(self.a, fs)


def _time_constant(a, fs: float) -> float:
    if len(a) < 2:
        return 0.0
    r = float(np.max(np.abs(np.roots(a))))
    if r >= 1.0:
        return math.inf
    return 0.0 if r == 0.0 else -1.0 / (fs * math.log(r))


def run_section(sec: Section, u) -> np.ndarray:
    """Apply one section along axis 0, started in the steady state of u[0] (deviation form)."""
    return run_cascade((sec,), u)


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


def run_cascade(sections, u, ref=None) -> np.ndarray:
    """Apply sections in series along axis 0, each started in the steady state of ``ref``.

    ``ref`` (default u[0]; per column for 2-D u) is the constant input assumed before the first
    sample. The deviation of every section's input from its steady state is the zero-state
    output of the previous sections, so the deviation u - ref is formed once and the DC gains
    multiply. Several sections of order <= 2 run in one ``scipy.signal.sosfilt`` call (the same
    transposed direct form II arithmetic as lfilter, a padded first-order section adds exact
    zeros; one pass over the data instead of one per section).
    """
    u = np.asarray(u, float)
    if u.shape[0] == 0 or not sections:
        return u.copy()
    u0 = u[0] if ref is None else np.asarray(ref, float)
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
class FilterPath:
    """A filter path: sections in series, or (complement=True) u minus that cascade."""

    sections: tuple[Section, ...]
    complement: bool = False

    def run(self, u, mirror: int = 0) -> np.ndarray:
        """Filter u (n,) or (n, k) along axis 0.

        mirror = 0: started in the steady state of u[0]; mirror = m > 0: started from the
        mirror image of the first m samples (see the module docstring; m < n).
        """
        u = np.asarray(u, float)
        m = int(min(mirror, u.shape[0] - 1))
        if m > 0:
            ref = np.median(u[1:m + 1], axis=0)
            y = run_cascade(self.sections, np.concatenate([u[m:0:-1], u]), ref)[m:]
        else:
            y = run_cascade(self.sections, u)
        return u - y if self.complement else y

    def time_constant(self, fs: float) -> float:
        """Slowest time constant of the path's poles in s (the complement has the same poles)."""
        return max((sec.time_constant(fs) for sec in self.sections), default=0.0)

    def response(self, f_hz, fs: float) -> np.ndarray:
        h = cascade_response(self.sections, f_hz, fs)
        return 1.0 - h if self.complement else h

    def stepper(self, u0) -> PathStepper:
        return PathStepper(self, u0)


class PathStepper:
    """Sample-by-sample :meth:`FilterPath.run` (steady-state start on the first sample u0)."""

    def __init__(self, path: FilterPath, u0):
        self.complement = path.complement
        self.cascade = CascadeStepper(path.sections, u0)

    def step(self, u):
        y = self.cascade.step(u)
        return u - y if self.complement else y
