"""File formats: readers produce a SensorLog, writers take one. No estimator code here.

``read_log`` (CSV, tcpest JSON MCAP, ROS 2 Imu MCAP, rosbag2 folders; sniffed by content),
``write_log`` (.csv, .mcap as tcpest JSON or ROS 2), ``describe`` (``tcpest info``),
``is_log_path`` / ``find_logs`` (what counts as one log). See docs/formats.md.
"""
from tcpest.io.describe import describe
from tcpest.io.reader import IngestWarning, find_logs, is_log_path, read_log, sniff_format, write_log

__all__ = ["read_log", "write_log", "describe", "sniff_format", "IngestWarning", "is_log_path",
           "find_logs"]
