"""Field-like sample recordings from simulated ones (called by make_field_samples.sh).

python make_field_samples.py SIM_LOG.csv OUT_LOG --offset S --seed N [--ros2 BOOM]

Writes OUT_LOG: the simulated log without its truth columns (a field log has none), as CSV,
tcpest JSON MCAP, or with --ros2 a rosbag2 folder (metadata.yaml + one ROS 2 MCAP part); and
beside it its reference file <OUT_LOG stem>.ref.csv (the name `--reference` alone and `tcpest
batch` expect, tcpest.io.reference.reference_path): the reference instrument, on its own clock
(t_log = t_ref + S), at 20 Hz from its own start, with 4 mm white noise on y_tcp and x_tcp, and
dropouts (2 % of the samples, and one outage of 4 s).
"""
import argparse
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np
import pandas as pd

from tcpest.io.reference import reference_path

REF_FS, REF_NOISE_M, DROP_FRACTION, OUTAGE_S = 20.0, 0.004, 0.02, 4.0

METADATA = """rosbag2_bagfile_information:
  version: 8
  storage_identifier: mcap
  duration:
    nanoseconds: {dur}
  starting_time:
    nanoseconds_since_epoch: {start}
  message_count: {count}
  topics_with_message_count: []
  compression_format: ""
  compression_mode: ""
  relative_file_paths:
    - {part}
  files:
    - path: {part}
      starting_time:
        nanoseconds_since_epoch: {start}
      duration:
        nanoseconds: {dur}
      message_count: {count}
"""


def reference(sim: pd.DataFrame, offset: float, rng) -> pd.DataFrame:
    """The reference instrument's samples: its own clock and rate, noise, dropouts."""
    t_log = sim["t"].to_numpy()
    t_ref = np.arange(t_log[0] - offset - 0.37, t_log[-1] - offset, 1.0 / REF_FS)  # own start
    y = np.interp(t_ref + offset, t_log, sim["true_y_tcp"].to_numpy())
    x = np.interp(t_ref + offset, t_log, sim["true_x_tcp"].to_numpy())
    keep = rng.random(t_ref.size) >= DROP_FRACTION
    a = rng.uniform(0.3, 0.7) * t_ref[-1]
    keep &= ~((t_ref >= a) & (t_ref < a + OUTAGE_S))
    return pd.DataFrame({"t": np.round(t_ref[keep], 3),
                         "y_tcp": np.round(y[keep] + rng.normal(0, REF_NOISE_M, keep.sum()), 4),
                         "x_tcp": np.round(x[keep] + rng.normal(0, REF_NOISE_M, keep.sum()), 4)})


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("sim")
    ap.add_argument("out")
    ap.add_argument("--offset", type=float, required=True)
    ap.add_argument("--seed", type=int, required=True)
    ap.add_argument("--ros2", metavar="BOOM")
    a = ap.parse_args()
    sim = pd.read_csv(a.sim)
    ref = reference_path(a.out)  # <log stem>.ref.csv beside the log
    reference(sim, a.offset, np.random.default_rng(a.seed)).to_csv(ref, index=False)
    field = sim[[c for c in sim.columns if not c.startswith("true_")]]
    tcpest = [str(Path(sys.executable).with_name("tcpest"))]
    with tempfile.TemporaryDirectory() as tmp:
        plain = Path(tmp) / "log.csv"
        field.to_csv(plain, index=False, float_format="%.7g")
        out = Path(a.out)
        if a.ros2 is None:
            subprocess.run(tcpest + ["convert", str(plain), str(out), "--batch", "10", "--force"],
                           check=True)
            return 0
        out.mkdir(exist_ok=True)
        for old in out.iterdir():
            old.unlink()
        part = f"{out.name}_0.mcap"  # rosbag2 names its parts <folder>_<index>.mcap
        subprocess.run(tcpest + ["convert", str(plain), str(out / part), "--to", "ros2",
                                 "--boom", a.ros2, "--force"], check=True)
        (out / ".tcpest-files").unlink(missing_ok=True)  # a recorded bag has none
        n_topics = sum(1 for c in field.columns if c.endswith("_omega"))
        t = field["t"].to_numpy()
        (out / "metadata.yaml").write_text(METADATA.format(
            dur=int(round((t[-1] - t[0]) * 1e9)), start=int(round(t[0] * 1e9)),
            count=n_topics * t.size, part=part))
    return 0


if __name__ == "__main__":
    sys.exit(main())
