"""IMU mounting calibration (``tcpest calibrate``): logs and reference files in, a calibrated boom
file out (docs/calibration.md).

For each log and its reference: read the raw log (a ``[calibration]`` already in the boom file
is not applied: the fit starts from scratch), read the reference, put it on the log's clock
(a given offset, or :func:`tcpest.evaluate.align.align_reference`), find the still stretches
(:func:`tcpest.estimate.calibration.still_stretches`) and average the reference over each. Then
fit every pose of every log at once (:func:`tcpest.estimate.calibration.fit_calibration`) and
write the input boom file with the fitted ``[boom].base_height`` and a ``[calibration]`` table.
"""
from __future__ import annotations

import datetime as _dt
import math
import warnings
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np

from tcpest import __version__
from tcpest.boom import CALIBRATION_MARK, calibrated_boom_text, load_boom
from tcpest.errors import InputError, UsageError
from tcpest.estimate.calibration import (RESIDUAL_FLOOR_M, RESIDUAL_NOISE_FACTOR, PoseData,
                                         StillRules, distinct_poses, fit_calibration, is_tilt,
                                         parse_fit, reference_means, residual_limit,
                                         segment_inclinations, still_stretches)
from tcpest.estimate.mounting_tilt import tilt_equations
from tcpest.estimate.slew import compensate_slew
from tcpest.slew_rate import slewing_mask
from tcpest.evaluate.align import GIVEN_TOLERANCE_S, three_point_noise
from tcpest.evaluate.reference import (align_log, log_reference_window, parse_time_offset,
                                       unchecked_offset_note)
from tcpest.hashing import sha256_of
from tcpest.io import read_log
from tcpest.io.atomic import check_output, write_text_atomic
from tcpest.io.reference import read_reference

#: reference samples a still stretch needs to be used (fewer: a dropout, the pose is skipped)
MIN_REFERENCE_SAMPLES = 3


@dataclass
class PoseRecord:
    """One still pose as used by the fit."""

    log: str
    t_start: float
    t_end: float
    samples: int
    reference_samples: int
    y_ref: float
    x_ref: float | None


@dataclass
class CalibrationRun:
    """Everything ``tcpest calibrate`` found, fitted and wrote."""

    fit: object  # tcpest.estimate.calibration.CalibrationFit
    poses: list[PoseRecord]
    theta: np.ndarray  # (K, N) rad, calibrated inclinations of the poses
    n_distinct: int
    files: list[dict]
    alignments: list[dict]
    still: list[dict]  # per log: the thresholds still_stretches used
    boom_in: object
    base_height_in: float
    out: Path | None
    notes: list[str] = field(default_factory=list)
    table: dict = field(default_factory=dict)  # the [calibration] table written
    reference_noise_m: float = float("nan")  # the reference's noise on the still poses (m)
    residual_limit_m: float = float("nan")  # a larger residual RMS is refused (m)


def parse_time_offsets(spec, n_refs: int) -> list:
    """--time-offset "auto", a number, or one of those per reference (comma-separated) ->
    a list of n_refs entries ("auto" or float seconds)."""
    items = [s.strip() for s in str(spec if spec is not None else "auto").split(",")]
    if len(items) == 1:
        items = items * n_refs
    if len(items) != n_refs:
        raise UsageError(f"--time-offset {spec}: give one value for all references or one per "
                         f"reference ({n_refs}), e.g. --time-offset auto or --time-offset 3.2")
    return ["auto" if v is None else v for v in map(parse_time_offset, items)]


@dataclass
class _LogPoses:
    """What one log and its reference give the fit."""

    stretches: list  # the still stretches with reference samples
    poses: list[PoseRecord]
    alignment: dict
    still: dict  # the thresholds still_stretches used
    notes: list[str]
    reference: object  # tcpest.io.reference.Reference
    log: object  # tcpest.log.SensorLog
    noise: list[float]  # m, the reference's three-point noise in each still stretch
    tilt: dict  # IMU key -> TiltEquations of this log (3-axis logs; every still stretch, slews)


