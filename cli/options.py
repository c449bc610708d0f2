"""The options every command that reads a log shares: boom file, units, time window, sensor check.

``add_log_options(p)`` adds them to a subcommand's parser; ``read_options(args)`` turns the
parsed values into the keywords of ``tcpest.io.read_log``; ``read_log_args(args, path, boom)``
reads a log with them. Units have no default: not stated means the checks judge the data
(docs/formats.md#units-and-plausibility-checks).
"""
from __future__ import annotations

BOOM_HELP = "boom file (TOML) with the geometry and the ROS 2 topic/axis mapping; default: the shipped synthetic boom"


def add_log_options(p, *, boom_help: str = BOOM_HELP, units: bool = True, window: bool = True,
                    check: bool = True) -> None:
    """Add --boom and (unless switched off) --accel-units/--gyro-units, --start/--end and
    --sensor-check to the parser ``p``."""
    p.add_argument("--boom", metavar="FILE", help=boom_help)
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
