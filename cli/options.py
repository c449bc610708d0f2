"""The options every command that reads a log shares: boom file, units, time window, sensor check.

``add_log_options(p)`` adds them to a subcommand's parser; ``read_options(args)`` turns the
parsed values into the keywords of ``tcpest.io.read_log``; ``read_log_args(args, path, boom)``
reads a log with them. Units have no default: not stated means the checks judge the data
(docs/formats.md#units-and-plausibility-checks). ``add_slew_option(p)`` / ``slew_option(args)``:
``--slew`` of every command that runs pipelines (docs/slewing.md). ``help_from_registry(p,
fill)``: help texts that name pipelines, from the registry when the help is printed.
"""
from __future__ import annotations

BOOM_HELP = "boom file (TOML) with the geometry and the ROS 2 topic/axis mapping; default: the shipped synthetic boom"


def add_log_options(p, *, boom_help: str = BOOM_HELP, units: bool = True, window: bool = True,
                    check: bool = True, boom_required: bool = False) -> None:
    """Add --boom (a required option with ``boom_required``) and (unless switched off)
    --accel-units/--gyro-units, --start/--end and --sensor-check to the parser ``p``."""
    p.add_argument("--boom", metavar="FILE", help=boom_help, required=boom_required)
    if units:
        p.add_argument("--accel-units", choices=["m/s^2", "g"], default=None,
                       help="units of the recorded accelerations; not stated: judged from the "
                            "data (values near 1 are refused as g)")
        p.add_argument("--gyro-units", choices=["rad/s", "deg/s"], default=None,
                       help="units of the recorded angular rates; not stated: judged from the "
                            "data (gyro vs accelerometer consistency, then magnitude)")
    if window:
        p.add_argument("--start", metavar="S", default=None, type=_time,
                       help="use the log from this time on (log time in s, inclusive; +S: S "
                            "seconds after the first sample)")
        p.add_argument("--end", metavar="S", default=None, type=_time,
                       help="use the log up to this time (log time in s, exclusive; +S: S "
                            "seconds after the first sample)")
    if check:
        p.add_argument("--sensor-check", choices=["error", "warn"], default="error",
                       help="clear sensor-configuration findings (deg/s gyros, flipped signs, "
                            "swapped axes) stop the command (error, default) or only warn "
                            "(docs/sensor-check.md)")


def _time(text: str):
    """--start/--end value: a number (log time) or +NUMBER (from the first sample)."""
    import argparse
    t = text.strip()
    try:
        float(t[1:] if t.startswith("+") else t)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a time in seconds (e.g. 12.5 or "
                                         "+30)") from None
    return t if t.startswith("+") else float(t)


def read_options(args) -> dict:
    """The ``read_log`` keywords of the parsed options (those the parser has)."""
    out = {}
    for opt, kw in (("accel_units", "accel_units"), ("gyro_units", "gyro_units"),
                    ("start", "start"), ("end", "end"), ("sensor_check", "sensor_check")):
        if hasattr(args, opt):
            out[kw] = getattr(args, opt)
    return out


def read_log_args(args, path, boom=None):
    """``tcpest.io.read_log(path, boom, **read_options(args))``."""
    from tcpest.io import read_log
    return read_log(path, boom, **read_options(args))


# ---------------------------------------------------------------------- reference instrument
def add_reference_options(p, *, many: bool = False) -> None:
    """Add --reference, --time-offset and --max-offset (docs/field.md) to the parser ``p``.

    ``many``: the command takes several logs, so --reference names a folder (or, alone, means
    <log stem>.ref.csv beside each log) instead of one file.
    """
    if many:
        p.add_argument("--reference", metavar="DIR", nargs="?", const="", default=None,
                       help="evaluate every log against its reference file <log stem>.ref.csv, "
                            "beside the log (option alone; put it after the logs) or in DIR; a "
                            "log without one runs without (docs/field.md)")
    else:
        p.add_argument("--reference", metavar="FILE", default=None,
                       help="reference file of a separate instrument (CSV t, y_tcp[, x_tcp], "
                            "its own clock): the errors are taken at its sample times "
                            "(docs/field.md)")
    p.add_argument("--time-offset", metavar="auto|S", default=None, type=_time_offset,
                   help="clock offset of the reference, t_log = t_ref + S (s); auto (default): "
                        "found by correlating the reference with a lag-free height estimate")
    p.add_argument("--max-offset", metavar="S", default=None, type=_max_offset,
                   help="search range of --time-offset auto in s, +- around 0 (default 30)")


def _time_offset(text: str):
    import argparse

    from tcpest.errors import UsageError
    from tcpest.evaluate.reference import parse_time_offset
    try:
        v = parse_time_offset(text)
    except UsageError:
        raise argparse.ArgumentTypeError(f"{text!r} is neither 'auto' nor a number of seconds "
                                         "(e.g. auto, 2.35 or -0.8)") from None
    return "auto" if v is None else v


def _max_offset(text: str):
    import argparse

    from tcpest.errors import UsageError
    from tcpest.evaluate.reference import check_max_offset
    try:
        return check_max_offset(text)
    except UsageError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a number of seconds > 0 (e.g. "
                                         "30)") from None


def reference_options(args) -> dict:
    """The alignment keywords of ``run_pipelines`` / ``align_log`` (time_offset, max_offset);
    UsageError when --time-offset or --max-offset is given without --reference."""
    from tcpest.errors import UsageError
    from tcpest.evaluate.align import MAX_OFFSET
    ref = getattr(args, "reference", None)
    for opt in ("time_offset", "max_offset"):
        if getattr(args, opt, None) is not None and ref is None:
            raise UsageError(f"--{opt.replace('_', '-')} needs --reference (it sets how the "
                             "reference file's clock is aligned)")
    offset, search = getattr(args, "time_offset", None), getattr(args, "max_offset", None)
    return {"time_offset": "auto" if offset is None else offset,
            "max_offset": MAX_OFFSET if search is None else search}


# ----------------------------------------------------------------------------------- slewing
SLEW_HELP = ("slewing compensation before every pipeline: auto (default: where the slew rate "
             "from the in-plane gyro axes or a slew channel rises above its noise), on (every "
             "sample; refused without a slew-rate source) or off (docs/slewing.md)")


def add_slew_option(p, default: str | None = "auto", help: str = SLEW_HELP) -> None:
    """Add --slew auto|on|off to the parser ``p`` (``default`` None: not given)."""
    p.add_argument("--slew", choices=["auto", "on", "off"], default=default, help=help)


def slew_option(args) -> dict:
    """The ``slew`` keyword of ``run_pipelines`` / ``compensate_slew`` ({} without --slew)."""
    return {"slew": args.slew} if getattr(args, "slew", None) is not None else {}


def help_from_registry(p, fill) -> None:
    """Let ``fill(PIPELINES)`` set the texts of parser ``p`` that name pipelines just before its
    help is printed (the registry, tcpest.estimate.pipelines, loads numba, which building the
    command line must not)."""
    format_help = p.format_help

    def formatted():
        from tcpest.estimate.pipelines import PIPELINES
        fill(PIPELINES)
        return format_help()
    p.format_help = formatted