def _log_poses(log_path, ref_path, boom, spec, max_offset, rules, read_options,
               progress, slew="auto") -> _LogPoses:
    """The still stretches of one log with their reference means (slewing compensated,
    docs/slewing.md; no still stretch overlaps a slew) and its roll/yaw equations; the
    alignment's warnings (a given offset the correlation contradicts, a reference covering less
    than half of the log) are warned as in ``tcpest run``."""
    progress(f"reading {Path(log_path).name}")
    log, comp = compensate_slew(read_log(log_path, boom, **read_options), boom, slew)
    slewing = (None if comp.rate is None else
               slewing_mask(comp.rate, comp.info["rate_noise_rad_s"], log.fs, log.pieces())[0])
    ref = read_reference(ref_path, boom)
    progress(f"aligning {Path(ref_path).name}")
    al = align_log(log, boom, ref, time_offset=spec, max_offset=max_offset)  # as run aligns
    log_reference_window(log, ref, al, warmup=0.0)  # no overlap: now; the coverage
    for w in al.quality.get("warnings") or []:
        warnings.warn(w, stacklevel=3)
    progress(f"still poses of {Path(log_path).name}")
    found, info = still_stretches(log, rules, exclude=slewing)
    notes = unchecked_offset_note(al, str(ref_path))
    if not found:
        notes.append(f"{log_path}: no still stretch of at least {rules.min_duration_s:g} s "
                     f"(thresholds: accelerometer std {_fmt_list(info.get('threshold_accel'))} "
                     f"m/s^2, gyro std {_fmt_list(info.get('threshold_gyro'))} rad/s)")
    t_ref = al.to_log_time(ref.t)
    y, x, n = reference_means(t_ref, ref.y_tcp, ref.x_tcp, found, MIN_REFERENCE_SAMPLES)
    keep = [k for k in range(len(found)) if np.isfinite(y[k])]
    for k in sorted(set(range(len(found))) - set(keep)):
        s = found[k]
        notes.append(f"{log_path}: still stretch {s.t_start:.2f}-{s.t_end:.2f} s skipped: "
                     f"{n[k]} reference sample(s) in it (a dropout or outside the reference), "
                     f"{MIN_REFERENCE_SAMPLES} needed")
    recs = [PoseRecord(str(log_path), found[k].t_start, found[k].t_end,
                       found[k].stop - found[k].start, int(n[k]), float(y[k]),
                       None if x is None or not np.isfinite(x[k]) else float(x[k]))
            for k in keep]
    alignment = {"reference": str(ref_path), "time_offset_s": float(al.offset_s),
                 "drift_ppm": float(al.drift_ppm), "method": al.method,
                 "quality": getattr(al, "quality", {})}
    kept = [found[k] for k in keep]
    return _LogPoses(kept, recs, alignment, info, notes, ref, log,
                     _stretch_noise(t_ref, ref, kept),
                     tilt_equations(log, found, comp.rate, slewing))


def _stretch_noise(t_ref, ref, stretches) -> list[float]:
    """The reference's noise (m) in each still stretch: the larger of the three-point estimates
    (:func:`tcpest.evaluate.align.three_point_noise`) of its y_tcp and x_tcp samples there."""
    out = []
    for s in stretches:
        m = (t_ref >= s.t_start) & (t_ref <= s.t_end)
        v = [three_point_noise(t_ref[m], c[m]) for c in (ref.y_tcp, ref.x_tcp) if c is not None]
        out.append(float(np.nanmax(v)) if np.isfinite(v).any() else float("nan"))
    return out


def _fmt_list(v) -> str:
    return "-" if not v else "/".join(f"{x:.3g}" for x in v)


