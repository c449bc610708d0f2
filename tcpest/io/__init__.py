"""File formats: readers produce a SensorLog, writers take one. No estimator code here.

``read_log`` (CSV, tcpest JSON MCAP, ROS 2 Imu MCAP; sniffed by content), ``write_log`` (.csv,
.mcap), ``describe`` (``tcpest info``). See docs/formats.md.
"""
from tcpest.io.describe import describe
from tcpest.io.reader import IngestWarning, read_log, sniff_format, write_log

__all__ = ["read_log", "write_log", "describe", "sniff_format", "IngestWarning"]
