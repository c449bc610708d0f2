#!/bin/sh
# Regenerate the bundled sample logs (deterministic: fixed seeds). Run from the repository root:
#   sh sample_logs/make_samples.sh
# Paper pose 1 and 2, 120 s at 100 Hz, pumping from t = 0, active damping (eq. 19) on, realistic
# MEMS sensor noise and biases, compliant joints; CSV and MCAP hold the same samples.
# --extra basic adds the joint angles phi{i} (rad), strain gauges strain{i} (root curvature,
# 1/m) and the pumping force F_d (N) to the IMUs and the truth; about 9 MB for all four files.
set -e
for pose in 1 2; do
  for ext in csv mcap; do
    tcpest simulate "paper-pose$pose" --duration 120 --control damping --seed "$pose" \
      --sensors realistic --extra basic --compact --force --quiet --out "sample_logs/pose$pose.$ext"
  done
done
ls -l sample_logs/pose1.csv sample_logs/pose1.mcap sample_logs/pose2.csv sample_logs/pose2.mcap