def calibrate(logs, references, boom_path, out=None, *, fit=None, time_offset="auto",
              max_offset: float = 30.0, rules: StillRules = StillRules(), force: bool = False,
              read_options: dict | None = None, progress=None,
              slew: str = "auto") -> CalibrationRun:
    """Fit the mounting calibration of ``boom_path`` to ``logs`` and their ``references`` (one
    per log, same order) and write the calibrated boom file to ``out`` (None: fit only).

    ``fit``: the --fit names (:func:`tcpest.estimate.calibration.parse_fit`); ``time_offset``:
    "auto", seconds, or one per reference (:func:`parse_time_offsets`); ``slew``: the slewing
    compensation of each log when read (docs/slewing.md). Refuses to write over the input boom
    file or any input, and a fit whose residual RMS exceeds the limit of :func:`check_fit`.
    ``progress(what)`` is called as each step starts.
    """
    logs, references = [Path(p) for p in logs], [Path(p) for p in references]
    if not logs or len(logs) != len(references):
        raise UsageError(f"{len(logs)} log(s) and {len(references)} reference file(s): give one "
                         "reference per log, in the same order (--reference REF [REF ...])")
    if boom_path is None:
        raise UsageError("calibrate needs the boom file to calibrate: pass --boom FILE")
    if out is not None:
        out = check_output(out, [*logs, *references, boom_path], force=force, flag="--out")
    offsets = parse_time_offsets(time_offset, len(references))
    boom_in = load_boom(boom_path)
    boom, given, notes = _reading_boom(boom_in, boom_path)
    stretches, poses, alignments, still, files, noise, tilt = [], [], [], [], [], [], {}
    has_tcp, axes3, tcp_axes3 = True, True, True
    step = progress or (lambda what: None)
    for lp, rp, spec in zip(logs, references, offsets):
        got = _log_poses(lp, rp, boom, spec, max_offset, rules, read_options or {}, step, slew)
        has_tcp &= got.log.has_tcp
        axes3 &= got.log.f_n is not None
        tcp_axes3 &= got.log.has_tcp and got.log.tcp_f_n is not None
        for key, eq in got.tilt.items():
            tilt[key] = tilt[key] + eq if key in tilt else eq
        stretches += got.stretches
        poses += got.poses
        noise += got.noise
        alignments.append(got.alignment)
        still.append({"log": str(lp), **got.still, "stretches": len(got.stretches)})
        notes += got.notes
        files += [{"role": "log", "name": lp.name, "sha256": sha256_of(lp) or ""},
                  {"role": "reference", "name": rp.name, "sha256": got.reference.sha256 or "",
                   "time_offset_s": got.alignment["time_offset_s"],
                   "alignment": got.alignment["method"]}]
    names = parse_fit(fit, boom.n_segments, has_tcp, any(p.x_ref is not None for p in poses),
                      axes3=axes3, tcp_axes3=tcp_axes3)
    notes += _tilt_notes(boom_in, names, given, axes3, tcp_axes3)
    what = ", ".join(str(p) for p in logs)
    if not stretches:
        raise InputError(f"{what}: no still stretch with reference samples found; record the "
                         f"boom held still (at least {rules.min_duration_s:g} s each) in several "
                         "distinct poses, at least 8 for small standard errors")
    x_ref = (np.array([np.nan if p.x_ref is None else p.x_ref for p in poses])
             if any(p.x_ref is not None for p in poses) else None)
    data = PoseData.from_stretches(stretches, [p.y_ref for p in poses], x_ref)
    n_distinct = distinct_poses(np.array([s.theta_a for s in stretches]))
    step("fitting")
    result = fit_calibration(data, boom, names, n_distinct=n_distinct, source=what, tilt=tilt,
                             fixed=given)
    notes += result.notes
    run = CalibrationRun(result, poses, segment_inclinations(result.values, data), n_distinct,
                         files, alignments, still, boom_in, boom_in.base_height, out, notes)
    finite = [v for v in noise if math.isfinite(v)]
    run.reference_noise_m = float(np.median(finite)) if finite else float("nan")
    run.residual_limit_m = residual_limit(run.reference_noise_m)
    check_fit(run, what)
    run.table = calibration_table(run)
    if out is not None:
        step("writing")
        tilted = " (and roll, yaw)" if any(is_tilt(n) for n in names) else ""
        header = (f"{CALIBRATION_MARK} {__version__}, {run.table['date']}: mounting offsets"
                  f"{tilted} and base height fitted on {len(poses)} still poses of {len(logs)} "
                  "log(s)")
        text = calibrated_boom_text(Path(boom_path).read_text(), result.values["base_height"],
                                    run.table, header)
        write_text_atomic(out, text, force=force)
    return run


