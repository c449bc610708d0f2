#!/bin/sh
# Regenerate the bundled sample logs (deterministic: fixed seeds). Run from the repository root:
#   sh sample_logs/make_samples.sh
# Pose 1 and 2, 120 s at 100 Hz, pumping from t = 0, active damping (eq. 19) on, realistic
# MEMS sensor noise and biases, compliant joints; CSV and MCAP hold the same samples.
# Pose 2 is the paper's (scenario paper-pose2: 60, -60, -45, 45 deg). Pose 1 is the paper's
# sprawled, weak pose 1 (10, -10, -10, -10 deg) with joint 1 raised to 15 deg: on the synthetic
# default boom (joint 1 at 4.0 m, static sag about 1.7 m) the paper's own pose 1 hangs the TCP
# below the ground (about -0.2 m on average, down to -0.64 m while pumping); 15 deg lifts it to
# about 2.5 m with the same eigenfrequencies (0.335 vs 0.334 Hz with compliant joints).
# --extra basic adds the joint angles phi{i} (rad), strain gauges strain{i} (root curvature,
# 1/m) and the pumping force F_d (N) to the IMUs and the truth; about 9 MB for all four files.
# tcpest/data/pose1.csv, the log `tcpest run` uses without LOG, is a link to pose1.csv.
set -e
for pose in 1 2; do
  if [ "$pose" = 1 ]; then scenario="pose --pose 15,-10,-10,-10"; else scenario=paper-pose2; fi
  for ext in csv mcap; do
    # shellcheck disable=SC2086  # $scenario is a scenario and its options
    tcpest simulate $scenario --duration 120 --control damping --seed "$pose" \
      --sensors realistic --extra basic --compact --force --quiet --out "sample_logs/pose$pose.$ext"
  done
done
ls -l sample_logs/pose1.csv sample_logs/pose1.mcap sample_logs/pose2.csv sample_logs/pose2.mcap
