#!/bin/sh
# Regenerate the slewing sample (deterministic: fixed seed). Run from the repository root with
# the tcpest environment active:
#   sh sample_logs/make_slew_sample.sh
# The machine: sample_logs/slewing/boom.toml (the shipped synthetic boom, joint 1 1.2 m from the
# slewing axis, 3-axis IMUs mounted 1.5-3 deg out of the boom plane: the boom file's [[imu]]
# roll_deg / yaw_deg are the simulator's true mounting below), realistic MEMS noise and gyro
# biases, accelerometer biases of 0.01 m/s^2.
#   slewing/slew.mcap: 100 s at 50 Hz, one pose (30, -20, -15, -10 deg) held while pumping from
#   t = 0 (damping + PD control), three slews of 0.10, -0.15 and 0.20 rad/s (12 s holds, 3 s
#   ramps) from 25, 50 and 75 s; ROS 2 sensor_msgs/msg/Imu with all three axes (topics and
#   axes of the boom file) and the truth as the JSON channel /tcpest/truth. Under 2 MB.
set -e
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
cp sample_logs/slewing/boom.toml "$tmp/machine.toml"
cat >> "$tmp/machine.toml" <<'TOML'

[sim.sensors]
noise_f = 0.02
noise_omega = 0.002
gyro_bias = 0.005
accel_bias = 0.01
tcp_accel_bias = 0.01
noise_strain = 2e-6
mounting_roll_deg = [2.0, -1.5, 2.5, -3.0]
mounting_yaw_deg = [-1.5, 2.0, -2.5, 1.5]
tcp_mounting_roll_deg = 2.0
tcp_mounting_yaw_deg = -2.0
TOML
tcpest simulate pose --pose 30,-20,-15,-10 --duration 100 --fs 50 \
  --slew 25:0.1:12,50:-0.15:12,75:0.2:12 --boom "$tmp/machine.toml" --seed 41 --extra none \
  --compact --quiet --force --out "$tmp/slew.csv"
# the simulator's IMU axes as recorded: converted without a boom file (the shipped boom's
# topics and axes, those of slewing/boom.toml), so that no roll/yaw is applied on the way
tcpest convert "$tmp/slew.csv" sample_logs/slewing/slew.mcap --to ros2 --with-truth --quiet \
  --force
du -sh sample_logs/slewing/*