def _reading_boom(boom_in, boom_path):
    """(the boom the logs are read with: no [calibration] and no [[imu]] roll_deg / yaw_deg, the
    fit starts from the raw data; the [[imu]] roll and yaw as the fit's start values (deg),
    held where not fitted; notes)."""
    notes = []
    if boom_in.calibration is not None:
        notes.append(f"{boom_path} already has a [calibration]; it is not applied: the fit starts "
                     "from the raw data and the new table replaces it")
    given = {}
    for spec in boom_in.imus:
        key = "tcp_" if spec.role == "tcp" else ""
        suf = "" if spec.role == "tcp" else spec.role[3:]
        given.update({f"{key}roll{suf}": spec.roll_deg, f"{key}yaw{suf}": spec.yaw_deg})
    imus = tuple(replace(s, roll_deg=0.0, yaw_deg=0.0) for s in boom_in.imus)
    return replace(boom_in, calibration=None, imus=imus), given, notes


def _tilt_notes(boom_in, names, given, axes3, tcp_axes3) -> list[str]:
    """What happens to the boom file's [[imu]] roll_deg / yaw_deg: replaced by the fit, or not
    applicable to planar logs."""
    out = []
    for key, val in sorted(given.items()):
        if not val:
            continue
        role = "tcp" if key.startswith("tcp_") else f"seg{key.lstrip('rolyaw')}"
        kind = "roll_deg" if "roll" in key else "yaw_deg"
        if key in names:
            out.append(f"{boom_in.source}: [[imu]] {role} {kind} = {val:g} is the fit's start; "
                       "the fitted value in [calibration] replaces it")
        elif not (tcp_axes3 if role == "tcp" else axes3):
            out.append(f"{boom_in.source}: [[imu]] {role} {kind} = {val:g} not applied: the logs "
                       f"have no 3-axis data for {role}")
    return out


def check_fit(run: CalibrationRun, what: str) -> None:
    """InputError (nothing is written) when the fit's residual RMS exceeds
    :func:`tcpest.estimate.calibration.residual_limit` of the reference's noise on the still
    poses, naming the worst pose, the clock offsets used and the likely causes."""
    f = run.fit
    if not f.rms_after > run.residual_limit_m:
        return
    worst = int(np.nanargmax(np.nanmax(np.abs(f.residuals), axis=1)))
    p, r = run.poses[worst], float(np.nanmax(np.abs(f.residuals[worst])))
    noise = (f"{1e3 * run.reference_noise_m:.1f} mm" if math.isfinite(run.reference_noise_m)
             else "unknown")
    clocks = "; ".join(_offset_text(a, len(run.alignments) > 1) for a in run.alignments)
    raise InputError(
        f"{what}: the calibration does not fit: residual RMS {1e3 * f.rms_after:.1f} mm after "
        f"the fit, while the reference's noise on the still poses is {noise} (limit max("
        f"{RESIDUAL_NOISE_FACTOR:g} x noise, {1e3 * RESIDUAL_FLOOR_M:g} mm) = "
        f"{1e3 * run.residual_limit_m:.1f} mm; worst: pose {worst + 1}, {Path(p.log).name} "
        f"{p.t_start:.1f}-{p.t_end:.1f} s, {1e3 * r:.1f} mm); likely a wrong clock offset "
        f"({clocks}), a pose that moved, or a wrong boom file (segment lengths, IMU positions); "
        "nothing written")


def _offset_text(a: dict, named: bool) -> str:
    """"-6.250 s given; the correlation finds +6.249 s" for one reference's alignment."""
    out = (f"{Path(a['reference']).name} " if named else "") + \
        f"{a['time_offset_s']:+.3f} s {a['method']}"
    check = (a.get("quality") or {}).get("check") or {}
    auto = check.get("auto_offset_s")
    if a["method"] == "given" and auto is not None and \
            abs(auto - a["time_offset_s"]) > GIVEN_TOLERANCE_S:
        out += f"; the correlation finds {auto:+.3f} s"
    return out


def _opt(v):
    return None if v is None or (isinstance(v, float) and not math.isfinite(v)) else v


