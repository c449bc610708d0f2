"""The one exception family of tcpest.

The library raises these with messages a user can act on (file, problem, what to do); only the
CLI turns them into exit codes (see ``tcpest_cli.main``). Everything else is an internal error.
"""


class TcpestError(Exception):
    """Base class: unusable input or bad usage. CLI exit code 2."""

    exit_code = 2


class InputError(TcpestError):
    """A log file that is missing, empty, of an unknown format or with unusable content."""


class ConfigError(TcpestError):
    """A boom file or parameter file with a missing key, wrong type or implausible value."""


class UsageError(TcpestError):
    """Arguments that do not fit together (e.g. a pipeline name that does not exist)."""


class OutputExistsError(TcpestError):
    """An output that already exists and would be overwritten without ``--force``."""


class OutputError(TcpestError):
    """An output that cannot be written (missing permissions, a parent that is a file, ...)."""


class EstimatorError(TcpestError):
    """Estimator parameters that cannot work (e.g. observer gains with unstable error dynamics)."""
