"""``tcpest info``: what a log (or any MCAP file) holds."""
from __future__ import annotations

HELP = "show what a log or MCAP file holds (format, duration, channels, gaps, NaN, truth, sensor check)"
DESCRIPTION = (
    "Show format, duration, channels/topics with message counts and rates, detected roles, gaps, "
    "NaN counts, whether ground truth is present and the sensor-configuration check per IMU "
    "(gyro vs accelerometer: units, signs, axes; docs/sensor-check.md). Never refuses a log for "
    "its sensor check: it reports. Works on any MCAP file (for files without IMU data it lists "
    "topics, schemas and message counts per channel), on rosbag2 folders (lists the parts) and "
    "on CAN and MDF4 recordings (ids, messages and signals of the boom file's database, which "
    "the boom file maps, rates, jitter, lost frames, gaps, error and remote frames).")


def add_arguments(p):
    from tcpest_cli.options import add_log_options
    p.add_argument("log", metavar="LOG", help="CSV or MCAP file, a rosbag2 folder, or a CAN "
                                              "(BLF, ASC, candump, TRC) or MDF4 recording")
    p.add_argument("--json", action="store_true", help="print the description as JSON")
    p.add_argument("--quiet", "-q", action="store_true",
                   help="print only the description as JSON (as --json), for scripts; warnings "
                        "and errors still go to stderr")
    add_log_options(p, check=False)


def _fmt_rate(r):
    return "-" if r is None else f"{r:.4g} Hz"


def format_text(d: dict) -> str:
    """Human-readable form of :func:`tcpest.io.describe` output."""
    lines = [f"file:       {d['file']} ({d['size_bytes']} bytes)", f"format:     {d['format']}"]
    bag = d.get("rosbag2")
    if bag:
        lines.append(f"parts:      {len(bag['parts'])} MCAP file(s), in {bag['order']} order")
        for part in bag["parts"]:
            span = ("-" if part["start_ns"] is None else
                    f"{part['start_ns'] * 1e-9:.3f} .. {part['end_ns'] * 1e-9:.3f} s")
            lines.append(f"  {part['file']}: {part['messages']} messages, {span}"
                         + ("" if part["complete"] else " (DAMAGED)"))
    mc = d.get("mcap")
    if mc:
        state = "complete" if mc["complete"] else "DAMAGED (see warnings)"
        lines.append(f"mcap:       profile {mc['profile'] or '-'!s}, library {mc['library'] or '-'!s}, "
                     f"{mc['message_count']} messages, {mc['chunks']} chunks, {state}")
    lines += format_bus(d)
    log = d.get("log")
    if log:
        lines.append(f"duration:   {log['duration_s']:.3f} s ({log['t_start']:.6g} .. {log['t_end']:.6g}),"
                     f" {log['samples']} samples at {log['rate_hz']:.6g} Hz (dt {log['dt_s']:.6g} s)")
        tcp = "TCP IMU" + (" with gyro" if log["tcp_omega"] else "") if log["tcp"] else "no TCP IMU"
        lines.append(f"segments:   {log['segments']} segment IMUs, {tcp}")
        lines.append(f"3-axis:     {format_axes3(log)}")
        for role, src in log["roles"].items():
            lines.append(f"  {role:6s} <- {src if isinstance(src, str) else ', '.join(src)}")
        lines.append("truth:      " + (", ".join(log["truth_columns"]) if log["truth_columns"] else "no"))
        if log["extra_columns"]:
            lines.append("extra:      " + ", ".join(log["extra_columns"]))
        if log["gap_count"]:
            g = ", ".join(f"{x['t_before']:.3f}..{x['t_after']:.3f} s" for x in log["gaps"][:5])
            more = " ..." if log["gap_count"] > 5 else ""
            lines.append(f"gaps:       {log['gap_count']} ({log['gap_total_s']:.3f} s in total): {g}{more}")
        else:
            lines.append("gaps:       none")
        nan = log["nan_counts"]
        lines.append("NaN/inf:    " + (", ".join(f"{k} {v}" for k, v in nan.items()) if nan else "none"))
        lines.append(f"time base:  {log['time_base']}")
        win = log.get("window")
        if win:
            lines.append(f"window:     {win['t_first']:.6g} .. {win['t_last']:.6g} s, {win['samples']} of "
                         f"{win['log_samples']} samples (log {win['log_t_first']:.6g} .. "
                         f"{win['log_t_last']:.6g} s)")
        lines += format_sensor_check(log.get("sensor_check") or [])
        lines += [f"  slewing: {f['message']}" for f in (log.get("slew_check") or {}).get(
            "findings", []) if f["level"] == "note"]
        if log["format"] == "csv":
            lines.append(f"columns:    {', '.join(k for k in log['ranges'])}")
    if mc:
        lines.append("channels:")
        w = max([len(c["topic"]) for c in mc["channels"]] + [5])
        schemas = [f"{c['schema'] or '(none)'} [{c['schema_encoding'] or '-'}]" for c in mc["channels"]]
        ws = max([len(x) for x in schemas] + [6])
        we = max([len(c["message_encoding"]) for c in mc["channels"]] + [8])
        lines.append(f"  {'id':>4}  {'topic':{w}s}  {'schema':{ws}s}  {'encoding':{we}s}  "
                     f"{'messages':>9}  rate")
        for c, sch in zip(mc["channels"], schemas):
            lines.append(f"  {c['id']:>4}  {c['topic']:{w}s}  {sch:{ws}s}  {c['message_encoding']:{we}s}  "
                         f"{c['messages']:>9}  {_fmt_rate(c['rate_hz'])}")
        if not mc["channels"]:
            lines.append("  (none)")
        if mc["attachments"]:
            lines.append("attachments: " + ", ".join(f"{a['name']} ({a['media_type']}, {a['bytes']} B)"
                                                     for a in mc["attachments"]))
        if mc["metadata"]:
            lines.append("metadata:   " + ", ".join(m["name"] for m in mc["metadata"]))
    if d.get("warnings"):
        lines.append("warnings:")
        lines += [f"  - {w}" for w in d["warnings"]]
    return "\n".join(lines)


