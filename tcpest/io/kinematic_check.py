"""Whole-boom kinematic test of the sensor check: every accelerometer's vibration predicted from
all gyros on the rigid chain (docs/sensor-check.md#the-whole-boom-kinematics-test).

Linearised about the pose of each block of about ``BLOCK_S`` (the block means of the
accelerometer inclinations), an accelerometer m at inclination theta_m on the chain measures in
the vibration band (:func:`tcpest.rigid_chain.specific_force_sensitivity`)

    delta f_m = d_own_m  integral(omega_own) + sum_j d_acc_mj  d omega_j / dt

(its own rotation in gravity, plus the acceleration of its mounting point by every segment
before it and its own), with the gyros as wired and gain 1. A wiring is scored by the sum over
the accelerometer channels of ln(residual power): the likelihood of the data with one unknown
noise level per channel. Alternatives are single changes of the wiring: a gyro's sign, two gyros
swapped, an accelerometer's axes mapped by one of the seven other axis-sign/permutation maps of
the plane. Their *fit margin* D = score(alternative) - score(wiring) (> 0: the wiring fits
better). A greedy search applies the best alternative while it gains more than ``D_FIND`` (a
finding); then the gains of the wiring are fitted freely (per-channel weights) to report them.

Everything works on sums over the blocks (Gram matrices of the band-passed gyro integrals and
derivatives and of the accelerometer channels), so each alternative costs a few small matrix
products, whatever the length of the log.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from tcpest.io.spectra import band_pass
from tcpest.rigid_chain import chain_levers, specific_force_sensitivity

BLOCK_S = 20.0  # s, the pose is taken as constant over blocks of about this length
EDGE_S = 10.0  # s dropped at both ends of a piece (the band pass's transients)
MIN_S = 40.0  # s of band-passed data needed
D_FIND = 3.0  # an alternative that fits this much better is a finding (and is applied)
D_OK = 1.5  # every alternative of an IMU's sign must fit this much worse to confirm it
FIT_MIN = 0.5  # fraction of an IMU's accelerometer power the wiring must explain to decide
FLOOR = 1e-4  # residual power never below this fraction of the channel's power (the model's limit)
TINY = 1e-30  # and never 0 (a dead channel: every wiring explains it alike)

#: the seven other axis maps of an accelerometer: (f_xi, f_zeta) as recorded -> as wired
AXIS_MAPS = {
    "xi flipped": ((-1, 0), (0, 1)),
    "zeta flipped": ((1, 0), (0, -1)),
    "xi/zeta swapped": ((0, 1), (1, 0)),
    "xi/zeta swapped and both flipped": ((0, -1), (-1, 0)),
    "upside down (xi and zeta flipped)": ((-1, 0), (0, -1)),
    "turned by +90 deg": ((0, -1), (1, 0)),
    "turned by -90 deg": ((0, 1), (-1, 0)),
}
#: the maps that reverse the sense of rotation (gyro and accelerometer disagree in sign)
REFLECTIONS = ("xi flipped", "zeta flipped", "xi/zeta swapped", "xi/zeta swapped and both flipped")


@dataclass(frozen=True)
class Change:
    """One alternative wiring step: ``kind`` "gyro sign" (gyro ``a``), "gyro swap" (gyros a, b)
    or an AXIS_MAPS name (accelerometer ``a``); indices into the test's gyro / accelerometer lists."""

    kind: str
    a: int
    b: int = -1


