#!/bin/sh
# Regenerate the paper's simulator figures (Fig. 4, 15, 17 and a hydraulic Fig. 15) into
# reports/paper/*.png plus reports/paper/README.md with the measured peak-to-peak amplitudes.
# Fresh simulations of the default boom (about a minute of CPU). Run from anywhere:
#   sh reports/make_paper_figures.sh            (extra arguments go to the module, e.g. --no-hydraulic)
set -e
cd "$(dirname "$0")/.."
PYTHON=${PYTHON:-python}
exec "$PYTHON" -m tcpest.report.paper_figures --out reports/paper --force "$@"
