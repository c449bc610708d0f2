#!/bin/sh
# Regenerate the paper's simulator figures (Fig. 4, 15, 17 and a hydraulic Fig. 15) into
# reports/paper/*.png plus reports/paper/README.md with the measured peak-to-peak amplitudes.
# Fresh simulations of the default boom (about a minute of CPU). Run from anywhere:
#   sh reports/make_paper_figures.sh            (extra arguments go to the command, e.g. --no-hydraulic)
# = tcpest paper-figures --out reports/paper --force
set -e
cd "$(dirname "$0")/.."
PYTHON=${PYTHON:-python}
exec "$PYTHON" -m tcpest_cli paper-figures --out reports/paper --force "$@"
