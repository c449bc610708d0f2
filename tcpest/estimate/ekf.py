"""Kalman pipelines of the boom's inertial sensors: ``ekf_attitude``, ``ekf``, ``ekf_rts``.

Beyond the paper's observer (section 4.2) and complementary filter (4.3): the paper names the
extended Kalman filter as the usual alternative; these EKFs are kinematic (no boom dynamics).
One model (:mod:`tcpest.estimate.ekf_model`) serves all three:

* ``ekf_attitude``: per segment an EKF with state (theta, b_g): the gyro model eq. (26) as the
  process (gyro as input), the 2-axis specific force g (sin theta, cos theta) (the nonlinear
  form of eq. 25) as the measurement.
* ``ekf``: one EKF over the whole boom, state (theta_1..N, b_1..N, y_T, v_T, b_a). The segment
  gyros (eq. 26) and the TCP vertical acceleration of eq. (32) minus the bias b_a drive the
  process; the segment accelerometers and the kinematic height as the pseudo-measurement
  0 = y_T - y_kin(theta) (eq. 22) update it. The Kalman counterpart of eq. (33), with b_a
  estimated instead of high-passed away (observable only through the pseudo-measurement).
  R_kin is set from the wanted crossover w_c (accelerometer above, kinematics below):
  R_kin = q_a / (w_c^4 dt), q_a the TCP accelerometer noise density squared.
  Default update (``coupled = false``): Schmidt-Kalman blocks. The accelerometer rows correct
  (theta, b) only and the kinematic row (y, v, b_a) only; the Joseph form keeps P the true
  covariance of this estimate, cross-covariances included. Why: the translational
  accelerations of the mid-segment IMUs are coloured (pumping at 0.3 Hz), not white; in the
  joint update the gyro-integrated y_kin(theta) then looks as good as the accelerometer path at
  the pumping frequency and drags y_T along with its leak error; with the blocks y_T follows
  the TCP accelerometer above w_c. ``coupled = true``: the textbook joint EKF update.
* ``ekf_rts``: the Rauch-Tung-Striebel smoother (:mod:`tcpest.estimate.rts`) over the
  whole-boom EKF (offline, non-causal), by default over the joint (``coupled = true``) EKF:
  the RTS recursion is the smoother of the optimal filter of the model, which the Schmidt
  blocks are not.

The reported TCP (x_T of all three, y_T of ``ekf_attitude``, the ``y_kin`` channel) comes from
:func:`tcpest.estimate.kinematics.boom_tcp` of the estimated theta. Reported sigmas add consider
terms the filters cannot reduce (:func:`tcpest.estimate.ekf_noise.consider_variances`). Log gaps
restart the filters (``run_piecewise``); on each piece the gyro-bias states start at the
biases fitted over its first seconds (``start = "fit"``, :mod:`tcpest.estimate.gyro_bias`) or
at 0 (``"first"``). ``implementation``: "fast" (the compiled loops of
:mod:`tcpest.estimate.ekf_fast`) or "filterpy" (:mod:`tcpest.estimate.ekf_reference`).
"""
from __future__ import annotations

from dataclasses import asdict, replace

import numpy as np

from tcpest.errors import EstimatorError
from tcpest.estimate.ekf_fast import run_filter
from tcpest.estimate.ekf_model import initial_state, kinematic_height_series, make_inputs, make_model
from tcpest.estimate.ekf_noise import FilterNoise, consider_variances, filter_noise
from tcpest.estimate.ekf_params import ATTITUDE_NOISE, HEIGHT_NOISE, EkfParams
from tcpest.estimate.ekf_reference import run_filter_filterpy
from tcpest.estimate.gyro_bias import BIAS_FIT_WINDOW_S, fit_gyro_bias
from tcpest.estimate.inclination import accel_inclination
from tcpest.estimate.kinematics import boom_tcp
from tcpest.estimate.nis import nis_summary
from tcpest.estimate.result import Pipeline, PipelineResult, read_params, run_piecewise
from tcpest.estimate.rts import rts_smooth, smooth_full
from tcpest.estimate.static_noise import apply_static_noise
from tcpest.jsonsafe import json_safe

