"""One fixed colour per pipeline name, the same in every figure and page (no matplotlib here).

The eight pipelines of the registry have their own colours: the Okabe-Ito palette without black
and yellow (colour-blind safe), plus Tol's wine and indigo. They are assigned so that the
pipelines whose curves lie on top of each other differ most: observer, cf and cf3 (orange, sky
blue, wine), ekf and ekf_rts (vermillion, blue), accel and accel_lp (bluish green, indigo); under
normal vision and simulated protanopia, deuteranopia and tritanopia (Machado et al. 2009) these
pairs are at least 30 CIEDE2000 apart and any two default pipelines or the truth at least 10
(tests/report/test_figures.py). Two spare colours go, in registry order, to pipelines added to
the registry without an entry here, so ten pipelines stay apart (smallest CIE76 distance
between any two of the ten and black: 26). A name outside the registry (a run folder of
another version) gets one of six extra colours by a stable hash of the name, each at least 22
from the ten and black: always the same colour, never one of the registry's, but possibly
shared with another outsider. Black is the truth.
"""
from __future__ import annotations

import zlib

from tcpest.estimate.pipelines import PIPELINES

TRUTH_COLOR = "#000000"
PIPELINE_COLORS = {
    "accel": "#009E73",         # bluish green
    "accel_lp": "#332288",      # indigo
    "observer": "#E69F00",      # orange
    "cf": "#56B4E9",            # sky blue
    "cf3": "#882255",           # wine
    "ekf_attitude": "#CC79A7",  # reddish purple
    "ekf": "#D55E00",           # vermillion
    "ekf_rts": "#0072B2",       # blue
}
#: For registry pipelines without an entry above, in registry order.
SPARE_COLORS = ("#999933", "#777777")  # olive, grey
#: For names outside the registry, chosen by a hash of the name.
EXTRA_COLORS = ("#A6761D", "#E7298A", "#66A61E", "#8B0000", "#00CED1", "#8B4513")


def pipeline_color(name: str) -> str:
    """The colour (``#RRGGBB``) of pipeline ``name`` in every figure and page."""
    if name in PIPELINE_COLORS:
        return PIPELINE_COLORS[name]
    unassigned = [p for p in PIPELINES if p not in PIPELINE_COLORS]
    if name in unassigned and unassigned.index(name) < len(SPARE_COLORS):
        return SPARE_COLORS[unassigned.index(name)]
    return EXTRA_COLORS[zlib.crc32(name.encode("utf-8")) % len(EXTRA_COLORS)]

#: Colours a rendered figure keeps exactly (its PNG palette): every colour above, the truth, white.
EXACT_COLORS = (TRUTH_COLOR, "#FFFFFF", *PIPELINE_COLORS.values(), *SPARE_COLORS, *EXTRA_COLORS)
