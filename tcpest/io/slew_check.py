"""Slewing in the sensor check (docs/sensor-check.md#slewing): a slew seen by the in-plane gyro
axes is named and removed before the per-IMU tests, and a planar log whose accelerometer
inclinations move together with the horizontal radius gets a warning that names slewing.

While the boom slews at Omega (rad/s about the vertical), an IMU at horizontal distance r from
the slewing axis feels the centripetal acceleration -Omega^2 r along x0, in the boom plane
(:mod:`tcpest.slew_rate`, S2): its accelerometer inclination is theta - atan(Omega^2 r / g),
while its gyro about n reads d theta / dt alone. The joint-move and whole-boom tests model the
boom in its plane only, so on a slewing log they see accelerations they cannot explain.

- **Recognised slew** (:func:`recognise_slew`): the slew rate of the log's source (the in-plane
  gyro axes, or a slew channel; :func:`tcpest.slew_rate.slew_rate`) rises above its noise. With
  the gyros, every IMU's (S1) rate Omega_i = omega_xi sin theta_i + omega_zeta cos theta_i must
  follow the IMUs' median and its horizontal in-plane rate omega_xi cos theta_i - omega_zeta sin
  theta_i stay near 0: within ``AGREE`` of the rms slew rate (1-s means). The check then works on
  the log with (S2) removed inside the slewing intervals (radii on the rigid chain of eq. 22,
  :func:`tcpest.slew_rate.remove_centripetal`), as ``--slew auto`` does for the pipelines.
- **Centripetal signature** (:class:`CentripetalSignature`): without a slew-rate source, the
  low-band residual of each IMU with a gyro, y_i = d/dt (theta_a,i - beta_i) - omega_i (beta_i:
  the tilt of the apparent gravity by the rigid chain's own accelerations; a constant, the gyro
  bias, removed per piece), is regressed on its horizontal radius r_i with one coefficient per
  sample common to all IMUs: y_i = -r_i d(Omega^2 / g)/dt. It names slewing when the common
  coefficient of the other IMUs predicts at least ``SIG_FIT`` of each IMU's residual power
  (leave-one-out, so that no single IMU explains itself), the fitted part is ``SIG_SNR`` times
  the residual's noise, and the implied tilt at the outermost IMU is at least ``SIG_TILT_DEG``.
"""
from __future__ import annotations

import itertools
import math
from dataclasses import dataclass, field

import numpy as np

from tcpest.boom import SlewTable
from tcpest.conventions import G
from tcpest.errors import InputError
from tcpest.log import SensorLog
from tcpest.rigid_chain import chain_acceleration, chain_levers
from tcpest.slew_rate import (WINDOW_S, SlewRate, imu_slew_rate, imu_theta, inclinations,
                              moving_mean, regyro, remove_centripetal, slew_rate, slew_statistics,
                              slewing_mask)

#: an IMU's in-plane rates may differ from the common rotation by this times the rms slew rate
AGREE = 0.2
MAX_RATE = 1.0  # rad/s: a slew rate above this is no slew (gyro units?), nothing is removed
SIG_FIT = 0.9  # fraction of the residual power the others' -r_i d(Omega^2/g)/dt must predict
SIG_SNR = 6.5  # and its rms this many times the residual's white noise in the band
SIG_TILT_DEG = 0.4  # and the tilt it implies at the outermost IMU at least this (deg)
SIG_LEAVE_OUT = 2  # the signature may leave out up to this many IMUs (at least 3 left)


@dataclass
class SlewCheck:
    """The slewing part of the sensor check: the log the per-IMU tests get and what was seen."""

    log: SensorLog  # the log as read, or with (S2) removed where the boom slews
    info: dict = field(default_factory=dict)  # JSON-ready, log.meta.attrs["slew_check"]


def _rigid_radii(boom, tcp: bool):
    """radii(theta (k, N)) -> (r (k, N), r_tcp (k,) or None): horizontal distances (m) of the
    IMUs and the TCP from the slewing axis on the rigid chain of eq. (22)."""
    levers = chain_levers(boom.segment_lengths, [boom.imu_fraction(i + 1)
                                                 for i in range(boom.n_segments)], tcp=True)

    def radii(theta):
        x = boom.slew_axis_offset + np.cos(theta) @ levers.T
        return x[:, :-1], (x[:, -1] if tcp else None)
    return radii