def calibration_table(run: CalibrationRun) -> dict:
    """The ``[calibration]`` table of a run (see tcpest.boom.Calibration), None entries dropped."""
    f, N = run.fit, run.boom_in.n_segments
    v, se = f.values, f.se
    seg = lambda key: [v[f"{key}{i}"] for i in range(1, N + 1)]
    seg_se = lambda key: ([_opt(se.get(f"{key}{i}")) for i in range(1, N + 1)]
                          if f"{key}1" in f.names else None)
    bias = "bias_xi1" in f.names
    t = {"imu_offsets_deg": seg("offset"), "imu_offsets_se_deg": seg_se("offset"),
         "tcp_imu_offset_deg": v["tcp_offset"],
         "tcp_imu_offset_se_deg": _opt(se.get("tcp_offset")),
         "accel_bias_xi": seg("bias_xi") if bias else None,
         "accel_bias_zeta": seg("bias_zeta") if bias else None,
         "accel_bias_xi_se": seg_se("bias_xi"), "accel_bias_zeta_se": seg_se("bias_zeta"),
         "tcp_accel_bias": ([v["tcp_bias_xi"], v["tcp_bias_zeta"]]
                            if "tcp_bias_xi" in f.names else None),
         "tcp_accel_bias_se": ([_opt(se["tcp_bias_xi"]), _opt(se["tcp_bias_zeta"])]
                               if "tcp_bias_xi" in f.names else None),
         **_tilt_table(f, N),
         "base_height_m": v["base_height"], "base_height_se_m": _opt(se.get("base_height")),
         "base_height_input_m": run.base_height_in,
         "base_x_m": v["base_x"] if "base_x" in f.names else None,
         "base_x_se_m": _opt(se.get("base_x")),
         "base_tilt_deg": v["base_tilt"] if "base_tilt" in f.names else None,
         "base_tilt_se_deg": _opt(se.get("base_tilt")),
         "fitted": list(f.names), "kinematics": run.boom_in.kinematics,
         "poses": len(run.poses), "equations": f.n_equations,
         "rms_before_m": _opt(f.rms_before), "rms_after_m": _opt(f.rms_after),
         "condition": _opt(f.condition),
         "date": _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds"),
         "version": __version__, "file": run.files, "pose": _pose_entries(run)}
    if t["imu_offsets_se_deg"] is not None and None in t["imu_offsets_se_deg"]:
        t["imu_offsets_se_deg"] = None
    return {k: val for k, val in t.items() if val is not None}


#: [calibration] keys of the out-of-plane mounting: parameter kind -> (segment IMUs, TCP IMU)
TILT_KEYS = {"roll": ("imu_roll_deg", "tcp_imu_roll_deg"),
             "yaw": ("imu_yaw_deg", "tcp_imu_yaw_deg"),
             "bias_n": ("accel_bias_n", "tcp_accel_bias_n")}


def _tilt_table(f, N: int) -> dict:
    """The roll, yaw (and bias_n) entries of [calibration]: every segment IMU's value used when
    any was fitted (standard errors when all were), the TCP IMU's when fitted; the number of
    still poses and slews they were fitted on."""
    t = {}
    for kind, (seg_key, tcp_key) in TILT_KEYS.items():
        se_of = (lambda k: k.replace("_deg", "_se_deg")) if kind != "bias_n" else (
            lambda k: k + "_se")
        names = [f"{kind}{i}" for i in range(1, N + 1)]
        if any(n in f.names for n in names):
            t[seg_key] = [f.values[n] for n in names]
            t[se_of(seg_key)] = ([_opt(f.se[n]) for n in names]
                                 if all(n in f.names for n in names) else None)
            if t[se_of(seg_key)] is not None and None in t[se_of(seg_key)]:
                t[se_of(seg_key)] = None
        if f"tcp_{kind}" in f.names:
            t[tcp_key], t[se_of(tcp_key)] = f.values[f"tcp_{kind}"], _opt(f.se[f"tcp_{kind}"])
    if f.tilt:
        t["tilt_poses"] = max(i["poses"] for i in f.tilt.values())
        t["tilt_slews"] = max(i["slews"] for i in f.tilt.values())
    return t


def _pose_entries(run: CalibrationRun) -> list[dict]:
    out = []
    for k, p in enumerate(run.poses):
        r, r0 = run.fit.residuals[k], run.fit.residuals_before[k]
        e = {"log": Path(p.log).name, "t_start": p.t_start, "t_end": p.t_end,
             "theta_deg": [float(np.degrees(a)) for a in run.theta[k]], "y_ref_m": p.y_ref,
             "x_ref_m": p.x_ref, "residual_y_m": float(r[0]),
             "residual_x_m": _opt(float(r[1])), "residual_tcp_m": _opt(float(r[2])),
             "residual_y_before_m": float(r0[0])}
        out.append({k2: val for k2, val in e.items() if val is not None})
    return out