def format_axes3(log: dict) -> str:
    """Whether the IMUs carry their out-of-plane axes, and the log a slew channel."""
    ax = log.get("axes3") or {}
    seg, tcp = ax.get("segments") or [], ax.get("tcp") or []
    text = (f"yes, segment IMUs: {', '.join(seg)}" if seg else "no (planar segment IMUs)")
    if log.get("tcp"):
        text += f"; TCP IMU: {', '.join(tcp) if tcp else 'planar'}"
    if log.get("slew_channels"):
        text += f"; slew channel: {', '.join(log['slew_channels'])}"
    return text


def format_bus(d: dict) -> list[str]:
    """Lines of a CAN recording's id table or an MDF file's groups (tcpest.io.describe)."""
    lines = []
    mdf = d.get("mdf")
    if mdf:
        lines.append(f"mdf:        version {mdf['version']}, start time {mdf['start_time']:.6f} s "
                     f"(Unix), {len(mdf['groups'])} channel group(s)"
                     + "".join(f", {n} {k} group(s)" for k, n in mdf["bus_groups"].items()))
        for g in mdf["groups"]:
            names = ", ".join(f"{c['name']} [{c['unit'] or '-'}]" for c in g["channels"])
            more = f" (+{g['channel_count'] - len(g['channels'])})" if g["channel_count"] > len(g["channels"]) else ""
            lines.append(f"  group {g['group']:<3} {g['records']:>8} records  {_fmt_rate(g['rate_hz']):>10}  "
                         f"{names}{more}")
    bus = d.get("can") or (mdf or {}).get("bus")
    if not bus:
        return lines
    state = "complete" if bus["complete"] else "DAMAGED (see warnings)"
    lines.append(f"bus:        {bus['data_frames']} data frames, {len(bus['ids'])} ids, "
                 f"{bus['error_frames']} error frames, {bus['remote_frames']} remote frames, "
                 f"{bus['fd_frames']} CAN FD frames, {state}")
    if bus.get("databases"):
        lines.append(f"databases:  {', '.join(bus['databases'])}"
                     + (f" ({bus['database_error']})" if bus.get("database_error") else ""))
    lines.append(f"  {'id':11s} {'message':14s} {'node':6s} {'frames':>8}  {'rate':>10}  "
                 f"{'jitter':>9}  {'lost':>5}  {'gaps':>4}  signals (-> mapped to)")
    for r in bus["ids"]:
        jit = "-" if r["max_jitter_s"] is None else f"{r['max_jitter_s'] * 1e3:.3g} ms"
        sig = ", ".join(f"{s} -> {r['mapped'][s]}" if s in r["mapped"] else s for s in r["signals"])
        extra = "".join(f", {r[k]} {k}" for k in ("remote", "fd") if r[k])
        lines.append(f"  {r['id']:11s} {r['message'] or '(unknown)':14s} {r['node'] or '-':6s} "
                     f"{r['frames']:>8}  {_fmt_rate(r['rate_hz']):>10}  {jit:>9}  "
                     f"{r['lost_frames']:>5}  {r['gaps']:>4}  {sig or '-'}{extra}")
    return lines


def format_sensor_check(checks: list) -> list[str]:
    """Lines of the per-IMU sensor check (tcpest.io.sensor_check) for the text output."""
    if not checks:
        return ["sensor check: no IMU with a gyro"]
    out = ["sensor check (gyro vs accelerometer inclination, docs/sensor-check.md):"]
    for c in checks:
        gain = "-" if c["gain"] is None else f"{c['gain']:.3g}"
        coh = "-" if c["coherence"] is None else f"{c['coherence']:.2f}"
        band = c["band_name"] or "-"
        incl = "-" if c["inclination_deg"] is None else f"{c['inclination_deg']:.1f} deg"
        out.append(f"  {c['imu']:5s} {c['verdict'].upper():10s} gain {gain:>7s}  coherence {coh:>4s}  "
                   f"band {band:11s} inclination {incl}")
        if c["verdict"] != "ok" and c["message"]:
            out.append(f"        {c['message']}")
    return out


def run(args) -> int:
    import json
    import sys

    from tcpest.boom import load_boom
    from tcpest.io import describe

    from tcpest.jsonsafe import json_safe
    from tcpest_cli.options import read_options

    boom = load_boom(args.boom) if args.boom else None
    d = describe(args.log, boom, **read_options(args))
    for w in d.get("warnings", []):
        print(f"tcpest: warning: {w}", file=sys.stderr)
    if args.json or args.quiet:
        print(json.dumps(json_safe(d), indent=2, default=str))
    else:
        print(format_text(d))
    return 0