def recognise_slew(log: SensorLog, boom) -> SlewCheck:
    """Find the slews of ``log`` from its slew-rate source, check that the in-plane gyro axes
    agree on one rotation about the vertical, and remove (S2) inside the slewing intervals when
    ``boom`` gives the geometry (see the module docstring). Never raises: a slew channel the
    boom file names but the log lacks is recorded (the run refuses it)."""
    boom_ok = boom is not None and boom.n_segments == log.n_segments
    table = boom.slew if boom is not None else SlewTable()
    has_gyros = log.omega_xi is not None and log.omega_zeta is not None
    has_channel = any(c in log.extra for c in ("slew_rate", "slew_angle"))
    if not (has_gyros or has_channel or table.channel):
        return SlewCheck(log, {"source": None})
    theta, theta_tcp = inclinations(log)
    try:
        sr = slew_rate(log, table, theta, theta_tcp)
    except InputError as e:
        return SlewCheck(log, {"source": None, "reason": str(e)})
    if sr is None:
        return SlewCheck(log, {"source": None})
    mask, threshold = slewing_mask(sr.rate, sr.noise, log.fs, log.pieces())
    channel = {"channel": sr.info["channel"]} if "channel" in sr.info else {}
    info = {"source": sr.source, **channel,
            "threshold_rad_s": threshold, "slewing": bool(mask.any()),
            **slew_statistics(log, sr.rate, mask)}
    if not mask.any():
        return SlewCheck(log, info)
    if info["max_abs_rate_rad_s"] > MAX_RATE:
        info.update(slewing=False, compensated=False,
                    reason=f"a slew rate of {info['max_abs_rate_rad_s']:.3g} rad/s is no slew (a "
                           f"pump slews at 0.05-0.2 rad/s; gyro units?); nothing removed")
        return SlewCheck(log, info)
    if not boom_ok:
        info.update(compensated=False, reason="no boom geometry of this segment count")
        if sr.gyros:
            info["agreement"] = agreement(sr, theta, theta_tcp, mask, log)
        return SlewCheck(log, info)
    radii = _rigid_radii(boom, log.has_tcp)
    out, _, it = remove_centripetal(log, sr, mask, theta, theta_tcp, radii)
    if sr.gyros:
        info["agreement"] = agree = agreement(sr, *inclinations(out), mask, log)
        bad = [r for r, a in agree.items() if a["rel"] > AGREE]
        if bad and len(bad) == len(agree):
            info.update(compensated=False, reason="the IMUs' in-plane gyro axes disagree")
            return SlewCheck(log, info)
        if bad:  # the slew rate of the others; the IMUs that disagree as read
            gyros = {_role(g[0]): g for g in sr.gyros}
            sr = _without(sr, bad, theta, theta_tcp)
            out, _, it = remove_centripetal(log, sr, mask, theta, theta_tcp,
                                            _gyro_radii(radii, [gyros[r] for r in bad], sr.rate,
                                                        np.flatnonzero(mask)))
            _restore(out, log, bad)
            info.update(left_out=bad, **slew_statistics(log, sr.rate, mask))
    info.update(compensated=True, iterations=it["iterations"],
                max_correction_deg=it["max_correction_deg"])
    return SlewCheck(out, info)


def _role(prefix: str) -> str:
    return "tcp" if prefix == "tcp" else f"seg{prefix[3:]}"


def _without(sr: SlewRate, roles, theta, theta_tcp) -> SlewRate:
    """The gyro slew rate of ``sr`` without the IMUs ``roles`` (the others' weights renormalised,
    biases kept), evaluated at the inclinations theta / theta_tcp."""
    keep = [g for g in sr.gyros if _role(g[0]) not in roles]
    w = np.array([g[5] for g in keep])
    gyros = [(*g[:5], float(wk)) for g, wk in zip(keep, w / w.sum())]
    out = SlewRate(sr.rate, sr.source, sr.noise, sr.info, gyros)
    out.rate = regyro(out, theta, theta_tcp, slice(None))
    return out