__all__ = ["run_ekf_attitude", "run_ekf", "run_ekf_rts", "nis_summary"]


def _filter(p: EkfParams, model, inp, x0, P0) -> dict:
    """The forward EKF (whole boom) by the chosen implementation."""
    if p.implementation == "fast":
        return run_filter(model, inp, x0, P0)
    return run_filter_filterpy(model, inp, x0, P0)


def _smoother(p: EkfParams, model, inp, x0, P0) -> dict:
    """Forward EKF and RTS backward pass by the chosen implementation."""
    if p.implementation == "fast":
        return rts_smooth(model, inp, x0, P0)
    out = run_filter_filterpy(model, inp, x0, P0, store=True)
    out["x"], out["var"] = smooth_full(out["x"], out["P"], out["x_prior"], out["P_prior"], out["F"])
    return out


def _setup(log, boom, params, where):
    boom.check_segments(log.n_segments, f"log {log.meta.source}")
    p = params if isinstance(params, EkfParams) else read_params(EkfParams, params, where,
                                                                 "parameters")
    p_used, static = apply_static_noise(p, log)
    return p, p_used, static


def _info(p, p_used, static, noise: FilterNoise, extra: dict) -> dict:
    info = {"parameters": json_safe(asdict(p)),
            "noise_used": {"gyro_noise_density": json_safe(p_used.gyro_noise_density),
                           "accel_noise_density": json_safe(p_used.accel_noise_density),
                           "tcp_accel_noise_density": p_used.tcp_accel_noise_density,
                           "per_sample_gyro_std": np.sqrt(noise.q_theta / noise.dt ** 2).tolist(),
                           "per_sample_accel_meas_std": np.sqrt(noise.r_f).tolist(),
                           "along_gravity_window_s": noise.along_gravity_window},
            "noise_source": "static stretch of the log" if static else "defaults / params file",
            "start": {"rule": p.start, **({"bias_fit_window_s": BIAS_FIT_WINDOW_S}
                                          if p.start == "fit" else {})}}
    if static:
        info["static_noise_estimate"] = static
    info.update(extra)
    return info


def initial_biases(log, p: EkfParams) -> np.ndarray | None:
    """The gyro biases (N,) rad/s the filters start from on this piece: start "fit", each
    segment's :func:`fit_gyro_bias` (eq. 26 integrated over the first seconds); "first": None
    (zero)."""
    if p.start == "first":
        return None
    theta_a = accel_inclination(log.f_xi, log.f_zeta)
    return np.array([fit_gyro_bias(theta_a[:, i], log.omega[:, i], log.fs).bias
                     for i in range(log.n_segments)])


def _attitude_filters(log, boom, p, noise):
    """theta, b, var(theta), each segment's NIS (n, N) and the NIS's share along gravity (n,)
    of the attitude EKFs: the model without the height block. Fast: one run over all segments
    (their filters are independent: P stays block-diagonal, exactly); filterpy: one filter per
    segment."""
    N = log.n_segments
    b0 = initial_biases(log, p)
    if p.implementation == "fast":
        model = make_model(noise, boom.segment_lengths, 0.0, height=False)
        inp = make_inputs(noise, log.f_xi, log.f_zeta, log.omega)
        out = run_filter(model, inp, *initial_state(model, noise, inp, b0), seg_nis=True)
        return out["x"][:, :N], out["x"][:, N:], out["var"][:, :N], out["seg_nis"], out["nis_g"]
    outs = []
    for i in range(N):
        nz = noise.segment(i)
        model = make_model(nz, boom.segment_lengths[i:i + 1], 0.0, height=False)
        inp = make_inputs(nz, log.f_xi[:, i:i + 1], log.f_zeta[:, i:i + 1], log.omega[:, i:i + 1])
        outs.append(run_filter_filterpy(model, inp, *initial_state(
            model, nz, inp, None if b0 is None else b0[i:i + 1])))
    theta, bias = (np.column_stack([o["x"][:, j] for o in outs]) for j in (0, 1))
    nis_g = np.column_stack([o["nis_g"] for o in outs])
    return (theta, bias, np.column_stack([o["var"][:, 0] for o in outs]),
            np.column_stack([o["nis"] for o in outs]),
            np.where(np.isfinite(nis_g).any(axis=1), np.nansum(nis_g, axis=1), np.nan))


