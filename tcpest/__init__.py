"""tcpest: offline estimation of the tool-center-point height of a flexible concrete-pump boom.

Data flow: reader (``tcpest.io``) -> :class:`~tcpest.log.SensorLog` -> pipelines
(``tcpest.estimate``) -> results -> metrics (``tcpest.evaluate``) -> report (``tcpest.report``).
"""
__version__ = "0.1.0"

from tcpest.errors import TcpestError  # noqa: F401