def _gyro_radii(radii, gyros, rate, sel):
    """``radii`` with the inclinations of the segments of ``gyros`` (IMUs whose accelerometer
    may be wired wrongly) taken from their in-plane gyro axes: while the boom slews at Omega,
    (omega_xi, omega_zeta) = Omega (sin theta, cos theta), so theta = atan2(Omega omega_xi,
    Omega omega_zeta), on the samples ``sel``."""
    seg = [(int(p[3:]) - 1, np.arctan2(rate[sel] * (wx[sel] - bx), rate[sel] * (wz[sel] - bz)))
           for p, wx, wz, bx, bz, _ in gyros if p != "tcp"]

    def with_gyros(theta):
        theta = np.array(theta)
        for k, th in seg:
            theta[:, k] = th
        return radii(theta)
    return with_gyros


def _restore(out: SensorLog, log: SensorLog, roles) -> None:
    """The accelerometers of the IMUs ``roles`` in ``out`` (new arrays) back as in ``log``."""
    for role in roles:
        if role == "tcp":
            out.tcp_f_xi[:], out.tcp_f_zeta[:] = log.tcp_f_xi, log.tcp_f_zeta
        else:
            k = int(role[3:]) - 1
            out.f_xi[:, k], out.f_zeta[:, k] = log.f_xi[:, k], log.f_zeta[:, k]


def agreement(sr, theta, theta_tcp, mask, log: SensorLog) -> dict:
    """Per gyro IMU ("seg1".., "tcp"): how far its in-plane rates are from one rotation about the
    vertical while the boom slews: ``rel`` = rms of (Omega_i - median over the IMUs, horizontal
    rate) over rms of that median, of 1-s means inside ``mask``; also both parts alone."""
    m = max(1, int(round(WINDOW_S * log.fs)))
    pieces = log.pieces()
    om, hz, roles = [], [], []
    for p, wx, wz, bx, bz, _ in sr.gyros:
        th = imu_theta(p, theta, theta_tcp)
        x, z = wx - bx, wz - bz
        om.append(moving_mean(imu_slew_rate(x, z, th), m, pieces)[mask])
        hz.append(moving_mean(x * np.cos(th) - z * np.sin(th), m, pieces)[mask])
        roles.append(_role(p))
    om, hz = np.array(om), np.array(hz)
    common = np.median(om, axis=0)
    scale = max(float(np.sqrt(np.mean(common ** 2))), 1e-12)
    out = {}
    for role, o, h in zip(roles, om, hz):
        d, hh = float(np.sqrt(np.mean((o - common) ** 2))), float(np.sqrt(np.mean(h ** 2)))
        out[role] = {"rel": math.hypot(d, hh) / scale, "rate_rel": d / scale,
                     "horizontal_rel": hh / scale}
    return out


