#!/bin/sh
# Regenerate the field-like sample recordings (deterministic: fixed seeds). Run from the
# repository root with the tcpest environment active:
#   sh sample_logs/make_field_samples.sh
# The machine: the shipped synthetic boom with its IMUs off mid-segment (imu_positions
# 0.5 / 0.75 / 0.5 / 0.8), IMUs mounted with TRUE offsets of 0.35, -0.25, 0.30, -0.20 deg
# (TCP IMU 0.15 deg) and a TRUE base height of 4.06 m; realistic MEMS noise and gyro biases,
# accelerometer biases of 0.002 m/s^2. These true values are written here and in
# docs/calibration.md only: sample_logs/field/boom.toml, the file a user starts from, has the
# nominal base height 4.0 m and no offsets.
#   field/still.mcap  + field/still.ref.csv : calibration tour, 8 still poses (no pumping)
#   field/pump/       + field/pump.ref.csv  : 120 s of pumping in one pose (rosbag2 folder)
# The logs have no truth columns; the references (named <log stem>.ref.csv, beside the log) run
# on their own clocks (still.ref.csv: t_log = t_ref - 12.5 s, pump.ref.csv: - 8.25 s), at 20 Hz,
# with 4 mm noise and dropouts.
set -e
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
sed -e 's/^base_height = 4.0 /base_height = 4.06/' \
    -e 's/^imu_positions = .*/imu_positions = [0.5, 0.75, 0.5, 0.8]/' \
    tcpest/data/default_boom.toml > "$tmp/machine.toml"
cat >> "$tmp/machine.toml" <<'TOML'

[sim.sensors]
noise_f = 0.02
noise_omega = 0.002
gyro_bias = 0.005
accel_bias = 0.002
tcp_accel_bias = 0.002
noise_strain = 2e-6
mounting_offsets_deg = [0.35, -0.25, 0.30, -0.20]
tcp_mounting_offset_deg = 0.15
TOML
tcpest simulate still-poses --boom "$tmp/machine.toml" --seed 21 --extra none --quiet \
  --force --out "$tmp/still.csv"
tcpest simulate pose --pose 40,-35,-20,-10 --duration 120 --control damping --seed 22 \
  --boom "$tmp/machine.toml" --extra none --quiet --force --out "$tmp/pump.csv"
python sample_logs/make_field_samples.py "$tmp/still.csv" sample_logs/field/still.mcap \
  --offset -12.5 --seed 31
python sample_logs/make_field_samples.py "$tmp/pump.csv" sample_logs/field/pump \
  --offset -8.25 --seed 32 --ros2 sample_logs/field/boom.toml
du -sh sample_logs/field/*