def _attitude_piece(log, boom, p, noise):
    """One EKF (theta_i, b_i) per segment i."""
    theta, bias, var_th, seg_nis, nis_g = _attitude_filters(log, boom, p, noise)
    N = log.n_segments
    x_tcp, y_tcp = boom_tcp(theta, boom)
    _, grad = kinematic_height_series(theta, np.asarray(boom.segment_lengths, float), boom.base_height)
    c_th, c_y = consider_variances(p, grad)
    dof = 2.0 * np.isfinite(seg_nis).sum(axis=1)
    nis = np.where(dof > 0, np.nansum(seg_nis, axis=1), np.nan)
    ch = {f"bias{i + 1}": bias[:, i] for i in range(N)}
    ch.update({f"sigma_theta{i + 1}": np.sqrt(var_th[:, i] + c_th) for i in range(N)})
    ch.update(sigma_y_tcp=np.sqrt(np.sum(grad ** 2 * var_th, axis=1) + c_y), nis=nis, nis_dof=dof,
              **_along_gravity(log, nis_g))
    ch.update({f"nis{i + 1}": seg_nis[:, i] for i in range(N)})
    return PipelineResult(name="ekf_attitude", t=log.t, y_tcp=y_tcp, x_tcp=x_tcp, theta=theta,
                          channels=ch, info={})


def _along_gravity(log, nis_g) -> dict:
    """The channels of the NIS's share along gravity: one dof per segment sample used."""
    return {"nis_g": nis_g,
            "nis_g_dof": np.sum(np.isfinite(log.f_xi) & np.isfinite(log.f_zeta), axis=1)}


def _finish(res, N, info, per_segment_nis=False):
    ch = res.channels
    info = dict(info)
    info["nis"] = nis_summary(ch["nis"], ch.pop("nis_dof"))
    info["nis_along_gravity"] = nis_summary(ch.pop("nis_g"), ch.pop("nis_g_dof"))
    if per_segment_nis:
        info["nis_per_segment"] = {f"seg{i}": nis_summary(ch.pop(f"nis{i}"), 2)
                                   for i in range(1, N + 1)}
    info["final_gyro_bias"] = [float(ch[f"bias{i}"][-1]) for i in range(1, N + 1)]
    if "tcp_accel_bias" in ch:
        info["final_tcp_accel_bias"] = float(ch["tcp_accel_bias"][-1])
    info["pieces"] = res.info.get("pieces", 1)
    res.info = info
    return res


def run_ekf_attitude(log, boom, params: dict | EkfParams | None = None) -> PipelineResult:
    """Per-segment EKF (theta, b_g), eq. (25)-(26); y_T by eq. (22) through ``boom_tcp``."""
    p, p_used, static = _setup(log, boom, params, "ekf_attitude")
    noise = filter_noise(p_used, log.dt, log.n_segments)
    res = run_piecewise(log, _attitude_piece, boom, p_used, noise)
    extra = {"states": ["theta", "gyro_bias"], "measurement": "g (sin theta, cos theta)",
             "implementation": p.implementation}
    return _finish(res, log.n_segments, _info(p, p_used, static, noise, extra), per_segment_nis=True)