class CentripetalSignature:
    """Accumulates the low-band inclination residuals of one log's pieces and regresses them on
    the IMUs' horizontal radii (see the module docstring), for all IMUs with a gyro and for every
    subset without up to ``SIG_LEAVE_OUT`` of them (at least 3 left): one IMU wired wrongly (a
    gyro of another IMU) must not hide the slews from the others.

    ``roles``: the IMUs with a gyro (seg1..segN, then tcp if its gyro is there); the boom's
    segment lengths, IMU fractions and ``slew_axis_offset``."""

    def __init__(self, roles, segment_lengths, fractions, offset: float):
        self.roles, self.n = list(roles), len(segment_lengths)
        self.levers = chain_levers(segment_lengths, fractions, tcp=len(self.roles) > self.n)
        self.offset = offset
        m = len(self.roles)
        small = min(m, max(3, m - SIG_LEAVE_OUT))
        self.subsets = np.array([[k in c for k in range(m)] for size in range(m, small - 1, -1)
                                 for c in itertools.combinations(range(m), size)], dtype=float)
        self.s_fit, self.s_tot, self.s_cv, self.u_span = (np.zeros(len(self.subsets))
                                                           for _ in range(4))
        self.samples, self.seconds, self.r_max = 0, 0.0, 0.0

    def add_piece(self, theta, omega, fs: float, edge: int, sigma) -> None:
        """One piece at rate ``fs``: low-passed accelerometer inclinations and gyros (n, M) of
        the IMUs with a gyro, ``edge`` samples dropped at both ends, ``sigma`` (M,) the white
        noise of each residual in the band (rad/s)."""
        n = theta.shape[0]
        if n - 2 * edge < 2:
            return
        dt = 1.0 / fs
        seg, thd = theta[:, :self.n], omega[:, :self.n]
        ax, ay = chain_acceleration(seg, thd, np.gradient(thd, dt, axis=0), self.levers)
        y = np.gradient(theta - np.arctan2(ax, G + ay), dt, axis=0) - omega
        keep = slice(edge, n - edge)
        y = y[keep] - y[keep].mean(axis=0)
        r = self.offset + np.cos(seg[keep]) @ self.levers.T
        wgt = 1.0 / np.maximum(np.asarray(sigma, float), 1e-12) ** 2
        sub = self.subsets.T  # (M, S)
        a, b = r * y * wgt, r * r * wgt
        num, den = a @ sub, np.maximum(b @ sub, 1e-300)  # (n, S)
        self.s_fit = self.s_fit + (num * num / den).sum(axis=0)
        self.s_tot = self.s_tot + ((y * y * wgt) @ sub).sum(axis=0)
        # each IMU predicted by the common coefficient of the others in the subset
        others = den[:, :, None] - b[:, None, :]  # (n, S, M)
        v = np.where(others > 1e-9 * den[:, :, None],
                     (num[:, :, None] - a[:, None, :]) / np.maximum(others, 1e-300), 0.0)
        res = (y[:, None, :] - r[:, None, :] * v) ** 2 * wgt
        self.s_cv = self.s_cv + (res * self.subsets[None]).sum(axis=(0, 2))
        u = np.cumsum(-num / den, axis=0) * dt  # Omega^2 / g up to a constant, 1/m
        self.u_span = np.maximum(self.u_span, u.max(axis=0) - u.min(axis=0))
        self.samples += y.shape[0]
        self.seconds += y.shape[0] * dt
        self.r_max = max(self.r_max, float(np.abs(r).max()))

    def evaluate(self) -> dict:
        """``fit`` (fraction of the residual power that -r_i u'(t), u' fitted to the other IMUs,
        predicts), ``snr`` (the rms of the fit to all of them over the residual's noise), ``rate_rad_s`` (the slew rate it implies), ``tilt_deg``
        (the tilt it implies at the outermost IMU) of all IMUs, or of the largest subset that
        passes all three thresholds (``left_out`` names the IMUs it leaves out); ``slewing``
        whether one does; ``score``: the largest over the subsets of the smallest of fit /
        SIG_FIT, snr / SIG_SNR and tilt / SIG_TILT_DEG (slewing from 1); ``fit_all``,
        ``snr_all``, ``tilt_all_deg`` of all IMUs; {} without data."""
        if not self.samples or not self.s_tot[0] > 0:
            return {}
        fit = 1.0 - self.s_cv / np.maximum(self.s_tot, 1e-300)
        snr = np.sqrt(self.s_fit / self.samples)
        tilt = np.degrees(np.arctan(self.u_span * self.r_max))
        score = np.minimum(np.minimum(fit / SIG_FIT, snr / SIG_SNR), tilt / SIG_TILT_DEG)
        passed = np.flatnonzero(score >= 1.0)
        k = int(passed[0]) if passed.size else 0  # subsets come largest first
        return {"fit": float(fit[k]), "snr": float(snr[k]), "tilt_deg": float(tilt[k]),
                "rate_rad_s": math.sqrt(G * float(self.u_span[k])), "seconds": self.seconds,
                "imus": self.roles, "slewing": bool(passed.size),
                "left_out": [r for r, used in zip(self.roles, self.subsets[k]) if not used],
                "score": float(score.max()), "fit_all": float(fit[0]), "snr_all": float(snr[0]),
                "tilt_all_deg": float(tilt[0])}


