"""Entry point of the ``tcpest`` command.

One module per command (``tcpest_cli.cmd_<name>``) with ``HELP``, ``add_arguments(parser)`` and
``run(args) -> int``; command modules import the library lazily inside ``run`` so ``--help`` is
fast. Exit codes (README "Exit codes"): 0 success; 1 unexpected internal error; 2 bad usage or
unusable input (one line naming the file and the problem); 3 regression found (``tcpest regress``);
130 interrupted. ``--verbose`` adds the traceback; the exit code stays the same.
"""
from __future__ import annotations

import argparse
import sys
import traceback
import warnings

from tcpest_cli import (cmd_batch, cmd_calibrate, cmd_compare, cmd_convert, cmd_info,
                        cmd_paper_figures, cmd_regress, cmd_report, cmd_run, cmd_simulate,
                        cmd_tune)

#: command name -> module, in display order
COMMANDS = {
    "info": cmd_info,
    "convert": cmd_convert,
    "run": cmd_run,
    "simulate": cmd_simulate,
    "report": cmd_report,
    "compare": cmd_compare,
    "regress": cmd_regress,
    "batch": cmd_batch,
    "calibrate": cmd_calibrate,
    "tune": cmd_tune,
    "paper-figures": cmd_paper_figures,
}

EXIT_OK, EXIT_INTERNAL, EXIT_USAGE, EXIT_REGRESSION, EXIT_INTERRUPTED = 0, 1, 2, 3, 130


class _Parser(argparse.ArgumentParser):
    def error(self, message):  # argparse's usage errors: one line + exit 2
        self.exit(EXIT_USAGE, f"{self.prog}: error: {message} (see {self.prog} --help)\n")


def _showwarning(message, category, filename, lineno, file=None, line=None):
    print(f"tcpest: warning: {message}", file=sys.stderr)


def build_parser() -> argparse.ArgumentParser:
    from tcpest import __version__
    parser = _Parser(prog="tcpest", description="TCP-height estimation for flexible booms "
                                                "from recorded inertial sensor logs.")
    parser.add_argument("--version", action="version", version=f"tcpest {__version__}")
    parser.add_argument("--verbose", "-v", action="store_true", help="show tracebacks on errors")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)
    for name, mod in COMMANDS.items():
        p = sub.add_parser(name, help=mod.HELP, description=getattr(mod, "DESCRIPTION", mod.HELP))
        p.add_argument("--verbose", "-v", action="store_true", default=argparse.SUPPRESS,
                       help="show tracebacks on errors")
        mod.add_arguments(p)
        p.set_defaults(_module=mod)
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    if not getattr(args, "command", None):
        parser.print_help(sys.stderr)
        return EXIT_USAGE
    warnings.showwarning = _showwarning
    from tcpest.errors import TcpestError
    try:
        rc = args._module.run(args)
        return EXIT_OK if rc is None else int(rc)
    except TcpestError as exc:
        if args.verbose:
            traceback.print_exc()
        print(f"tcpest: error: {exc}", file=sys.stderr)
        return exc.exit_code
    except KeyboardInterrupt:
        print("tcpest: interrupted", file=sys.stderr)
        return EXIT_INTERRUPTED
    except BrokenPipeError:
        return EXIT_OK
    except Exception as exc:  # noqa: BLE001 - the one place internal errors become exit 1
        if args.verbose:
            traceback.print_exc()
        print(f"tcpest: internal error: {type(exc).__name__}: {exc} "
              "(rerun with --verbose for the traceback and report it)", file=sys.stderr)
        return EXIT_INTERNAL


if __name__ == "__main__":
    sys.exit(main())