def _boom_piece(log, boom, p, noise, smooth: bool, name: str):
    if not log.has_tcp:
        exc = EstimatorError(f"{log.meta.source}: pipeline {name} needs the TCP accelerometer "
                             "(columns tcp_f_xi, tcp_f_zeta), which this log lacks; use ekf_attitude")
        exc.missing_input = True  # the runner may skip the pipeline, as for cf
        raise exc
    N = log.n_segments
    model = make_model(noise, boom.segment_lengths, boom.base_height, height=True)
    inp = make_inputs(noise, log.f_xi, log.f_zeta, log.omega, log.tcp_f_xi, log.tcp_f_zeta)
    x0, P0 = initial_state(model, noise, inp, initial_biases(log, p))
    out = (_smoother if smooth else _filter)(p, model, inp, x0, P0)
    x, var = out["x"], out["var"]
    theta = x[:, :N]
    x_tcp, y_kin = boom_tcp(theta, boom)
    y_rigid, grad = kinematic_height_series(theta, model.lengths, model.base_height)
    iy, iv, iba = 2 * N, 2 * N + 1, 2 * N + 2
    y_tcp = x[:, iy].copy()
    if boom.kinematics == "elastic":
        # the filter's pseudo-measurement is eq. (22) of the IMU angles; the sag of the elastic
        # kinematics is a function of the (slowly changing) pose, added to the height it
        # follows below the crossover (docs/kalman.md#kinematics)
        y_tcp += y_kin - y_rigid
    ch = {f"bias{i + 1}": x[:, N + i] for i in range(N)}
    c_th, c_y = consider_variances(p, grad)
    ch.update({f"sigma_theta{i + 1}": np.sqrt(var[:, i] + c_th) for i in range(N)})
    ch.update(sigma_y_tcp=np.sqrt(var[:, iy] + c_y), y_kin=y_kin, v_tcp=x[:, iv],
              tcp_accel_bias=x[:, iba], sigma_tcp_accel_bias=np.sqrt(var[:, iba]),
              nis=out["nis"], nis_dof=out["dof"], **_along_gravity(log, out["nis_g"]))
    return PipelineResult(name=name, t=log.t, y_tcp=y_tcp, x_tcp=x_tcp, theta=theta,
                          channels=ch, info={})


def _run_boom(log, boom, params, smooth):
    name = "ekf_rts" if smooth else "ekf"
    p, p_used, static = _setup(log, boom, params, name)
    if p_used.coupled is None:  # the RTS needs the (optimal) joint EKF, see module doc
        p_used = replace(p_used, coupled=smooth)
    noise = filter_noise(p_used, log.dt, log.n_segments)
    res = run_piecewise(log, _boom_piece, boom, p_used, noise, smooth, name)
    N = log.n_segments
    extra = {"states": [f"theta{i}" for i in range(1, N + 1)]
             + [f"gyro_bias{i}" for i in range(1, N + 1)] + ["y_tcp", "v_tcp", "tcp_accel_bias"],
             "measurements": ["g (sin theta_i, cos theta_i) per segment",
                              "0 = y_tcp - y_kin(theta) (eq. 22)"],
             "height_crossover_rad_s": noise.crossover(),
             "update": "joint EKF update" if noise.coupled else
                       "Schmidt blocks: accelerometers -> (theta, b), y_kin -> (y, v, b_a)",
             "implementation": p.implementation}
    if smooth:
        extra["smoother"] = "Rauch-Tung-Striebel backward pass over the ekf (non-causal)"
        extra["nis_note"] = "innovations of the forward ekf pass"
    return _finish(res, N, _info(p, p_used, static, noise, extra))


def run_ekf(log, boom, params: dict | EkfParams | None = None) -> PipelineResult:
    """Whole-boom EKF fusing the TCP accelerometer with the kinematic height of eq. (22)."""
    return _run_boom(log, boom, params, smooth=False)


def run_ekf_rts(log, boom, params: dict | EkfParams | None = None) -> PipelineResult:
    """Offline Rauch-Tung-Striebel smoother over :func:`run_ekf` (same parameters)."""
    return _run_boom(log, boom, params, smooth=True)


EKF_ATTITUDE = Pipeline("ekf_attitude", run_ekf_attitude, "per-segment EKF (theta, gyro bias); "
                        "filterpy classes as reference", causal=True, default=False,
                        params=EkfParams, tune=ATTITUDE_NOISE, color="#CC79A7")  # reddish purple
EKF = Pipeline("ekf", run_ekf, "whole-boom EKF fusing the TCP accelerometer", causal=True,
               default=True, tcp_accel=True, params=EkfParams,
               tune=ATTITUDE_NOISE + HEIGHT_NOISE, color="#D55E00", reference_rank=2)  # vermillion
EKF_RTS = Pipeline("ekf_rts", run_ekf_rts, "offline RTS smoother over `ekf`", causal=False,
                   default=True, tcp_accel=True, params=EkfParams, inherits=EKF,
                   tune=ATTITUDE_NOISE + HEIGHT_NOISE, color="#0072B2", reference_rank=1)  # blue