def slew_findings(info: dict, src: str, ros2: bool) -> list[tuple[str, str]]:
    """(level, message) of the slewing part of the check: the named slew ("note"), IMUs whose
    in-plane gyro axes disagree with it ("warning"), the centripetal signature of a planar log
    ("warning")."""
    out = []
    if info.get("slewing"):
        out.append(("note", _slew_note(info, src)))
        bad = [r for r, a in info.get("agreement", {}).items() if a["rel"] > AGREE]
        if bad:
            worst = max(info["agreement"][r]["rel"] for r in bad)
            cols = [f"{'tcp' if r == 'tcp' else 'imu' + r[3:]}_omega_xi / _omega_zeta" for r in bad]
            fix = (f"the xi, zeta, omega_xi and omega_zeta axes of [[imu]] {', '.join(bad)} in the "
                   "boom file" if ros2 else f"the f_xi / f_zeta and {', '.join(cols)} columns")
            out.append(("warning", f"{src}: while the boom slews, the in-plane gyro axes of "
                                   f"{', '.join(bad)}, read at their accelerometer inclination, "
                                   "disagree with the rotation about the vertical that the other "
                                   f"IMUs see (by up to {worst:.0%} of the slew rate, {AGREE:.0%} "
                                   "allowed): the accelerometer or the in-plane gyro axes of "
                                   f"{'that IMU' if len(bad) == 1 else 'those IMUs'} are wired "
                                   f"differently from the others'; check {fix} "
                                   "(docs/sensor-check.md#slewing)"))
    sig = info.get("signature") or {}
    if info.get("source") is None and sig.get("slewing"):
        but = f" but {', '.join(sig['left_out'])}" if sig["left_out"] else ""
        out.append(("warning", f"{src}: the accelerometer inclinations of all IMUs{but} move "
                               "together with their horizontal distance from the slewing axis "
                               "(one common "
                               f"-atan(Omega^2 r / g) explains {sig['fit']:.0%} of their "
                               f"difference from the gyros below 0.1 Hz, {sig['snr']:.0f}x its "
                               f"noise): the boom probably slews (about {sig['rate_rad_s']:.2g} "
                               "rad/s), and its centripetal acceleration tilts the accelerometer "
                               f"inclinations (by up to {sig['tilt_deg']:.1f} deg); the joint "
                               "moves were not judged; tcpest compensates it when the log has the "
                               "slew rate: record 3-axis gyros and map their omega_xi / "
                               "omega_zeta axes in the boom file, a turret IMU, a JointState of "
                               "the slew joint, or a slew_rate / slew_angle column "
                               "(docs/slewing.md)"))
    return out


def _slew_note(info: dict, src: str) -> str:
    """The named slew: how fast, how long, from what, and what the check did with it."""
    n = len(info["intervals"])
    span = ("of the log" if info.get("analysed_s", 0) >= info.get("log_s", 0)
            else f"of the {info['analysed_s']:.0f} s analysed")
    what = (f"{src}: the boom slews: {info['max_abs_rate_rad_s']:.2g} rad/s at most, "
            f"{info['slewing_s']:.0f} s {span} ({n} slew{'s' if n != 1 else ''}, from "
            + (f"the {info['channel']} channel" if "channel" in info else "the in-plane gyro axes")
            + ")")
    agree = {r: a for r, a in info.get("agreement", {}).items() if a["rel"] <= AGREE}
    if agree:
        what += (f"; the in-plane gyro axes of {'all ' if not info.get('left_out') else ''}"
                 f"{len(agree)} IMUs agree on one rotation about the vertical (within "
                 f"{max(a['rel'] for a in agree.values()):.0%} of the slew rate)")
    what += ("; the accelerometers see the centripetal acceleration, which tcpest compensates "
             "(--slew)")
    if info.get("compensated"):
        left = info.get("left_out")
        what += ("; the sensor check judged the IMUs with it removed"
                 + (f" (not from {', '.join(left)}, whose axes disagree)" if left else ""))
    return what
