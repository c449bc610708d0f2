"""One fixed colour per pipeline name, the same in every figure and page (no matplotlib here).

The eight pipelines of the registry declare their own colours (``Pipeline.color``): the
Okabe-Ito palette without black and yellow (colour-blind safe), plus Tol's wine and indigo. They
are assigned so that the pipelines whose curves lie on top of each other differ most: observer,
cf and cf3 (orange, sky blue, wine), ekf and ekf_rts (vermillion, blue), accel and accel_lp
(bluish green, indigo); under normal vision and simulated protanopia, deuteranopia and
tritanopia (Machado et al. 2009) these pairs are at least 30 CIEDE2000 apart and any two
default pipelines or the truth at least 10 (tests/report/test_figures.py). Two spare colours go,
in registry order, to pipelines in the registry that declare none, so ten pipelines stay apart
(smallest CIE76 distance between any two of the ten and black: 26). A name outside the registry
(a run folder of another version) gets one of six extra colours by a stable hash of the name,
each at least 22 from the ten and black: always the same colour, never one of the registry's,
but possibly shared with another outsider. Black is the truth.
"""
from __future__ import annotations

import zlib

from tcpest.estimate.pipelines import PIPELINES

TRUTH_COLOR = "#000000"
#: For registry pipelines that declare no colour, in registry order.
SPARE_COLORS = ("#999933", "#777777")  # olive, grey
#: For names outside the registry, chosen by a hash of the name.
EXTRA_COLORS = ("#A6761D", "#E7298A", "#66A61E", "#8B0000", "#00CED1", "#8B4513")


def pipeline_color(name: str) -> str:
    """The colour (``#RRGGBB``) of pipeline ``name`` in every figure and page."""
    if name in PIPELINES and PIPELINES[name].color:
        return PIPELINES[name].color
    unassigned = [n for n, p in PIPELINES.items() if not p.color]
    if name in unassigned and unassigned.index(name) < len(SPARE_COLORS):
        return SPARE_COLORS[unassigned.index(name)]
    return EXTRA_COLORS[zlib.crc32(name.encode("utf-8")) % len(EXTRA_COLORS)]

#: Colours a rendered figure keeps exactly (its PNG palette): the declared pipelines' and every
#: colour above, the truth, white.
EXACT_COLORS = (TRUTH_COLOR, "#FFFFFF", *(p.color for p in PIPELINES.values() if p.color),
                *SPARE_COLORS, *EXTRA_COLORS)
