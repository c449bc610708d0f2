"""Slewing: the compensation of the centripetal force, once, before every pipeline.

While the boom slews at Omega (rad/s about +y0), every IMU at horizontal distance r from the
slewing axis feels the centripetal acceleration -Omega^2 r x0, in the boom plane (S2), and its
accelerometer inclination (eq. 25) is off by about atan(Omega^2 r / g). The slew rate (S1), the
slewing intervals and the fixed-point removal of (S2) are the pure formulas of
:mod:`tcpest.slew_rate`; this module adds the radii from the boom's kinematics
(:func:`imu_radii`) and :func:`compensate_slew`, the runner's one call before every pipeline
(docs/slewing.md). The tangential (-dOmega/dt r) and Coriolis (-2 Omega dr/dt) accelerations lie
along n and do not reach the in-plane axes.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from tcpest.errors import InputError, UsageError
from tcpest.estimate.kinematics import boom_shape, kinematics_of, rigid_body_joints
from tcpest.log import SensorLog
from tcpest.slew_rate import (inclinations, remove_centripetal, slew_rate, slew_statistics,
                              slewing_mask)

#: --slew: on when the slew rate rises above its noise / everywhere / never
MODES = ("auto", "on", "off")


@dataclass
class SlewCompensation:
    """What :func:`compensate_slew` did: the slew rate, where it was applied, the record."""

    rate: np.ndarray | None  # (n,) rad/s, the slew rate (None: no source, or --slew off)
    slewing: np.ndarray | None  # (n,) bool, where the compensation was applied
    info: dict  # run.json "slew" (docs/slewing.md#what-a-run-records)

    def channels(self) -> dict[str, np.ndarray]:
        """The per-sample channels of a run folder: ``slew_rate`` (rad/s) and ``slewing`` (1
        where the compensation was applied, else 0); empty without a slew rate."""
        if self.rate is None:
            return {}
        return {"slew_rate": self.rate, "slewing": self.slewing.astype(float)}

    def note(self) -> str | None:
        """One line for the run's notes (None when there is nothing to say)."""
        i = self.info
        if i.get("applied"):
            return (f"slew compensation ({i['source']}, --slew {i['mode']}): "
                    f"{len(i['intervals'])} slewing interval(s), {i['slewing_s']:.1f} s "
                    f"({100 * i['fraction_slewing']:.0f} % of the log), max |slew rate| "
                    f"{i['max_abs_rate_rad_s']:.3g} rad/s, {i['iterations']} iteration(s)")
        if self.rate is not None:
            return f"slew compensation not applied: {i['reason']}"
        return None


def imu_radii(theta, boom) -> tuple[np.ndarray, np.ndarray]:
    """Horizontal distance (m) from the slewing axis of every segment IMU (..., N) and of the TCP
    (...,) for IMU inclinations theta (..., N): ``[boom].slew_axis_offset`` plus the position
    along x0 from the boom's kinematics (the chain of eq. 22 on the chords of its model, the IMU
    at ``imu_positions`` of its chord)."""
    x, _ = rigid_body_joints(boom_shape(theta, boom).chord, boom.segment_lengths, 0.0)
    frac = np.array([boom.imu_fraction(i + 1) for i in range(boom.n_segments)])
    x_imu = x[..., :-1] + frac * np.diff(x, axis=-1)
    return boom.slew_axis_offset + x_imu, boom.slew_axis_offset + x[..., -1]


def compensate_slew(log: SensorLog, boom, mode: str = "auto") -> tuple[SensorLog, SlewCompensation]:
    """Remove the centripetal specific force of slewing (S2) from every IMU, once, before the
    pipelines (docs/slewing.md).

    ``mode`` "auto": where the slew rate rises above its noise (:func:`slewing_mask`), when the
    log has a slew-rate source; "on": on every sample (InputError without a source); "off":
    nothing. The radius of each IMU comes from the boom's kinematics (:func:`imu_radii`), its
    inclination from its corrected accelerometer (eq. 25), the slew rate from the gyros at that
    inclination (S1) or from the channel; the three are iterated until no inclination changes by
    more than :data:`tcpest.slew_rate.TOLERANCE` (a warning in ``info`` when it does not converge). The TCP IMU is
    corrected at the TCP's radius. Returns the log the pipelines get (new arrays; the input is
    not changed; the input itself when nothing is applied) and what was done.
    """
    if mode not in MODES:
        raise UsageError(f"--slew {mode!r}: choose one of {', '.join(MODES)}")
    info = {"mode": mode, "applied": False}
    if mode == "off":
        return log, SlewCompensation(None, None, {**info, "reason": "--slew off"})
    table = boom.slew
    possible = (table.channel or any(c in log.extra for c in ("slew_rate", "slew_angle"))
                or (log.omega_xi is not None and log.omega_zeta is not None))
    theta, theta_tcp = inclinations(log) if possible else (None, None)
    sr = slew_rate(log, table, theta, theta_tcp) if possible else None
    if sr is None:
        lack = ("no in-plane gyro axes (omega_xi, omega_zeta)" if table.source == "gyros" else
                "no in-plane gyro axes (omega_xi, omega_zeta) and no slew channel (slew_rate, "
                "slew_angle)")
        reason = f"the log has no slew-rate source: {lack}"
        if mode == "on":
            raise InputError(f"{log.meta.source}: --slew on needs a slew-rate source, but the log "
                             f"has {lack}; use --slew auto or off, or record 3-axis IMUs "
                             "(docs/slewing.md)")
        return log, SlewCompensation(None, None, {**info, "reason": reason})
    if mode == "on":
        mask, threshold = np.ones(log.n_samples, bool), None
    else:
        mask, threshold = slewing_mask(sr.rate, sr.noise, log.fs, log.pieces())
    info.update(source=sr.source, **sr.info, rate_noise_rad_s=sr.noise, threshold_rad_s=threshold,
                radius_model=kinematics_of(boom), slew_axis_offset_m=boom.slew_axis_offset)
    if not mask.any():
        info.update(reason="the slew rate never rises above its noise", **slew_statistics(log, sr.rate, mask))
        return log, SlewCompensation(sr.rate, mask, info)
    out, rate, it = remove_centripetal(log, sr, mask, theta, theta_tcp,
                                       lambda th: imu_radii(th, boom))
    info.update(applied=True, **it, **slew_statistics(log, rate, mask))
    return out, SlewCompensation(rate, mask, info)