class KinematicTest:
    """Accumulates the pieces of one log and evaluates the wirings (see the module docstring).

    ``accel_roles``: roles of the M accelerometers (seg1..segN, then tcp); ``gyro_roles``: roles
    of the P gyros (seg1..segN, then tcp if it has one); lengths and IMU fractions of the boom."""

    def __init__(self, accel_roles, gyro_roles, segment_lengths, fractions, band):
        n = len(segment_lengths)
        self.accel_roles, self.gyro_roles = list(accel_roles), list(gyro_roles)
        self.n, self.band = n, band
        self.levers = chain_levers(segment_lengths, fractions, tcp=len(accel_roles) > n)
        # the gyro of each accelerometer's own rotation (a TCP IMU without one turns with segment N)
        self.own = np.array([self.gyro_roles.index(r) if r in self.gyro_roles else n - 1
                             for r in self.accel_roles])
        self.blocks = []  # (SS, SY, YY2, mean (sin, cos) of theta_a) per block
        self.seconds = 0.0

    def add_piece(self, f_xi, f_zeta, omega, fs):
        """One gap-free stretch at rate ``fs``: accelerometers (n, M), gyros (n, P)."""
        edge, n = int(EDGE_S * fs), f_xi.shape[0]
        lo, hi = self.band
        if n - 2 * edge < BLOCK_S * fs / 2 or not hi > lo:
            return
        keep = slice(edge, n - edge)
        y = band_pass(np.concatenate([f_xi, f_zeta], axis=1), fs, lo, hi)[keep]
        w_int, w_dot = band_pass(omega, fs, lo, hi, integral=True)
        s = np.concatenate([w_int[keep], w_dot[keep]], axis=1)
        mag = np.maximum(np.hypot(f_xi, f_zeta), 1e-12)[keep]
        sc = np.stack([f_xi[keep] / mag, f_zeta[keep] / mag], axis=1)  # (sin, cos) of theta_a
        m = len(self.accel_roles)
        for idx in np.array_split(np.arange(s.shape[0]), max(1, round(s.shape[0] / (BLOCK_S * fs)))):
            sb, yb = s[idx], y[idx]
            yy2 = np.einsum("cmdm->mcd", (yb.T @ yb).reshape(2, m, 2, m))  # (M, 2, 2) per sensor
            self.blocks.append((sb.T @ sb, sb.T @ yb, yy2, sc[idx].mean(axis=0)))
        self.seconds += s.shape[0] / fs

    # -- wirings ---------------------------------------------------------------------------
    def _stack(self):
        return tuple(np.array(v) for v in zip(*self.blocks))

    def identity(self):
        """The wiring as recorded: gyro permutation, gyro signs, accelerometer axis maps."""
        p, m = len(self.gyro_roles), len(self.accel_roles)
        return np.arange(p), np.ones(p), np.tile(np.eye(2), (m, 1, 1))

    def changes(self) -> list[Change]:
        """Every single change of a wiring."""
        p, m = len(self.gyro_roles), len(self.accel_roles)
        out = [Change("gyro sign", j) for j in range(p)]
        out += [Change("gyro swap", i, j) for i in range(p) for j in range(i + 1, p)]
        out += [Change(k, i) for i in range(m) for k in AXIS_MAPS]
        return out

    @staticmethod
    def apply(wiring, ch: Change):
        """The wiring with ``ch`` applied after it."""
        perm, sign, T = np.array(wiring[0]), np.array(wiring[1]), np.array(wiring[2])
        if ch.kind == "gyro sign":
            sign[ch.a] *= -1
        elif ch.kind == "gyro swap":
            perm[[ch.a, ch.b]] = perm[[ch.b, ch.a]]
            sign[[ch.a, ch.b]] = sign[[ch.b, ch.a]]
        else:
            T[ch.a] = np.array(AXIS_MAPS[ch.kind], dtype=float) @ T[ch.a]
        return perm, sign, T

    def _model(self, wirings):
        """Per wiring: prediction coefficients gamma (H, B, 2M, 2P), gyro Grams SS (H, B, 2P,
        2P), cross products SY (H, B, 2P, 2M) and channel powers yy (H, B, 2M), gain 1."""
        SS, SY, YY2, SC = self._stack()
        perm = np.array([w[0] for w in wirings])
        sign = np.array([w[1] for w in wirings])
        T = np.array([w[2] for w in wirings])  # (H, M, 2, 2)
        p, m, n = perm.shape[1], T.shape[1], self.n
        idx = np.concatenate([perm, p + perm], axis=1)  # (H, 2P)
        sg = np.concatenate([sign, sign], axis=1)
        ss = (np.moveaxis(SS[:, idx[:, :, None], idx[:, None, :]], 0, 1)
              * (sg[:, None, :, None] * sg[:, None, None, :]))
        sy = np.moveaxis(SY[:, idx, :], 0, 1) * sg[:, None, :, None]  # (H, B, 2P, 2M)
        b = sy.shape[1]
        sy = sy.reshape(*sy.shape[:3], 2, m)
        t = T[:, None, None]  # (H, 1, 1, M, 2, 2)
        sy = np.concatenate([t[..., d, 0] * sy[..., 0, :] + t[..., d, 1] * sy[..., 1, :]
                             for d in (0, 1)], axis=-1)  # (H, B, 2P, 2M), the channels as wired
        yy = np.einsum("hmdc,bmce,hmde->hbdm", T, YY2, T).reshape(len(wirings), b, 2 * m)
        v = np.einsum("hmdc,bcm->hbdm", T, SC)
        th = np.arctan2(v[:, :, 0], v[:, :, 1])  # (H, B, M) inclinations as wired
        d_own, d_acc = specific_force_sensitivity(th, th[..., :n], self.levers)
        gam = np.zeros((len(wirings), b, 2 * m, 2 * p))
        gam[:, :, np.arange(m), self.own] = d_own[..., 0]
        gam[:, :, m + np.arange(m), self.own] = d_own[..., 1]
        gam[:, :, :m, p:p + n] = d_acc[..., 0, :]
        gam[:, :, m:, p:p + n] = d_acc[..., 1, :]
        return gam, ss, sy, yy

    def residuals(self, wirings) -> tuple[np.ndarray, np.ndarray]:
        """(residual power, channel power), each (H, 2M), of the wirings with unit gains."""
        gam, ss, sy, yy = self._model(wirings)
        cross = np.einsum("hbcp,hbpc->hc", gam, sy)
        quad = np.einsum("hbcp,hbcp->hc", gam @ ss, gam)
        power = yy.sum(axis=1)
        return np.maximum(power - 2 * cross + quad, FLOOR * power + TINY), power

    def fits(self, wirings) -> tuple[np.ndarray, np.ndarray]:
        """(score, fit) per wiring: the sum over the channels of ln(residual power), and (H, M)
        the fraction of each accelerometer's power that the wiring explains (1 - residual /
        power over its two channels)."""
        res, power = self.residuals(wirings)
        m = len(self.accel_roles)
        fit = 1.0 - (res[:, :m] + res[:, m:]) / np.maximum(power[:, :m] + power[:, m:], 1e-300)
        return np.log(res).sum(axis=1), fit

    def search(self):
        """Greedy search from the recorded wiring: (final wiring, [(change, D)] applied, {change:
        D} of every single change from the final wiring, (M,) fits of the final wiring). A change
        is applied when it gains more than D_FIND and explains at least FIT_MIN of the
        accelerometers it touches (on noise alone, the wiring that predicts least would win). A
        swap of two gyros must also gain D_FIND with the gains of both wirings fitted freely: a
        boom swinging in one mode turns all segments in proportion, so a swap looks like two
        scale errors, and a scale error like a swap."""
        w, found = self.identity(), []
        changes = self.changes()
        swaps = [ch for ch in changes if ch.kind == "gyro swap"]
        for _ in range(len(self.gyro_roles) + len(self.accel_roles)):
            sc, fit = self.fits([w] + [self.apply(w, ch) for ch in changes])
            d = dict(zip(changes, sc[1:] - sc[0]))
            ok = [ch for h, ch in enumerate(changes, 1)
                  if d[ch] <= -D_FIND and fit[h, self._accels(ch)].min() >= FIT_MIN]
            if any(ch in swaps for ch in ok):
                free = self.free_fit([w] + [self.apply(w, ch) for ch in swaps])[1]
                free_d = dict(zip(swaps, free[1:] - free[0]))
                ok = [ch for ch in ok if ch not in free_d or free_d[ch] <= -D_FIND]
            if not ok:
                return w, found, d, fit[0]
            best = min(ok, key=d.get)
            found.append((best, d[best]))
            w = self.apply(w, best)
        return w, found, d, self.fits([w])[1][0]

    def free_fit(self, wirings, iters: int = 6) -> tuple[np.ndarray, np.ndarray]:
        """Gains k (H, P) of the gyros (omega as wired times k = d theta/dt), fitted freely with
        one weight per channel (iteratively 1 / residual power), and the score of each wiring
        with them (the sum over the channels of ln(residual power))."""
        gam, ss, sy, yy = self._model(wirings)
        p = ss.shape[-1] // 2
        al, be = gam[..., :p], gam[..., p:]  # (H, B, C, P)
        gram = (np.einsum("hbcp,hbpq,hbcq->hcpq", al, ss[..., :p, :p], al)
                + np.einsum("hbcp,hbpq,hbcq->hcpq", al, ss[..., :p, p:], be)
                + np.einsum("hbcp,hbqp,hbcq->hcpq", be, ss[..., :p, p:], al)
                + np.einsum("hbcp,hbpq,hbcq->hcpq", be, ss[..., p:, p:], be))
        r = (np.einsum("hbcp,hbpc->hcp", al, sy[..., :p, :])
             + np.einsum("hbcp,hbpc->hcp", be, sy[..., p:, :]))
        power = yy.sum(axis=1)  # (H, C)
        wt = 1.0 / np.maximum(power, 1e-300)
        k = np.ones((len(wirings), p))
        res = power
        for _ in range(iters):
            a = np.einsum("hc,hcpq->hpq", wt, gram)
            ridge = 1e-12 * np.trace(a, axis1=1, axis2=2) + TINY
            a = a + ridge[:, None, None] * np.eye(p)
            k = np.linalg.solve(a, np.einsum("hc,hcp->hp", wt, r)[..., None])[..., 0]
            res = power - 2 * np.einsum("hcp,hp->hc", r, k) + np.einsum("hp,hcpq,hq->hc", k, gram, k)
            res = np.maximum(res, FLOOR * power + TINY)
            wt = 1.0 / res
        return k, np.log(res).sum(axis=1)

    def evaluate(self) -> dict:
        """Per gyro role: the measurements behind the verdict (JSON-ready dict; {} without data)."""
        if self.seconds < MIN_S or not self.blocks:
            return {}
        wiring, found, d, fit = self.search()
        k = self.free_fit([wiring])[0][0]
        out = {}
        for j, role in enumerate(self.gyro_roles):
            a = self.accel_roles.index(role)
            # segment N's and the TCP's gyros turn alike: their swap is no question of sign
            others = [i for i in range(len(self.gyro_roles))
                      if i != j and {i, j} != {self.n - 1, self.n}]
            need = ([Change("gyro sign", j)] + [Change(r, a) for r in REFLECTIONS]
                    + [Change("gyro swap", min(i, j), max(i, j)) for i in others])
            closest = min(need, key=d.get)
            out[role] = {
                "gain": (1.0 / k[j]) if k[j] else math.inf,
                "margin": float(d[closest]), "closest": self.describe(closest),
                "fit": float(fit[a]),
                "upside_down": float(d[Change("upside down (xi and zeta flipped)", a)]),
                "found": [{"change": self.describe(ch), "kind": ch.kind, "margin": float(-dv)}
                          for ch, dv in found if a in self._accels(ch)],
                "seconds": self.seconds, "blocks": len(self.blocks), "band": list(self.band)}
        return out

    def _accels(self, ch: Change) -> list[int]:
        """The accelerometers of the IMUs a change touches."""
        if ch.kind in ("gyro sign", "gyro swap"):
            roles = [self.gyro_roles[i] for i in (ch.a, ch.b) if i >= 0]
            return [self.accel_roles.index(r) for r in roles]
        return [ch.a]

    def describe(self, ch: Change) -> str:
        """The change in words, naming the IMUs."""
        if ch.kind == "gyro sign":
            return f"the {self.gyro_roles[ch.a]} gyro's sign flipped"
        if ch.kind == "gyro swap":
            return f"the {self.gyro_roles[ch.a]} and {self.gyro_roles[ch.b]} gyros swapped"
        return f"the {self.accel_roles[ch.a]} accelerometer {ch.kind}"
