"""Gross outliers in CMM section measurements: probe hits on debris, found before any fit.

Every measured point is interpolated by the section curve (paper section 3), so a point 0.05 mm
off the surface (a chip, a burr, dirt on the blade, a probe that slipped) bends the repaired
model by as much and never shows in the fit's residuals. It has to be found from the points
alone, each against its neighbours along the ordered section.

The test, for each point p of a section (ordered by :func:`bladerepair.section.order_points`;
split at its gaps by :func:`bladerepair.section.find_gaps` unless the file says the section is
intact: the gap finder's nose rule fires on an outlier at a small edge):

1. **Prediction without the point.** A cubic, in chord length, through 4 nearby points of the
   same gap-free stretch, p itself left out; the deviation is p's signed normal distance from
   that cubic (positive outside the material). The 4 points are the two before and the two after
   p when their spacing is regular; else (a join between a densely probed edge arc and a sparse
   side, a gap end) the first regular one of 1 + 3, 3 + 1, 0 + 4, 4 + 0 (the last two
   extrapolate). Regular: every step, per index step it spans, p's own two steps included, within
   :data:`SPACING_RATIO` of every other.
2. **Leave two out.** A clean point next to an outlier is pulled off its prediction by it (by 2/3
   of the outlier's size in the 2 + 2 window). So the prediction is repeated with each of the
   point's three nearest neighbours on either side left out as well; a variant that leaves out a
   neighbour deviating by more than ``ABSOLUTE_THRESHOLD`` and halves the point's deviation is
   judged by its own (wider) threshold, every other variant by the point's, and the point is a
   candidate only if every variant puts it beyond. Of the candidates, the strongest within 2
   points of each other is flagged.
3. **Clusters.** One outlier makes 3 suspects in a row (itself and the two neighbours it pulls;
   a suspect deviates by more than :data:`SUSPECT_FRACTION` of its threshold); two or three
   outliers within 2 points of each other make 4 or more. There every point is tested again
   against the nearest points that are not suspects, which clears a clean point caught between
   two outliers; two outliers next to each other still hide each other (measured below).
   A flagged point where the outline turns by more than :data:`CORNER_TURN` and which the line
   through its 2 neighbours on one side continues is a corner (a flat or sharp trailing edge),
   not an outlier (:func:`_corner`): on a NACA open trailing edge 9 of 11 sections' corners were
   flagged, now 1; the bench's planted outliers are found as before, to the point.
   A flagged point more than :data:`NOSE_DEVIATION` off its prediction where the outline turns
   outwards by more than :data:`NOSE_TURN` (at the point, or 1.5 times that over its two steps),
   with each adjacent section turning as sharply at the same place, is a nose resolved by one or
   two points (a CMM program stepping evenly round the section; the tip outside the local cubic,
   the points beside it inside), not debris (:func:`_repeated`): listed as unchecked instead.
   Measured on evenly stepped sections of the presets (70-200 points a section, 3 draws of 6
   sections each, 1 µm): 237 clean points flagged before, 6 now (a turbine trailing edge at 100
   points); on the foreign blades so probed (``bench/bench_foreign.py``, 140 points, no extra
   edge points) 4 a blade before, 0 now; the bench's harsh case 2 / 3 / 2 fewer edge outliers
   found of 648 (every section has one at the same place), 4 / 4 / 3 fewer clean points
   flagged; the sparse case unchanged.
4. **Threshold**, per point::

       max(ABSOLUTE_THRESHOLD * f, NOISE_FACTOR * sigma * a, MODEL_FACTOR * (E_turn + E_jump))

   ``a`` is the prediction's noise amplification ``sqrt(1 + sum w^2)`` (w its weights on the
   window's points: 1.39 for 2 + 2, 8.4 for an extrapolation from 4); ``sigma`` the probe noise,
   1.4826 x the median absolute deviation of ``deviation / a`` over the 2 + 2 windows of the whole
   measurement, points within 2 of a noise-free candidate left out (so that many outliers cannot
   raise it and hide themselves); ``f = N / 4`` (at least 1), N the product of the window's
   parameter distances from p in steps (4 for 2 + 2, 24 for an extrapolation: the interpolation
   remainder grows with it); ``E_turn = h phi^3 N / 24`` the cubic's error on a circle arc turning
   by phi per step h (the remainder ``R phi^4 N / 24``, R = h / phi), which covers edges probed
   with few points (an elliptical nose at 9 points 0.7 mm apart is 80-190 µm from any local
   cubic); ``E_jump = |kappa_1 - kappa_2| h^2 N / 24`` the jump in curvature between the window's
   inner points (an edge arc meeting a side).

Why a local chord-length cubic, measured (leave-one-out deviation of clean, noise-free points
from the prediction, µm; synthetic blades, the paper's density and 21 and 40 points a side)::

                                             sides       edges     edge/side joins
    closed quintic without the point,        41-161      6-118     (one mid-span section,
      centripetal, parameters refitted                              21 a side, all presets)
    local quintic 3 + 3, centripetal         9-127       1-120     17-158
    local cubic 2 + 2, chord length          3-14        1-157     52-242

Refitting without the point shrinks the centripetal parameter across the hole (sqrt(2h) instead
of 2 sqrt(h)) and bends the curve there; keeping the parameters still leaves 24-139 µm at the
joins. The chord-length cubic is best on sides, with uneven spacing too; at joins no local
predictor is good, hence the regular windows and the allowances.

5. **Other sections** (a section with :data:`CROSS_SECTIONS` sections on either side). Each
   section is the closed centripetal quintic through its points (the in-section hits left out),
   sampled nose to nose at the same arc-length fractions; the cubic in height through the 2 + 2
   sections around a section predicts it, and a point's deviation is its normal distance from
   that prediction (the prediction carries the edge curvature, and a gap end has it too).
   Threshold ``max(CROSS_FLOOR * absolute, CROSS_NOISE_FACTOR * sigma * a,
   CROSS_MODEL_FACTOR * spread, CROSS_HEIGHT_FACTOR * model)``, spread the neighbours'
   centripetal-against-chord-length interpolation difference there, model the cubic's own error
   in height, estimated by the change to the quartic through the next section below or above
   (the smaller of the two); flagged if the strongest within 2 points and not explained by an
   adjacent section's point at the same place (:data:`CROSS_EXPLAINS`). Measured on clean,
   noise-free sections (µm): 2 + 2 within 6-46 of the section at edges, 20-95 at joins, 14-97 on
   sides (largest, turbine with jittered positions); 1 + 1 or one-sided extrapolation from 2
   sections 120-740 at the fan's edges, so those are not used. The model term is for blades no
   preset resembles: on independent NACA-thickness blades (``bench/bench_foreign.py``: noses
   that are not circles, sections 10-26 mm apart) clean points 35-207 µm from the cubic were
   flagged: 9, 13 and 17 on three blades with a leading-edge band at 2 µm noise (the band's
   curves bridge the missing noses, which moves their nose-to-nose correspondence), 3 and 4 on
   two draws of one with sections 21 and 26 mm apart; with it 0, 0, 1 and 0, 0. It costs
   the presets' bench 3 / 2 / 3 of 55 joins and 0 / 3 / 0 of 30 gap ends (sparse case, 1 / 2 /
   5 µm): it raises the threshold where the correspondence of the joins moves with height.
   A section whose nose lies in its gap (a leading-edge band) has for a nose the extreme of the
   curve bridging the gap, so its correspondence is off everywhere, not only in the gap: it
   predicts no other section (all its samples count as in a gap; its own points are tested from
   the sections around the band, step 6). Measured: the fan with its leading edge lost on
   sections 5-8 of 11 (3 draws, 2 µm): a clean point of section 9 flagged 79-85 µm off, now none;
   on the foreign blades of ``bench/bench_foreign.py`` with a leading-edge band (3 seeds at 1, 2
   and 5 µm, and 1120 points a section) 5 false alarms of 10 runs, now 0; on
   ``bench/bench_outliers.py``'s foreign blades clean points flagged 60 / 61 / 46 -> 43 / 43 / 28
   (sparse case) and gap-end outliers found 38 -> 45 (1 µm); the presets' counts unchanged.
6. **Sections that cover the place.** In a band of defective sections the adjacent sections
   have their gaps at nearly the same place, so the points at a section's gap ends have the
   prediction's nearest sample in an adjacent section's gap (untested) or in the step next to it
   (the quintic's worst stretch, a wide spread there). Such a point is predicted instead from the
   nearest :data:`CROSS_SECTIONS` sections on either side whose curves cover its place (not
   within a step of a gap of theirs), the same cubic in height (uneven heights: the Lagrange
   weights) and threshold (the amplification and spread of that prediction; the sections next
   to the point in it are the ones that may explain it); of two tests the tighter threshold is
   used. A section without two such sections on either side (a band at the root or tip) is left
   to the in-section stage: extrapolation in height is poor. Measured on clean blades (the bench's
   and 40 sections with 4 and 10 defective): noise-free within 5.4 µm (the fan), at 5 µm noise
   at most 0.40 of the threshold.
7. **The stages together.** A point flagged by the in-section stage alone is cleared when the
   other sections predict it (step 5 or 6) within :data:`CROSS_CLEARS` ``* absolute`` and no
   section next to it in that prediction has a flagged point there; it is then put back into its
   section's curve and step 5-6 repeated (left out, a 9-point elliptical edge's curve is 0.1 mm
   off there and the sections above and below were flagged in turn). Measured on the in-section
   flags of the bench (below; 1 and 5 µm): the clean ones deviate 0-11 µm from the cross-section
   prediction in the sparse case, the planted ones 35-81 µm; a ratio to the cross-section
   threshold does not separate them (a planted one at 0.06 of it where the spread is wide). In
   the harsh case 4-5 % of the planted ones are within 12.5 µm (neighbours' outliers at the same
   place bend the prediction); with the test of the neighbours' flags 2 / 1 / 7 fewer are found
   (1 / 2 / 5 µm, of 4483).
   Sections without a cross-section prediction (the first two, the last two, a band at the root
   or tip) keep the in-section verdict: at 5 µm the fan's last section is still flagged at an
   edge point (10 sections, seed 2), and so is the section below it by step 5 when it is the
   second last (40 sections, seed 1).

8. **A section unlike its neighbours** (another part's section, one measured on one side only,
   a wrong section id or height): its curve bends the adjacent sections' predictions by 2/3 of
   its offset, so their points look like outliers by the hundred. A run of sections whose points
   deviate from the cross-section prediction by a median of more than :data:`MISMATCH_RATIO`
   thresholds names one section (:class:`Mismatch`, a warning of the input checks): the one
   within two of the run that, left out, leaves the others there consistent in area and
   centroid, each against the cubic in height through its 4 nearest other sections (linear in
   the sections; the point deviations are not used for this, as the samples' correspondence
   fails on a shape far from the blade's, and the culprit may be an end section). The cross-section stage then flags nothing within three
   sections of it. Measured: a section replaced by a 5 mm circle or shifted by 1 mm (compressor,
   fan) and one measured on one side only (12 points) are named; no section of the equivalence
   cases (3 presets, 8-40 sections, damaged) is (largest median ratio 0.81), and the bench's
   counts below are unchanged.

9. **What it cannot see.** An outlier D at a point moves that point only, not its predictions
   (they come from its neighbours): its deviation from each, ``c`` now, becomes ``c + D``. So
   each stage flags it, for D of the worse sign, only beyond its *reach*: the in-section stage
   ``threshold + max |c_v|`` over the base prediction and the leave-two-out variants, all of which
   must put it beyond (:func:`_reach`), the cross-section stage ``threshold + |c|``. Where the
   smaller reach exceeds :data:`GROSS_OUTLIER` the point is listed (:class:`Unchecked`,
   :attr:`OutlierReport.unchecked`; a flagged point is reported instead) and the command says how
   many there are, so that a miss there is not silent. Measured below (the split by the clean
   blade's list): the planted outliers at the listed points are the misses. The threshold alone
   (before session 9) left out the points where leaving one neighbour out moves the prediction
   (joins, edges probed with few points): at the 18 / 38 / 11 such points of the paper's density
   (``tests/test_outliers.py``'s 5-section compressor / turbine / fan) half the outliers planted
   there, those of the sign that the move works against, were missed; the split at checked points
   was then 96 / 96 / 83 % (sparse case), now 99 / 99.5 / 98 %.

Measured on the detector (:data:`MEASURED`, ``bench/bench_outliers.py``; all three presets, 6 or
12 sections, 8 configurations each: the demo's 12 sections at l / l0 = 3.5, the paper's density
with a defect on either side, 21 and 40 points a side with the positions jittered by 0, 25 % and
40 % of a step, denser edges (15 and 11 points) at 30 a side; 0.05 mm outliers, outwards or
inwards at random). *Harsh*: every 9th point of every section at once, so the neighbouring
sections are hit at the same places. *Sparse*: 3 outliers per blade at random points of random
sections (category drawn uniformly), 6 draws per blade. Found, 1 / 2 / 5 µm noise::

                          harsh                 sparse
    side                  96 / 96 / 80 %        99 / 99 / 93 %
    edge                  70 / 69 / 60 %        76 / 76 / 65 %
    edge/side join        36 / 33 / 13 %        52 / 53 / 30 %
    gap end                6 /  6 /  6 %        97 / 87 / 40 %
    at checked points     92 / 92 / 83 %        99 / 99.5 / 98 %
    at unchecked points   15 / 15 / 19 %        14 / 17 / 23 %

The same on blades no threshold was tuned on (``foreign`` in the bench: the NACA-nosed blades of
``bench/bench_foreign.py``, sections 10 mm apart +-30 %, 140 jittered points a section and 9
round each edge; 7 blades: intact with 11 and 7 sections, a pressure, suction or leading-edge
band on sections 5-8, 21 sections, no extra edge points; 18 sparse draws each)::

                          harsh                 sparse
    side                  99 / 98 / 90 %        98 / 98 / 96 %
    edge                  56 / 56 / 50 %        68 / 70 / 63 %
    edge/side join        62 / 62 / 48 %        80 / 79 / 69 %
    at checked points     95 / 95 / 91 %        98 / 97 / 98 %
    at unchecked points   23 / 25 / 32 %        20 / 24 / 32 %

and 2 / 2 / 1 of their 12 349 clean points flagged (an edge, a join), 586 / 655 / 1720 listed
as unchecked (5 / 5 / 14 %; the presets' 1989 / 2074 / 3831 of 13 183, 15 / 16 / 29 %: their
edges are probed with fewer points). (The harsh case's split is the clean blade's list too: there
the other outliers around a point move its predictions as well.)

Where the misses are: a blade of 6 sections has 4 without a cross-section prediction (the two
at each end; :attr:`OutlierReport.in_section_only`). Split by that (sparse case, seed 11, 1 / 5 µm;
the density plan's configurations and the fixed counts of 21-40 a side together): in the
sections with a prediction, edges 54 / 46 of 55, joins 47 / 30 of 55, sides 57 / 55 of 57, gap
ends 29 / 12 of 30; in the end sections, edges 71 / 61 of 110, joins 39 / 20 of 111, sides
120 / 111 of 122. A double difference (a point's in-section deviation against those of the points
at the same place in the 2 + 2 adjacent sections, the sampling's own error cancelling) was
measured tighter still at edges (largest residual on clean blades 6-7 µm at 1 µm noise), but it
needs the same sections; extrapolated in height for the end sections it found 6 more of 331 edge
and join outliers at 1 µm, none at 5 µm, with 1-4 more false alarms, and was not kept. Nor was
an off-centre window for the second section from an end (1 + 3, an interpolation in height): its
weight on the adjacent inner section is 3/2, the inverse of that section's weight (2/3) in the
2 + 2 prediction of the inner one, so an outlier of size D in the second section and one of
-2D/3 in the third give the same two cross-section deviations (D and -2D/3): the stage cannot
tell which section holds it. On 5-section blades a 0.05 mm outlier at a join of the middle
section was then reported in the second or the fourth section instead.

A predictor from the edge run (measured on the intact sections of the bench's configurations,
11 769 points, 0 / 1 / 5 µm noise; an exploration, not in the package): a point inside an
edge run (``section.fit_edge``) predicted by the run's circle or ellipse fitted without it, a
side point by the chord-length cubic of its own side stretch. Clean leave-one-out deviation at
edges 13 / 10 µm at most (0 / 1 µm noise; the cubic here 197-199), at joins 32-33 (cubic
236-412); planted 0.05 mm outliers at a 25 µm threshold found at 100 % of edges and 96 % of
joins with the runs of the clean section (92 % and 90 % with the runs found with the outlier in
place), against 69 % and 35 % for the in-section stage now. Not adopted: at 5 µm noise the edge
runs themselves change (155 of 336 runs differ from the noise-free ones, 98 take side points in:
``fit_edge``'s tolerance grows to 5 x the rms), and the predictor then falls apart (0.5 % of
edge outliers found, 8 false alarms); an outlier inside the run cuts it short and its
neighbours are predicted from the wrong model (16-22 % above the threshold at 1 µm with the
outlier left out); and the synthetic edges are exact conics, which real worn or hand-finished
edges are not. It would need edge runs that survive an outlier and 5 µm noise (runs found with
the suspect left out, or taken from the adjacent sections) and a threshold from the conic's own
residuals.

Without step 6, on the same draws (measured before the height-model term of step 5): the same
but sparse gap ends 20 / 20 / 13 % (6, 6, 4 of 30; now 29, 26, 12); at 5 µm the cross-section
noise term (5.5 sigma times an amplification of 1.5-2.3) is near the outlier's size. The harsh case's gap ends stay at 1 of 16: every
section's outliers there widen the spread of the covering sections (thresholds 40-115 µm).
Without step 7: the same but harsh side 2832 / 2818 / 2360 of 2939 (now 2832 / 2817 / 2355),
edge 453 / 452 / 391 of 648 (453 / 452 / 390), join 324 / 299 / 124 of 880 (318 / 293 / 118);
sparse edge 125 / 125 / 106 of 165 (now 125 / 125 / 107). Before the cross-section stage (steps 5-6): harsh 96 / 96 / 80, 64 / 63 / 52, 32 / 29 / 10,
0 / 0 / 0 %; sparse 98 / 97 / 91, 59 / 59 / 48, 33 / 33 / 16, 0 / 0 / 0 %. One clean point (an
edge of a section without a cross-section prediction, the in-section stage) is flagged in the
13 183 points of the clean blades at each noise level. In the sparse case 15 / 16 / 14 clean
points are flagged in 78 558 (7 / 7 / 8 within 3 points of a planted one; without step 7 25 /
25 / 25, without step 6 25 / 26 / 25): a few at the same place as a planted outlier in an
adjacent section; in the harsh case 59 / 66 / 53 of 35 066 (without step 7 66 / 74 / 61). The
fan at 40 sections (10 defective) at 5 µm: 0 clean points flagged at seed 0 (3 without step 7:
an edge point of section 35 and, by step 5, the same place in 34 and 36), 2 at seed 1 (both
with and without it, the second last section, above). CPU time (warm caches, best of 20, interleaved with
the code without step 6, the shared machine): 0.12 s (step 7 adds nothing measurable where
nothing is cleared, a second pass of steps 5-6 where something is) for 40 sections of the paper's density,
step 6 adding 5-11 ms (0.22-0.25 s before the stages were batched over sections; the section
ordering, cached and shared with the repair, not included).

References
----------
Lyu et al. (2017), section 3 (the sections interpolate every measured point).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.spatial import cKDTree

from bladerepair import bspline
from bladerepair.section import (
    _as_points2,
    _order,
    _order_sections,
    _polygon_centroid,
    _signed_area,
    camber_fractions,
    defect_gaps,
    find_gaps,
    nearest_intact,
    order_points,
)

__all__ = [
    "ABSOLUTE_THRESHOLD",
    "CROSS_CLEARS",
    "CROSS_EXPLAINS",
    "CROSS_FLOOR",
    "CROSS_MODEL_FACTOR",
    "CROSS_NOISE_FACTOR",
    "CROSS_SECTIONS",
    "GROSS_OUTLIER",
    "IRREGULAR_ALLOWANCE",
    "MEASURED",
    "MISMATCH_RATIO",
    "MODEL_FACTOR",
    "NOISE_FACTOR",
    "SPACING_RATIO",
    "SUSPECT_FRACTION",
    "Outlier",
    "Mismatch",
    "Unchecked",
    "OutlierReport",
    "SectionDeviations",
    "find_outliers",
    "section_deviations",
    "without_outliers",
]

#: Smallest deviation (mm) that flags a point with a 2 + 2 window. A gross outlier is 0.05 mm or
#: more off the surface (issue 7); half of it leaves room for the probe noise and the prediction's
#: own error (3-14 µm on clean sides) and still catches the outliers there.
ABSOLUTE_THRESHOLD = 0.025

#: A gross outlier (mm): a probe hit on debris 0.05 mm or more off the surface (issue 7). Where
#: neither stage would flag a deviation this large (:attr:`OutlierReport.unchecked`), the report
#: says so: the points there do not show one.
GROSS_OUTLIER = 0.05

#: Noise term: a deviation beyond this many times the prediction's noise (``sigma * a``) is not
#: noise. Measured: 5 found 59 % of the side outliers at 5 µm noise, 4 finds 79 %, with one
#: clean point flagged in 13 000 (at 1-2 µm the absolute threshold decides either way).
NOISE_FACTOR = 4.0

#: Multiplier of the model-error allowance ``E_turn + E_jump``: the largest ratio of a clean,
#: noise-free deviation to it, over all the configurations above, is 5.5 (the fan's elliptical
#: leading edge); 6 is used.
MODEL_FACTOR = 6.0

#: A window is regular when its steps, each divided by the index steps it spans, are within this
#: ratio of each other: a side probed at 1.8 mm against an edge arc at 0.1 mm is 18, a side
#: jittered by 25 % of a step up to 3.
SPACING_RATIO = 4.0

#: Added to the threshold of a point that has no regular window at all (an isolated point between
#: two spacing jumps): only a very gross outlier is reported there.
IRREGULAR_ALLOWANCE = 0.25

#: A point deviating by more than this fraction of its threshold is a suspect (step 3).
SUSPECT_FRACTION = 0.5

#: Sections on each side that predict a section (a cubic in height through 2 + 2); a section
#: without them (the first two, the last two) has the in-section test only.
CROSS_SECTIONS = 2

#: Smallest deviation flagged by the cross-section test, in units of ``absolute``: the
#: prediction from 2 + 2 sections is off by up to 23 µm on clean sections (the fan, measured).
CROSS_FLOOR = 1.4

#: Noise term of the cross-section test (times ``sigma`` and the prediction's amplification): its
#: clean deviations carry the prediction's own smooth error as well (up to 6.8 sigma at 5 µm).
CROSS_NOISE_FACTOR = 5.5

#: Multiplier of the neighbours' interpolation spread (centripetal against chord-length quintic
#: between their points) in the cross-section threshold.
CROSS_MODEL_FACTOR = 3.0

#: Multiplier of the cubic's own error in height in the cross-section threshold (the change to
#: the quartic through one more section; :func:`_prediction`): large where sections are far
#: apart for the blade's change in height.
CROSS_HEIGHT_FACTOR = 1.5

#: An adjacent section's point whose in-section ratio (deviation / threshold) is this fraction of a
#: point's cross-section ratio explains it (the weight of the adjacent sections in the 2 + 2
#: prediction is 2/3): the point is not flagged.
CROSS_EXPLAINS = 2.0 / 3.0

#: An in-section flag is cleared when the point's cross-section deviation is under this many
#: ``absolute`` (step 7).
CROSS_CLEARS = 0.5

#: A section whose points deviate from the other sections' prediction (step 5) by a median of
#: this many thresholds, and by no less than its adjacent sections' points, does not match its
#: neighbours as a whole (step 8). Measured (median ratio): clean and damaged blades of the
#: equivalence cases (3 presets, 8-40 sections) at most 0.81, a leading-edge band of the fan; a
#: section replaced by a 5 mm circle 55 and by 12 points of one side 172, its neighbours 2-4 (its
#: weight in their predictions is 2/3).
MISMATCH_RATIO = 10.0

#: Samples on either side of a place that a covering section's samples must cover too (step 6).
_FALLBACK_MARGIN = 3

#: Samples per side (nose to nose) of a section seen by its neighbours, and the grid for its
#: arc length.
_CROSS_SAMPLES = 400
_CROSS_GRID = 4000

#: Points per prediction (a cubic through 4) and the neighbours looked at on each side.
_WINDOW = 4
_REACH = _WINDOW + 2
#: Window shapes, points before the tested point, in order of preference (noise amplification).
_SHAPES = (2, 1, 3, 0, 4)
#: Neighbours on each side also left out in turn (leave two out).
_LEAVE_OUT = 3

#: The detector on the synthetic blades (module notes): probe noise (mm) -> clean points flagged
#: in the clean blades (of 13 183), outliers found / planted by where they were (harsh case) and
#: the sparse case.
MEASURED: dict = {
    0.001: {"false_positives": 1, "side": (2832, 2939), "edge": (451, 648),
            "edge/side join": (318, 880), "gap end": (1, 16), "clean neighbour flagged": 59,
            "sparse": {"side": (177, 179), "edge": (125, 165), "edge/side join": (86, 166),
                       "gap end": (29, 30), "clean flagged": 15}},
    0.002: {"false_positives": 1, "side": (2817, 2939), "edge": (449, 648),
            "edge/side join": (293, 880), "gap end": (1, 16), "clean neighbour flagged": 66,
            "sparse": {"side": (177, 179), "edge": (125, 165), "edge/side join": (88, 166),
                       "gap end": (26, 30), "clean flagged": 16}},
    0.005: {"false_positives": 1, "side": (2355, 2939), "edge": (388, 648),
            "edge/side join": (118, 880), "gap end": (1, 16), "clean neighbour flagged": 53,
            "sparse": {"side": (166, 179), "edge": (107, 165), "edge/side join": (50, 166),
                       "gap end": (12, 30), "clean flagged": 14}},
}


# --- neighbours along the ordered section -------------------------------------------------------


def _runs(m: int, gaps) -> tuple[int, np.ndarray, bool]:
    """The gap-free stretches: rotation r0 (the first point after the first gap), run bounds in
    rotated positions, and whether the section is one closed run (no gap)."""
    if not gaps:
        return 0, np.array([0, m]), True
    r0 = int(gaps[0][1])
    starts = sorted({(int(j) - r0) % m for _, j in gaps})
    return r0, np.array([*starts, m]), False


def _side_neighbours(m: int, gaps, reach: int, kept=None):
    """For each point, up to ``reach`` kept neighbours before and after it within its stretch.

    Parameters
    ----------
    m : int
        Points of the ordered section.
    gaps : list of (int, int)
        No neighbour is taken across a gap.
    reach : int
    kept : (m,) bool, optional
        The points that may be neighbours (default all); the tested point is never its own.

    Returns
    -------
    before, after : (m, reach) int
        Unwrapped indices (``index - i`` is the signed step count along the polygon), nearest
        first; entries beyond ``n_before`` / ``n_after`` are meaningless.
    n_before, n_after : (m,) int
        How many exist.
    """
    i = np.arange(m)
    kept = np.ones(m, bool) if kept is None else np.asarray(kept, bool)
    r0, bounds, closed = _runs(m, gaps)
    pos = (i - r0) % m                                    # position along the rotated polygon
    keep_pos = np.flatnonzero(kept[(np.arange(m) + r0) % m])   # kept positions, ascending
    if closed:  # one closed stretch: the kept positions repeated a turn before and after
        kk = np.r_[keep_pos - m, keep_pos, keep_pos + m]
    else:
        kk = keep_pos
    if kk.size == 0:
        empty = np.zeros((m, reach), dtype=np.int64)
        return empty, empty.copy(), np.zeros(m, np.int64), np.zeros(m, np.int64)
    first = np.searchsorted(kk, pos, side="left")          # first kept position >= pos
    itself = (first < kk.size) & (kk[np.minimum(first, kk.size - 1)] == pos)
    right = first + itself                                  # first kept position > pos
    left = first - 1                                        # last kept position < pos
    k = np.arange(reach)
    bi = np.clip(left[:, None] - k[None, :], 0, kk.size - 1)
    ai = np.clip(right[:, None] + k[None, :], 0, kk.size - 1)
    before = kk[bi] - pos[:, None] + i[:, None]             # unwrapped, relative to the point
    after = kk[ai] - pos[:, None] + i[:, None]
    if closed:
        others = keep_pos.size - (kept.astype(int))         # kept points other than the point
        n_before = np.minimum(np.minimum(reach, others // 2 + others % 2), left + 1)
        n_after = np.minimum(np.minimum(reach, others // 2), kk.size - right)
    else:
        run = np.searchsorted(bounds, pos, side="right") - 1
        start = np.searchsorted(kk, bounds[run], side="left")
        stop = np.searchsorted(kk, bounds[run + 1], side="left")
        n_before = np.clip(left - start + 1, 0, reach)
        n_after = np.clip(stop - right, 0, reach)
    return before, after, n_before, n_after


def _drop_column(idx: np.ndarray, count: np.ndarray, col: int):
    """Leave out the ``col``-th nearest neighbour of each point (where it exists)."""
    keep = [c for c in range(idx.shape[1]) if c != col] + [idx.shape[1] - 1]  # same width
    return idx[:, keep], np.where(count > col, count - 1, count)


# --- one prediction -----------------------------------------------------------------------------


def _norm(v: np.ndarray) -> np.ndarray:
    """Length of 2-vectors along the last axis: ``np.linalg.norm(v, axis=-1)``, the same sums,
    without a reduction over an axis of 2."""
    x, y = v[..., 0], v[..., 1]
    return np.sqrt(x * x + y * y)


def _cubic_deviation(pts: np.ndarray, qi: np.ndarray, steps: np.ndarray, x0: np.ndarray):
    """Signed normal distance of the tested points from the cubics in chord length through their
    windows, all rows at once.

    ``pts`` (R, 4, 2) each row's window points in order along the polygon, ``qi`` (R, 2) the
    tested points, ``steps`` (R, 3) the chords between consecutive window points, ``x0`` (R,) the
    tested point's parameter estimate relative to the first window point. Returns deviation (R,),
    amplification (R,), the window parameters t (R, 4) and the foot parameter (R,).
    """
    r = len(qi)
    t = np.concatenate([np.zeros((r, 1)), np.cumsum(steps, axis=1)], axis=1)
    scale = np.where(t[:, -1] > 0, t[:, -1], 1.0)
    t1, t2, t3 = (t[:, i] / scale for i in (1, 2, 3))    # the nodes 0 = t0 < t1 < t2 < t3 = 1
    # The cubic in closed form (a batched 4 x 4 inverse costs several times more): Newton's
    # divided differences, then the monomial coefficients; coordinates first, so that every
    # operation runs over contiguous (2, R) arrays.
    p0, p1, p2, p3 = np.ascontiguousarray(pts.transpose(1, 2, 0))
    q = np.ascontiguousarray(qi.T)
    d01, d12, d23 = (p1 - p0) / t1, (p2 - p1) / (t2 - t1), (p3 - p2) / (t3 - t2)
    d012, d123 = (d12 - d01) / t2, (d23 - d12) / (t3 - t1)
    a3 = (d123 - d012) / t3
    a2 = d012 - a3 * (t1 + t2)
    a1 = d01 - d012 * t1 + a3 * (t1 * t2)
    # the Vandermonde determinant prod (t_j - t_i): a degenerate window
    det = t1 * t2 * t3 * (t2 - t1) * (t3 - t1) * (t3 - t2)
    bad = ~(np.isfinite(t1) & np.isfinite(t2) & np.isfinite(t3)) | (np.abs(det) < 1e-14)
    x = x0 / scale
    for _ in range(6):  # Newton on |c(x) - qi|^2 from the estimate: the foot of qi on the cubic
        res = ((a3 * x + a2) * x + a1) * x + p0 - q
        c1 = (3.0 * a3 * x + 2.0 * a2) * x + a1
        c2 = 6.0 * a3 * x + 2.0 * a2
        grad = res[0] * c1[0] + res[1] * c1[1]
        hess = c1[0] * c1[0] + c1[1] * c1[1] + res[0] * c2[0] + res[1] * c2[1]
        step = np.where(hess > 0, grad / np.where(hess > 0, hess, 1.0), 0.0)
        x = np.clip(x - step, -0.5, 1.5)                  # extrapolation by half the span at most
    off = q - (((a3 * x + a2) * x + a1) * x + p0)
    c1 = (3.0 * a3 * x + 2.0 * a2) * x + a1
    # the normal (c1_y, -c1_x) is outward for a counter-clockwise section
    length = np.maximum(_norm(c1.T), 1e-300)
    deviation = np.where(bad, np.nan, (off[0] * c1[1] - off[1] * c1[0]) / length)
    # the prediction's weights on the window's points: the Lagrange basis at the foot
    g1, g2, g3 = x - t1, x - t2, x - t3
    weights = (-g1 * g2 * g3 / (t1 * t2 * t3), x * g2 * g3 / (t1 * (t1 - t2) * (t1 - t3)),
               x * g1 * g3 / (t2 * (t2 - t1) * (t2 - t3)), x * g1 * g2 / (t3 * (t3 - t1) * (t3 - t2)))
    amplification = np.sqrt(1.0 + sum(w * w for w in weights))
    return deviation, amplification, t, x * scale


def _best_window(q, start, size, tested, before, after, n_before, n_after, wide=False):
    """The preferred regular window of each tested point and its prediction, for rows of any
    number of sections at once.

    ``q`` (N, 2) the ordered points of every section, one after the other; ``start``/``size``
    (R,) where each row's section begins in ``q`` and its point count; ``tested`` (R,) the tested
    point's index in its section; ``before``/``after`` (R, reach) its neighbours (unwrapped, in
    its section), ``n_before``/``n_after`` (R,) how many exist. Returns a dict of (R,) arrays:
    deviation, amplification, allowance (E_turn + E_jump, mm), floor (the window's factor f),
    regular, balanced (the 2 + 2 window), ok (a window of 4 exists).
    """
    i = tested
    # (rows of 2-D arrays are gathered with ``take``: fancy indexing costs ~10 times as much)
    qi = q.take(start + i, axis=0)
    n_rows = len(i)
    # the shapes in order of preference, each for the rows without a regular window yet (most
    # rows stop at the first); entries in shape order
    entries = []
    todo = np.arange(n_rows)
    for s, a in enumerate(_SHAPES):
        if not todo.size:
            break
        b = _WINDOW - a
        ti = i[todo]
        window = np.concatenate([before.take(todo, axis=0)[:, :a][:, ::-1],
                                 after.take(todo, axis=0)[:, :b]], axis=1)  # (T, 4), in order
        ok = (n_before[todo] >= a) & (n_after[todo] >= b)
        pts = q.take(start[todo, None] + window % size[todo, None], axis=0)
        seg = np.diff(pts, axis=1)
        steps = _norm(seg)
        qt = qi.take(todo, axis=0)
        # the tested point's parameter: between its window neighbours (or one step outside); its
        # own steps join the spacing test (an outlier changes them by ~ d^2 / h only), so that a
        # spacing jump hidden in the step across it is seen
        with np.errstate(invalid="ignore", divide="ignore"):  # rows without such a window
            per_step = steps / np.diff(window, axis=1)
            if 0 < a < _WINDOW:
                dl = _norm(qt - pts[:, a - 1])
                dr = _norm(qt - pts[:, a])
                t_left = sum(steps[:, c] for c in range(a - 1))
                x0 = t_left + steps[:, a - 1] * dl / np.maximum(dl + dr, 1e-300)
                own = [dl / (ti - window[:, a - 1]), dr / (window[:, a] - ti)]
                rest = [per_step[:, c] for c in range(_WINDOW - 1) if c != a - 1]
            else:
                end = 0 if a == 0 else _WINDOW - 1
                dn = _norm(qt - pts[:, end])
                x0 = -dn if a == 0 else steps.sum(axis=1) + dn
                own = [dn / (window[:, 0] - ti) if a == 0 else dn / (ti - window[:, -1])]
                rest = list(per_step.T)
            # (reductions over the stacked columns: along a short axis they are several times
            # slower)
            lo, hi = np.minimum.reduce(rest + own), np.maximum.reduce(rest + own)
        regular = ok & (hi <= SPACING_RATIO * lo)
        entries.append((todo, s, window, pts, seg, steps, x0, ok, regular))
        todo = todo[~regular]
    has_good = np.ones(n_rows, bool)
    has_good[todo] = False                                # the rows left without one
    # Fit only what is used: each row's first regular shape in order of preference, or, for a
    # row without one, every shape that exists (the first that fits is the fallback).
    fitted = []
    for rows_s, s, *arrays, ok, regular in entries:
        k = np.flatnonzero(np.where(has_good[rows_s], regular, ok))
        fitted.append((rows_s[k], np.full(len(k), s), regular[k],
                       *(x.take(k, axis=0) for x in arrays)))
    rows_sel, shape_sel, regular_sel, window, pts, seg, steps, x0 = (
        np.concatenate(x) for x in zip(*fitted, strict=True))
    span = np.diff(window, axis=1).astype(np.float64)     # index steps each chord spans
    with np.errstate(invalid="ignore", divide="ignore", over="ignore"):
        deviation, amplification, t, xf = _cubic_deviation(pts, qi.take(rows_sel, axis=0), steps,
                                                           x0)
        h = steps.sum(axis=1) / np.maximum(window[:, -1] - window[:, 0], 1)
        node = np.prod(np.abs(t - xf[:, None]), axis=1) / h**4
        heading = np.arctan2(seg[..., 1], seg[..., 0])
        turn = np.abs(np.mod(np.diff(heading, axis=1) + np.pi, 2 * np.pi) - np.pi)  # (n, 2)
        turn_per_step = turn / (0.5 * (span[:, :-1] + span[:, 1:]))
        kappa = turn / (0.5 * (steps[:, :-1] + steps[:, 1:]))
        e_turn = h * turn_per_step.max(axis=1) ** 3 * node / 24.0
        e_jump = np.abs(kappa[:, 0] - kappa[:, 1]) * h**2 * node / 24.0
        # an extrapolation (all 4 points on one side) needs node / 4 times the evidence; an
        # interpolation is covered by the allowances, which grow with the node product
        floor = np.maximum(node / 4.0, 1.0)
        if wide:  # a window skipping suspects: an interpolation is covered by the allowances
            one_sided = (window[:, 0] > i[rows_sel]) | (window[:, -1] < i[rows_sel])
            floor = np.where(one_sided, floor, 1.0)
    allowance = e_turn + e_jump
    valid = np.flatnonzero(np.isfinite(deviation) & np.isfinite(allowance) & np.isfinite(floor))
    # per row: the fitted shape of highest preference that gave a finite result (the fitted rows
    # run shape by shape, so it is the row's first valid entry)
    rows, first = np.unique(rows_sel[valid], return_index=True)
    chosen = valid[first]                                  # into the fitted arrays
    out = {
        "deviation": np.zeros(n_rows), "amplification": np.ones(n_rows),
        "allowance": np.zeros(n_rows), "floor": np.ones(n_rows), "ok": np.zeros(n_rows, bool),
        "regular": np.zeros(n_rows, bool), "balanced": np.zeros(n_rows, bool),
    }
    for key, value in (("deviation", deviation), ("amplification", amplification),
                       ("allowance", allowance), ("floor", floor)):
        out[key][rows] = value[chosen]
    out["ok"][rows] = True
    picked = shape_sel[chosen]
    reg = regular_sel[chosen]
    out["regular"][rows] = reg
    out["balanced"][rows] = reg & (picked == 0)
    return out


@dataclass(frozen=True, slots=True)
class SectionDeviations:
    """Each point's deviation from its neighbours' prediction, and what the test allows it.

    Attributes
    ----------
    deviation : (m,) float
        Signed normal distance (mm, positive outside) of each ordered point from the cubic
        through its preferred window, the point left out.
    amplification : (m,) float
        ``sqrt(1 + sum w^2)`` of that prediction (noise of ``deviation`` / probe noise).
    allowance : (m,) float
        ``MODEL_FACTOR * (E_turn + E_jump)`` (mm).
    floor : (m,) float
        ``ABSOLUTE_THRESHOLD`` times the window's node factor (mm).
    regular : (m,) bool
        A regular window was found.
    balanced : (m,) bool
        It is the 2 + 2 window (the noise estimate uses these).
    testable : (m,) bool
        The point has 4 neighbours in its gap-free stretch (a stretch of fewer than 5 points is
        not tested).
    irregular : (m,) float
        :data:`IRREGULAR_ALLOWANCE` where no window is regular, else 0 (added to the threshold).
    excess : (m,) float
        Over the leave-two-out variants, the smallest ``|deviation| / threshold`` (filled in by
        :func:`section_deviations` for a given noise; > 1 flags the point). The variants are
        fitted only where the point's own ratio exceeds 1 at zero noise; elsewhere it is that
        ratio (at most 1: the variants could only lower it).
    """

    deviation: np.ndarray
    amplification: np.ndarray
    allowance: np.ndarray
    floor: np.ndarray
    regular: np.ndarray
    balanced: np.ndarray
    testable: np.ndarray
    excess: np.ndarray
    irregular: np.ndarray

    def threshold(self, noise: float) -> np.ndarray:
        """(m,) float: the deviation (mm) beyond which a point is an outlier, for probe noise
        ``noise`` (mm)."""
        return np.maximum.reduce([self.floor, NOISE_FACTOR * noise * self.amplification,
                                  self.allowance]) + self.irregular


def _predictions(sections, absolute: float, wide: bool = False, every: bool = False):
    """The base prediction of every ordered point of every section and the leave-two-out variants
    of those that need them, each in one batch.

    ``sections``: (ordered, gaps, kept) each, the predictions from the ``kept`` points only (None:
    all); ``wide`` as in :func:`_best_window`. The variants are fitted only for the points beyond
    their threshold at zero noise (:func:`_threshold`, ``absolute``): a variant can only lower a
    point's ratio to its threshold (:func:`_deviations` takes the smallest), so any other point
    stays within its threshold at every noise level, is not flagged and outranks no neighbour that
    is. Returns the base and the variants (none if no point needs them), each a dict of (N,)
    arrays over the sections' points one after the other (a point without the variant: not
    ``ok``); each records which neighbour it leaves out (``dropped``, an index into those N
    points, -1 if none). ``every``: the variants of every point (for :func:`_reach`).
    """
    sizes = np.array([len(o) for o, _, _ in sections], dtype=np.int64)
    n = int(sizes.sum())
    start = np.repeat(np.r_[0, np.cumsum(sizes)[:-1]], sizes)
    size = np.repeat(sizes, sizes)
    tested = np.arange(n) - start
    q = np.concatenate([o for o, _, _ in sections])
    neighbours = [_side_neighbours(len(ordered), gaps, _REACH, kept)
                  for ordered, gaps, kept in sections]
    before, after, n_before, n_after = (np.concatenate([x[k] for x in neighbours])
                                        for k in range(4))
    base = _best_window(q, start, size, tested, before, after, n_before, n_after, wide=wide)
    base["dropped"] = np.full(n, -1)
    rows = np.flatnonzero(base["ok"] & (every | _beyond(base, absolute)))
    if not rows.size:
        return [base]
    before, after, n_before, n_after, start, size, tested = (
        x[rows] for x in (before, after, n_before, n_after, start, size, tested))
    sets = []
    for col in range(_LEAVE_OUT):
        b2, nb2 = _drop_column(before, n_before, col)
        sets.append((b2, after, nb2, n_after,
                     np.where(n_before > col, start + before[:, col] % size, -1)))
        a2, na2 = _drop_column(after, n_after, col)
        sets.append((before, a2, n_before, na2,
                     np.where(n_after > col, start + after[:, col] % size, -1)))
    stacked = [np.concatenate([x[k] for x in sets]) for k in range(5)]
    n_sets = len(sets)
    out = _best_window(q, np.tile(start, n_sets), np.tile(size, n_sets), np.tile(tested, n_sets),
                       *stacked[:4], wide=wide)
    out["dropped"] = stacked[4]
    variants = [base]
    for v in range(n_sets):  # over all N points: the others not ok (no neighbour dropped)
        part = {}
        for key, value in out.items():
            part[key] = np.full(n, -1) if key == "dropped" else np.zeros(n, value.dtype)
            part[key][rows] = value[v * len(rows):(v + 1) * len(rows)]
        variants.append(part)
    return variants


def _beyond(base: dict, absolute: float) -> np.ndarray:
    """(N,) bool: the points beyond their threshold at zero noise, the only ones whose
    leave-two-out variants the test needs (:func:`_predictions`)."""
    return np.abs(base["deviation"]) > _threshold(base, 0.0, absolute)


def _threshold(v: dict, noise: float, absolute: float) -> np.ndarray:
    irregular = np.where(v["regular"], 0.0, IRREGULAR_ALLOWANCE)
    return np.maximum.reduce([absolute * v["floor"], NOISE_FACTOR * noise * v["amplification"],
                              MODEL_FACTOR * v["allowance"]]) + irregular


def _reach(variants, noise: float, absolute: float) -> np.ndarray:
    """(N,) float: the smallest outlier (mm, of either sign) that the in-section stage flags at
    each point, from the variants of every point (:func:`_predictions` with ``every``); infinite
    where the point is not tested.

    An outlier D at a point moves only that point, not the predictions of it (they come from its
    neighbours): its deviation from the base prediction and from each leave-two-out variant,
    ``c_v`` now, becomes ``c_v + D``, and it is flagged only if every one is beyond the point's
    threshold: for D of the worse sign, ``|D| > threshold + max |c_v|``. Where leaving one
    neighbour out moves the prediction (a join, an edge probed with few points), that is more
    than the threshold alone. (At a point that holds an outlier, ``c_v`` holds it too: the
    reach describes the clean points.)"""
    base = variants[0]
    threshold = _threshold(base, noise, absolute)
    worst = np.abs(base["deviation"])
    for v in variants[1:]:
        worst = np.where(v["ok"], np.maximum(worst, np.abs(v["deviation"])), worst)
    return np.where(base["ok"], threshold + worst, np.inf)


def _deviations(variants, noise: float, absolute: float) -> SectionDeviations:
    base = variants[0]
    floor = absolute * base["floor"]
    allowance = MODEL_FACTOR * base["allowance"]
    irregular = np.where(base["regular"], 0.0, IRREGULAR_ALLOWANCE)
    threshold = _threshold(base, noise, absolute)
    # A variant that leaves out a neighbour which itself deviates by more than ``absolute`` is
    # judged by its own (wider) threshold: that neighbour is the suspect, and the point is
    # cleared if its prediction without it is as good as that window allows. Any other variant
    # is judged by the point's own threshold, so that a clean neighbour's removal (a worse
    # window) cannot explain a real outlier away.
    suspect = np.abs(base["deviation"]) > absolute
    excess = np.full(len(floor), np.inf)
    for v in variants:
        dropped = np.maximum(v["dropped"], 0)
        own = ((v["dropped"] >= 0) & suspect[dropped]
               & (np.abs(v["deviation"]) <= 0.5 * np.abs(base["deviation"])))
        limit = np.where(own, _threshold(v, noise, absolute), threshold)
        ratio = np.where(v["ok"], np.abs(v["deviation"]) / limit, np.inf)
        excess = np.minimum(excess, ratio)
    excess = np.where(base["ok"], excess, 0.0)
    return SectionDeviations(
        deviation=base["deviation"], amplification=base["amplification"], allowance=allowance,
        floor=floor, regular=base["regular"], balanced=base["balanced"], testable=base["ok"],
        excess=excess, irregular=irregular,
    )


def section_deviations(ordered, *, gaps=None, noise: float = 0.0,
                       absolute: float = ABSOLUTE_THRESHOLD) -> SectionDeviations:
    """Leave-one-out (and leave-two-out) deviations of the ordered points of one section.

    Parameters
    ----------
    ordered : (m, 2) float
        The points in order round the section, counter-clockwise
        (``points2[order_points(points2)]``).
    gaps : list of (int, int), optional
        Steps that are gaps (:func:`bladerepair.section.find_gaps`, the default); no window
        reaches across one.
    noise : float
        Probe noise (mm), for the threshold.
    absolute : float
        :data:`ABSOLUTE_THRESHOLD` unless given.

    Returns
    -------
    SectionDeviations

    Examples
    --------
    >>> import numpy as np
    >>> phi = np.linspace(0, 2 * np.pi, 60, endpoint=False)
    >>> ring = np.c_[20 * np.cos(phi), 5 * np.sin(phi)]            # an ellipse, counter-clockwise
    >>> normal = np.c_[5 * np.cos(phi), 20 * np.sin(phi)]
    >>> ring[17] += 0.05 * normal[17] / np.linalg.norm(normal[17])   # 0.05 mm outwards
    >>> d = section_deviations(ring, noise=0.001)
    >>> np.flatnonzero(d.excess > 1).tolist(), round(float(d.deviation[17]), 2)
    ([17], 0.05)
    """
    q = np.asarray(ordered, dtype=np.float64)
    if q.ndim != 2 or q.shape[1] != 2 or len(q) < _WINDOW + 1:
        raise ValueError(f"ordered must have shape (m, 2) with m >= {_WINDOW + 1}, got {q.shape}")
    if gaps is None:
        gaps = find_gaps(q)
    return _deviations(_predictions([(q, list(gaps), None)], float(absolute)), float(noise),
                       float(absolute))


# --- the measurement ---------------------------------------------------------------------------


@dataclass(frozen=True, slots=True)
class Outlier:
    """One point flagged as a gross outlier.

    Attributes
    ----------
    section_id : int
    index : int
        Position of the point in ``Measurement.points[s]`` (file order within the section).
    row : int
        Its line in the measurement file (1-based).
    deviation : float
        Signed normal distance (mm) from the curve through its neighbours; positive outside the
        material (a probe hit on something on the surface), negative inside.
    threshold : float
        What the test allowed there (mm).
    """

    section_id: int
    index: int
    row: int
    deviation: float
    threshold: float

    def describe(self, label: str, *, dropped: bool = False) -> str:
        """One line for a person: ``<file>: line <n>: section <id>: ...``; ``dropped`` says it
        was left out of the repair."""
        where = "outside" if self.deviation > 0 else "inside"
        fix = ("left out of the repair (--drop-outliers)" if dropped else
               "re-measure it, or pass --drop-outliers to leave it out")
        return (f"{label}: line {self.row}: section {self.section_id}: the point is "
                f"{abs(self.deviation):.3f} mm {where} the curve through its neighbours (the test "
                f"allows {self.threshold:.3f} mm there): a gross outlier, e.g. a probe hit on "
                f"debris; {fix}")

    def to_dict(self) -> dict:
        """JSON-ready."""
        return {"section": self.section_id, "line": self.row, "deviation": self.deviation,
                "threshold": self.threshold}


@dataclass(frozen=True, slots=True)
class Mismatch:
    """A section unlike its neighbours (step 8, :data:`MISMATCH_RATIO`).

    Attributes
    ----------
    section_id : int
    area_change : float
        Its outline's area relative to what the sections around it predict, less 1.
    centroid_offset : float
        Its centroid's distance (mm) from the predicted one.
    largest : float
        The largest deviation (mm) of the points near it from the other sections' prediction.
    """

    section_id: int
    area_change: float
    centroid_offset: float
    largest: float

    def describe(self, label: str) -> str:
        """One line for a person: ``<file>: section <id>: ...``."""
        return (f"{label}: section {self.section_id}: its outline does not fit between the "
                f"sections around it (area {100 * self.area_change:+.0f} %, centroid "
                f"{self.centroid_offset:.2f} mm off what they predict; points near it up to "
                f"{self.largest:.3f} mm from the shape through it): is it a section of this "
                "blade, measured all round, with the right section id and height? Check it; the "
                "outlier test leaves the sections next to it to their own points")

    def to_dict(self) -> dict:
        """JSON-ready."""
        return {"section": self.section_id, "area_change": self.area_change,
                "centroid_offset": self.centroid_offset, "largest": self.largest}


@dataclass(frozen=True, slots=True)
class Unchecked:
    """The points of one section where a gross outlier may not be found.

    Each point has a reach: the smallest outlier, of the worse sign, that a stage flags there (the
    smaller of the in-section and the cross-section stage's where both test it; module notes,
    step 9). Where that exceeds :data:`GROSS_OUTLIER`, an outlier of that size there is not told
    from the shape by the points around it: the outline turns sharply between them (an edge
    probed with few points), the spacing jumps (an edge/side join, a window that has to
    extrapolate), leaving one neighbour out moves the prediction, or the noise is large.
    Measured on the bench's blades (``bench/bench_outliers.py``, sparse case, 1 / 2 / 5 µm, the
    list of the clean blade): of the planted 0.05 mm outliers at the listed points 19 / 25 / 59
    of 139 / 147 / 259 were found, at the other points 398 / 391 / 276 of 401 / 393 / 281
    (99.3 / 99.5 / 98.2 %); the clean blades have 1989 / 2074 / 3831 such points of 13 183,
    mostly at edges and edge/side joins (at 1 µm 26 % of the edge points, 53 % of the joins,
    3 % of the side points; at 5 µm 41, 82 and 14 %).

    Attributes
    ----------
    section_id : int
    rows : tuple of int
        The points' lines in the measurement file, ascending.
    largest : float
        The largest reach among them (mm); infinite if a point is not tested at all (fewer
        than 5 points between two gaps).
    """

    section_id: int
    rows: tuple
    largest: float

    def to_dict(self) -> dict:
        """JSON-ready (an untested point's threshold as null)."""
        return {"section": self.section_id, "lines": list(self.rows),
                "largest_threshold": self.largest if np.isfinite(self.largest) else None}


@dataclass(frozen=True, slots=True)
class OutlierReport:
    """The outliers of a measurement.

    Attributes
    ----------
    outliers : tuple of Outlier
        In file order.
    noise : float
        Robust estimate of the probe noise along the normal (mm), used in the thresholds.
    n_points : int
        Points looked at.
    n_tested : int
        Points that had 4 neighbours in their gap-free stretch.
    untested_sections : tuple of int
        Sections whose points could not be ordered (the repair reports why).
    in_section_only : tuple of int
        Sections whose points were judged against their own section only: without
        :data:`CROSS_SECTIONS` measured sections on either side (the first two and the last two,
        a band at the root or tip) there is no cross-section prediction (steps 5-6). An outlier
        at an edge or an edge/side join of these is found far less often (module notes).
    mismatched : tuple of Mismatch
        Sections unlike their neighbours as a whole (step 8).
    unchecked : tuple of Unchecked
        Per section, the points where a :data:`GROSS_OUTLIER` may not be found.
    """

    outliers: tuple
    noise: float
    n_points: int
    n_tested: int
    untested_sections: tuple = ()
    in_section_only: tuple = ()
    mismatched: tuple = ()
    unchecked: tuple = ()

    @property
    def rows(self) -> tuple:
        """File lines of the outliers."""
        return tuple(o.row for o in self.outliers)

    @property
    def n_unchecked(self) -> int:
        """Points where a :data:`GROSS_OUTLIER` may not be found."""
        return sum(len(u.rows) for u in self.unchecked)

    def to_dict(self) -> dict:
        """JSON-ready summary (``summary.json``)."""
        return {"noise": self.noise, "n_points": self.n_points, "n_tested": self.n_tested,
                "untested_sections": list(self.untested_sections),
                "in_section_only": list(self.in_section_only),
                "mismatched_sections": [x.to_dict() for x in self.mismatched],
                "unchecked": [x.to_dict() for x in self.unchecked],
                "outliers": [o.to_dict() for o in self.outliers]}


def _runs_of(mask: np.ndarray) -> np.ndarray:
    """(m,) int: the length of the cyclic run of True that each True entry belongs to."""
    m = len(mask)
    if mask.all():
        return np.full(m, m)
    start = int(np.flatnonzero(~mask)[0])
    rolled = np.roll(mask, -start)                         # starts with False
    edges = np.diff(np.r_[0, rolled.astype(int), 0])
    begins, ends = np.flatnonzero(edges == 1), np.flatnonzero(edges == -1)
    length = np.zeros(m, dtype=np.int64)
    for b, e in zip(begins, ends, strict=True):             # a loop over runs, not points
        length[b:e] = e - b
    return np.roll(length, start)


def _cyclic(start: np.ndarray, size: np.ndarray, shift: int) -> np.ndarray:
    """(N,) int: for points of sections one after the other (each point's section ``start`` and
    ``size``), the index of the point ``shift`` steps on round its own section."""
    local = np.arange(len(start)) - start
    return start + (local + shift) % size


def _split(d: SectionDeviations, bounds) -> list:
    """Per section (``bounds``: start, stop each), the section's part of ``d``."""
    fields = SectionDeviations.__slots__
    return [SectionDeviations(**{f: getattr(d, f)[a:b] for f in fields}) for a, b in bounds]


def _flags(sections, d: SectionDeviations, threshold: np.ndarray, start, size, sigma: float,
           absolute: float) -> list:
    """The outliers of each section: the strongest candidate of each neighbourhood (pass 1);
    inside a cluster of suspects, the points that deviate from their non-suspect neighbours
    (pass 2), or pass 1's pick unless it lies within half its threshold of them.

    ``sections`` (ordered, gaps) each, ``d`` and ``threshold`` over their points one after the
    other (each point's section ``start`` and ``size``). Returns per section (m,) bool.

    An isolated outlier makes 3 suspects in a row (itself and the two neighbours it pulls by 2/3
    of its size); two or three outliers within 2 points of each other make 4 or more, and there
    each one's leave-two-out variants all still hold another, so pass 1 misses them (and can flag
    the clean point between two). In such a run every point is tested again against the nearest
    points that are not suspects (a wider window; :data:`SUSPECT_FRACTION`).
    """
    ratio = np.where(d.testable, d.excess, 0.0)
    flag = ratio > 1.0
    for shift in (1, 2):
        flag &= ((ratio >= ratio[_cyclic(start, size, -shift)])
                 & (ratio >= ratio[_cyclic(start, size, shift)]))
    suspect = d.testable & (np.abs(d.deviation) > SUSPECT_FRACTION * threshold)
    bounds = _bounds([len(o) for o, _ in sections])
    flags = [flag[a:b] for a, b in bounds]
    again = []                                              # (section, its cluster)
    for k, (a, b) in enumerate(bounds):
        if suspect[a:b].sum() >= 4:
            cluster = _runs_of(suspect[a:b]) >= 4
            if cluster.any():
                again.append((k, cluster))
    if again:
        d2 = _split(_deviations(_predictions(
            [(*sections[k], ~suspect[slice(*bounds[k])]) for k, _ in again], absolute, wide=True),
            sigma, absolute), _bounds([len(sections[k][0]) for k, _ in again]))
        for (k, cluster), e in zip(again, d2, strict=True):
            # pass 1's pick stands unless its non-suspect neighbours clear it: its deviation from
            # them under half its pass-1 threshold (the clean point between two outliers)
            cleared = np.abs(e.deviation) < 0.5 * threshold[slice(*bounds[k])]
            retest = e.testable & ((e.excess > 1.0) | (flags[k] & ~cleared))
            flags[k] = np.where(cluster, retest, flags[k])
    return flags


def _turns(ordered: np.ndarray) -> np.ndarray:
    """(m,) float: the signed turn (radians, positive to the left: convex on a counter-clockwise
    section) of the outline at each ordered point, between its two neighbours."""
    a = ordered - np.roll(ordered, 1, axis=0)
    b = np.roll(ordered, -1, axis=0) - ordered
    return np.arctan2(a[:, 0] * b[:, 1] - a[:, 1] * b[:, 0], np.einsum("ij,ij->i", a, b))


#: A flagged point is a corner (see :func:`_corner`) when the line through the 2 nearest points
#: on one side misses it by less than this fraction of its deviation from the local cubic ...
CORNER_FRACTION = 0.25
#: ... and by less than this many times that line's noise (sigma x its amplification), where the
#: outline turns by more than this at the point. Measured: the blunt trailing edge's flagged
#: corners turn it by 134-161 degrees; the planted outliers a 90-degree bound cleared (2-3 of the
#: bench's 165 edge outliers: a line along a cambered side or an edge arc misses by h^2 / R,
#: which an outlier can make up) by 90-91.
CORNER_NOISE_FACTOR = 4.0
CORNER_TURN = np.radians(120.0)


def _corner(ordered: np.ndarray, gaps, flag: np.ndarray, deviation: np.ndarray, sigma: float,
            turns: np.ndarray | None = None):
    """(m,) bool: the flagged points of one section that continue the run of points on one side
    of them: a corner, where two runs meet (a flat trailing edge's), not an outlier.

    The local cubic through the neighbours on both sides rounds a corner off, and its point is
    then 0.08-0.26 mm outside it (a NACA open trailing edge, ``bench/bench_foreign.py``: 9 of 11
    sections flagged). The line in chord length through the 2 nearest points on one side (not
    across a gap), extrapolated to the point, follows a straight run to its end, within
    :data:`CORNER_FRACTION` of the point's ``deviation``; an outlier on a smooth stretch is
    missed by both sides' lines by about its deviation. ``turns``: :func:`_turns` of
    ``ordered``, if already known.
    """
    m = len(ordered)
    out = np.zeros(m, dtype=bool)
    if m < 8:
        return out
    cut = np.zeros(m, dtype=bool)  # cut[i]: the step i -> i + 1 is a gap
    for i, _ in gaps:
        cut[i] = True
    turn = np.abs(_turns(ordered) if turns is None else turns)
    for i in np.flatnonzero(flag & (turn > CORNER_TURN)):  # the few flagged points
        for sign in (-1, 1):
            idx = (i + sign * np.arange(3)) % m  # the point, then its 2 neighbours on this side
            if cut[idx[:-1] if sign > 0 else idx[1:]].any():
                continue
            q = ordered[idx]
            h0, h1 = np.linalg.norm(q[0] - q[1]), np.linalg.norm(q[1] - q[2])
            w = np.array([1.0 + h0 / h1, -h0 / h1])  # the line through q1, q2 at q0
            tangent = (q[1] - q[2]) / h1
            r = q[0] - w @ q[1:]
            miss = abs(float(tangent[0] * r[1] - tangent[1] * r[0]))
            amplification = float(np.sqrt(1.0 + w @ w))
            if (miss < CORNER_FRACTION * abs(float(deviation[i]))
                    and miss < CORNER_NOISE_FACTOR * sigma * amplification + 1e-6):
                out[i] = True
    return out


#: A flagged point is taken for the shape, not debris (:func:`_repeated`), where the outline turns
#: outwards by more than this at it (or 1.5 times this over its two steps), ...
NOSE_TURN = np.radians(60.0)
#: ... each adjacent section turns as sharply within this fraction of the camber length of its
#: place, ...
NOSE_PLACE = 0.02
#: ... and it lies off its prediction by more than this (mm): a planted 0.05 mm outlier at a
#: well-probed edge does not.
NOSE_DEVIATION = 2 * GROSS_OUTLIER


def _repeated(places: list, flags: list, deviations: list, turns: list) -> list:
    """Per section (m,) bool: the flags that are the blade's shape, not debris: the point is more
    than :data:`NOSE_DEVIATION` off its prediction where the outline turns outwards sharply (by
    more than :data:`NOSE_TURN` at the point, or 1.5 times that over the two steps around it),
    and each adjacent section (the one, for an end section) turns as sharply at the same place
    (camber coordinates, each section's normalised to [0, 1], within :data:`NOSE_PLACE`): a nose
    resolved by one or two points there too.

    A nose probed with one or two points (a CMM program stepping evenly round the section, no
    extra points at the edges) is a corner to the local cubic: its tip 0.1-1.1 mm outside the
    prediction, the points beside it inside (the presets at 100-140 points a section: 12 and 5
    clean tips flagged at 140 on the compressor and the fan). An edge probed with the usual 9
    or more points turns by 22 degrees a step, 45 over two: this does not apply there. The
    ambiguity is real (an outlier at such a nose is not told from it), so these points are
    listed as unchecked instead.
    """
    n = len(flags)
    sharp = []
    for t in turns:
        two = t + np.maximum(np.roll(t, 1), np.roll(t, -1))
        sharp.append((t > NOSE_TURN) | (two > 1.5 * NOSE_TURN))
    out = []
    for k in range(n):
        hit = flags[k] & (np.abs(deviations[k]) > NOSE_DEVIATION) & sharp[k]
        for j in (k - 1, k + 1):
            if not hit.any():
                break
            if 0 <= j < n:
                there = places[j][sharp[j]]
                hit &= (np.abs(places[k][:, None] - there[None, :]) < NOSE_PLACE).any(axis=1)
        out.append(hit if n > 1 else np.zeros_like(hit))
    return out


def _bounds(sizes) -> list:
    """(start, stop) of consecutive parts of the given sizes."""
    stops = np.cumsum(sizes, dtype=np.int64)
    return [(int(b - m), int(b)) for m, b in zip(sizes, stops, strict=True)]


def _noise_estimate(d: SectionDeviations, start, size) -> float:
    """Probe noise (mm): 1.4826 x the median absolute deviation of ``deviation / amplification``
    over the balanced (2 + 2) windows, leaving out every point within 2 of one that the noise-free
    test flags (an outlier pulls its neighbours' deviations by up to 2/3 of its size, and a file
    with many outliers would otherwise raise the noise estimate and hide them). ``d`` over the
    points of every section, each point's section ``start`` and ``size``."""
    suspect = d.testable & (d.excess > 1.0)
    near = np.zeros(len(suspect), bool)
    for shift in range(-2, 3):
        near |= suspect[_cyclic(start, size, shift)]
    use = d.testable & d.balanced & ~near
    z = d.deviation[use] / d.amplification[use]
    if z.size < 8:
        return 0.0
    return float(1.4826 * np.median(np.abs(z - np.median(z))))


# --- the other sections' evidence --------------------------------------------------------------


def _cross_samples(sections):
    """The sections as seen by their neighbours: for each (ordered points, gaps, kept), the closed
    centripetal quintic through its kept ordered points, sampled nose to nose on each side at
    :data:`_CROSS_SAMPLES` cosine-spaced arc-length fractions.

    Returns, stacked over the S sections: samples (S, 2F, 2), ``bad`` (S, 2F) (inside a gap),
    ``spread`` (S, 2F) (the normal distance to the chord-length quintic through the same points,
    the interpolation's uncertainty between its points), the two noses (S, 2, 2), and ``near``
    (S, 2F) (inside a gap or the step on either side of it: step 6). Only the curves are fitted
    per section; their evaluation (``bspline._CurveStack``), the arc length and the sampling run
    on all at once.
    """
    n, g, f = len(sections), _CROSS_GRID, _CROSS_SAMPLES
    grid = np.arange(g) / g
    direction = np.empty((n, 2))
    bad_grid = np.zeros((n, g), bool)
    near_grid = np.zeros((n, g), bool)
    curves, chords, params = [], [], []
    for r, (q, gaps, kept) in enumerate(sections):
        p = q[kept]
        u = bspline.parameterize(p, closed=True, exponent=0.5)
        u1 = bspline.parameterize(p, closed=True, exponent=1.0)
        curves.append(bspline.interpolate_closed(p, u))
        chords.append(bspline.interpolate_closed(p, u1))
        params.append((np.append(u, 1.0), np.append(u1, 1.0)))
        a = int(np.argmax(_norm(p - p.mean(axis=0))))                # an end of the chord
        direction[r] = p[int(np.argmax(_norm(p - p[a])))] - p[a]     # towards the other end
        pos = np.cumsum(kept) - 1                                    # kept position of each point
        for i, j in gaps:                                            # a loop over gaps, not points
            a, b = pos[i] % len(u), (pos[j] + (not kept[j])) % len(u)
            for lo, hi, mask in ((u[a], u[b], bad_grid[r]),
                                 (u[(a - 1) % len(u)], u[(b + 1) % len(u)], near_grid[r])):
                hi = hi + 1.0 if hi <= lo else hi
                x = np.where(grid < lo, grid + 1.0, grid)
                mask |= (x > lo) & (x < hi)
    curves = bspline._CurveStack(curves)
    px, py = np.moveaxis(curves(np.broadcast_to(grid, (n, g)))[0], -1, 0)  # (S, G) each
    along = px * direction[:, :1] + py * direction[:, 1:]
    ends = np.stack([np.argmin(along, axis=1), np.argmax(along, axis=1)], axis=1)  # (S, 2)
    step_x, step_y = np.diff(px, axis=1, append=px[:, :1]), np.diff(py, axis=1, append=py[:, :1])
    cum = np.zeros((n, g + 1))
    np.cumsum(np.sqrt(step_x * step_x + step_y * step_y), axis=1, out=cum[:, 1:])
    length = cum[:, -1:]
    rows = np.arange(n)[:, None]
    # side 1 from the first nose to the second, side 2 back
    c0, c1 = cum[rows, ends], cum[rows, ends[:, ::-1]]
    c1 = c1 + np.where(ends[:, ::-1] <= ends, length, 0.0)
    fractions = 0.5 * (1.0 - np.cos(np.pi * (np.arange(f) / f)))
    x = (c0[:, :, None] + fractions * (c1 - c0)[:, :, None]).reshape(n, 2 * f)
    ext = np.concatenate([cum[:, :-1], cum[:, :-1] + length, 2 * length], axis=1)
    index = np.arange(2 * g + 1)
    at = np.stack([np.interp(x[r], ext[r], index) for r in range(n)])
    uu = np.mod(at / g, 1.0)
    (sx, sy), (dx, dy) = np.moveaxis(curves(uu, nus=(0, 1)), -1, 1)
    ox, oy = np.moveaxis(bspline._CurveStack(chords)(np.stack([
        np.interp(uu[r], u, u1) for r, (u, u1) in enumerate(params)]))[0], -1, 0)
    ox, oy = ox - sx, oy - sy
    spread = np.abs(ox * dy - oy * dx) / np.sqrt(dx * dx + dy * dy)
    lo = np.floor(at).astype(np.int64) % g
    hi = np.ceil(at).astype(np.int64) % g
    bad = np.take_along_axis(bad_grid, lo, 1) | np.take_along_axis(bad_grid, hi, 1)
    near = np.take_along_axis(near_grid, lo, 1) | np.take_along_axis(near_grid, hi, 1)
    noses = np.stack([px[rows, ends], py[rows, ends]], axis=-1)
    # a nose inside a gap is the curve's bridge across it, not the edge: the nose-to-nose
    # correspondence of such a section is off everywhere, so no sample of it predicts another
    lost = (bad_grid[rows, ends] | near_grid[rows, ends]).any(axis=1)
    bad[lost], near[lost] = True, True
    return np.stack([sx, sy], axis=-1), bad, spread, noses, near


@dataclass(frozen=True)
class _Curves:
    """Every section as seen by its neighbours (:func:`_cross_samples`), the sections' samples in
    the same order (by the noses: samples correspond by index); rows of a section without a curve
    (fewer than 8 kept points) are unused. ``kept`` per section the points in its curve, ``fitted``
    the rows as :func:`_cross_samples` returned them (reused where ``kept`` is unchanged)."""

    kept: list
    has: np.ndarray
    fitted: tuple
    samples: np.ndarray
    bad: np.ndarray
    spread: np.ndarray
    near: np.ndarray


def _section_curves(prepared, flags, previous: _Curves | None = None) -> _Curves:
    """The sections' curves without their ``flags`` (per section (m,) bool), ``prepared`` as in
    :func:`find_outliers`; only the sections whose flags differ from ``previous`` are refitted."""
    n, f = len(prepared), _CROSS_SAMPLES
    kept = [~flag for flag in flags]
    has = np.array([k.sum() >= 8 for k in kept])
    if previous is None:
        fitted = (np.zeros((n, 2 * f, 2)), np.zeros((n, 2 * f), bool), np.zeros((n, 2 * f)),
                  np.zeros((n, 2, 2)), np.zeros((n, 2 * f), bool))
        redo = has
    else:
        fitted = tuple(x.copy() for x in previous.fitted)
        redo = has & np.array([not np.array_equal(a, b) for a, b in zip(kept, previous.kept,
                                                                          strict=True)])
    redo = np.flatnonzero(redo)
    if redo.size:
        new = _cross_samples([(prepared[s][2], prepared[s][3], kept[s]) for s in redo])
        for x, y in zip(fitted, new, strict=True):
            x[redo] = y
    samples, bad, spread, noses, near = (x.copy() for x in fitted)
    if has.any():  # turn every section's samples to start at the first section's first nose
        ref = noses[np.argmax(has)]
        flip = has & (_norm(noses[:, 0] - ref[0]) > _norm(noses[:, 0] - ref[1]))
        for x in (samples, bad, spread, near):
            x[flip] = np.roll(x[flip], -f, axis=1)
    return _Curves(kept=kept, has=has, fitted=fitted, samples=samples, bad=bad, spread=spread,
                   near=near)


def _polyline_offsets(polys, qs):
    """Signed normal distance (positive outside a counter-clockwise polyline) of points from a
    closed polyline, and the index of the nearer end of the nearest segment, for pairs of
    polylines ``polys`` and point sets ``qs`` at once (one tree: each set sees only its own
    polyline). Returns offset and vertex over the point sets one after the other."""
    sizes = np.array([len(p) for p in polys], dtype=np.int64)
    counts = np.array([len(q) for q in qs], dtype=np.int64)
    poly, q = np.concatenate(polys), np.concatenate(qs)
    # a third coordinate apart by more than any distance within a pair keeps the pairs apart;
    # within a pair it adds exactly 0 to the squared distances
    # (column by column: a reduction over axis 0 of an (N, 2) array is ~15 times slower)
    extent = max(max(poly[:, j].max(), q[:, j].max()) - min(poly[:, j].min(), q[:, j].min())
                 for j in range(2))
    apart = 4.0 * float(extent) + 1.0
    tag = np.arange(len(polys)) * apart
    tree = cKDTree(np.column_stack([poly, np.repeat(tag, sizes)]), balanced_tree=False,
                   compact_nodes=False)                     # quicker to build, the same answers
    start = np.repeat(np.r_[0, np.cumsum(sizes)[:-1]], counts)
    n = np.repeat(sizes, counts)
    nearest = tree.query(np.column_stack([q, np.repeat(tag, counts)]))[1] - start
    best = np.full(len(q), np.inf)
    offset = np.zeros(len(q))
    vertex = nearest.copy()
    for shift in (-1, 0):                                   # the two segments at the vertex
        a = (nearest + shift) % n
        b = (a + 1) % n
        pa = poly[start + a]
        ab = poly[start + b] - pa
        t = np.clip(np.einsum("ij,ij->i", q - pa, ab)
                    / np.maximum(np.einsum("ij,ij->i", ab, ab), 1e-300), 0.0, 1.0)
        foot = pa + t[:, None] * ab
        dist = _norm(q - foot)
        normal = np.column_stack([ab[:, 1], -ab[:, 0]])
        normal /= np.maximum(_norm(normal), 1e-300)[:, None]
        closer = dist < best
        best = np.where(closer, dist, best)
        offset = np.where(closer, np.einsum("ij,ij->i", q - foot, normal), offset)
        vertex = np.where(closer, np.where(t < 0.5, a, b), vertex)
    return offset, vertex


def _lagrange(heights: np.ndarray, h: np.ndarray) -> np.ndarray:
    """(P, K): weights of the polynomials through values at ``heights`` (P, K), evaluated at
    ``h`` (P,)."""
    others = ~np.eye(heights.shape[1], dtype=bool)           # each weight's product over j != i
    num = np.where(others, (h[:, None] - heights)[:, None, :], 1.0)
    den = np.where(others, heights[:, :, None] - heights[:, None, :], 1.0)
    return np.prod(num / den, axis=2)


def _prediction(curves: _Curves, heights: np.ndarray, sets: np.ndarray, at: np.ndarray):
    """The cubics in height through the sections ``sets`` (P, 2c) at the heights ``at`` (P,):
    samples (P, 2F, 2), ``bad`` (any of them in a gap), spread (P, 2F) (their spreads weighted by
    ``|w|``), ``near`` (any of them at a gap), the amplification ``sqrt(1 + sum w^2)`` (P,), and
    the cubic's own error in height (P, 2F), estimated by the change to the quartic through the
    next section below or above the set as well (the smaller; 0 where neither has a sample
    there). (The smallest fourth divided difference of stencils of five of the six nearest
    sections, which no single section spoils, was tried: it let 8-16 clean points a blade be
    flagged at leading-edge bands of independent blades, and 29 -> 22 of 30 gap ends be found.)"""
    w = _lagrange(heights[sets], heights[at])
    cols = range(sets.shape[1])
    poly = sum(w[:, j, None, None] * curves.samples[sets[:, j]] for j in cols)
    spread = sum(np.abs(w[:, j, None]) * curves.spread[sets[:, j]] for j in cols)
    bad = np.logical_or.reduce(curves.bad[sets], axis=1)
    near = np.logical_or.reduce(curves.near[sets], axis=1)
    model = np.full(bad.shape, np.inf)
    for extra in (sets[:, 0] - 1, sets[:, -1] + 1):
        ok = (extra >= 0) & (extra < len(heights)) & (extra != at)
        ok[ok] = curves.has[extra[ok]]
        if not ok.any():
            continue
        five = np.concatenate([sets[ok], extra[ok, None]], axis=1)
        w5 = _lagrange(heights[five], heights[at[ok]])
        quartic = sum(w5[:, j, None, None] * curves.samples[five[:, j]] for j in range(5))
        change = np.where(curves.bad[extra[ok]], np.inf, _norm(quartic - poly[ok]))
        model[ok] = np.minimum(model[ok], change)
    model[~np.isfinite(model)] = 0.0
    return poly, bad, spread, near, np.sqrt(1.0 + np.sum(w**2, axis=1)), model


def _cross_tests(curves, heights, sets, at, points, sigma: float, absolute: float):
    """The cross-section test of point sets ``points`` (P of them, (m_p, 2) each), each against
    the prediction of its section ``at`` from the sections ``sets`` (:func:`_prediction`).
    Returns deviation, threshold (infinite where the prediction is inside a gap), the foot's sample
    index, ``near`` at the foot, and the threshold without the height-model term (step 8's: a
    section unlike its neighbours raises that term in their predictions as much as their
    deviations), each over the point sets one after the other."""
    poly, bad, spread, near, amplification, model = _prediction(curves, heights, sets, at)
    offset, vertex = _polyline_offsets(list(poly), points)
    row = np.repeat(np.arange(len(points)), [len(p) for p in points])
    deviation = np.where(bad[row, vertex], np.nan, offset)
    plain = np.maximum.reduce([np.full(len(row), CROSS_FLOOR * absolute),
                               CROSS_NOISE_FACTOR * sigma * amplification[row],
                               CROSS_MODEL_FACTOR * spread[row, vertex]])
    limit = np.maximum(plain, CROSS_HEIGHT_FACTOR * model[row, vertex])
    good = np.isfinite(deviation)
    return (np.where(good, deviation, 0.0), np.where(good, limit, np.inf), vertex,
            near[row, vertex], np.where(good, plain, np.inf))


def _fallback_sets(cover, s: int, at: np.ndarray):
    """For points of section ``s`` at samples ``at``, the nearest :data:`CROSS_SECTIONS` sections
    on either side whose samples cover that place (``cover`` (n, 2F) bool). Returns (len(at),
    2 c) int, in height order, and (len(at),) bool: which points have them."""
    c = CROSS_SECTIONS
    sets, ok = [], np.ones(len(at), bool)
    for ks in (np.arange(s - 1, -1, -1), np.arange(s + 1, len(cover))):
        if len(ks) < c:
            return np.zeros((len(at), 2 * c), np.int64), np.zeros(len(at), bool)
        hits = cover[ks][:, at]                              # (len(ks), len(at)), nearest first
        rank = np.cumsum(hits, axis=0)
        ok &= rank[-1] >= c
        sets.append(np.stack([ks[np.argmax(hits & (rank == r), axis=0)]
                              for r in range(1, c + 1)], axis=1))
    below, above = sets
    return np.concatenate([below[:, ::-1], above], axis=1), ok


def _fallback(curves: _Curves, own, points, heights, untested, sigma: float, absolute: float):
    """Step 6: the cross-section test of the points that the adjacent sections leave untested or
    test poorly (the nearest sample of their prediction in or next to an adjacent section's gap):
    each point predicted from the nearest :data:`CROSS_SECTIONS` sections on either side that
    cover its place, the same cubic in height (uneven spacing: the Lagrange weights).

    ``own`` as in :func:`_cross_deviations`, ``points`` each section's ordered points,
    ``untested`` per section (m,) bool (the points to test) or None. Returns per section None or
    (deviation, threshold, vertex, nearest (m, 2): the sections next to it in the prediction,
    threshold without the height-model term), over all its points, an infinite threshold where
    the point is not tested here.
    """
    n = len(points)
    c = CROSS_SECTIONS
    bad = curves.near.copy()
    for shift in range(1, _FALLBACK_MARGIN + 1):
        bad |= np.roll(curves.near, shift, axis=1) | np.roll(curves.near, -shift, axis=1)
    cover = curves.has[:, None] & ~bad
    jobs = []                                               # (section, its points, sections)
    for s, need in enumerate(untested):
        if need is None or own[s] is None or not need.any():
            continue
        idx = np.flatnonzero(need)
        sets, ok = _fallback_sets(cover, s, own[s][idx])
        idx, sets = idx[ok], sets[ok]
        if len(idx):
            keys, which = np.unique(sets, axis=0, return_inverse=True)
            for g, key in enumerate(keys):
                jobs.append((s, idx[which.ravel() == g], key))
    out = [None] * n
    if not jobs:
        return out
    deviation, threshold, where, _, plain = _cross_tests(
        curves, heights, np.array([key for *_, key in jobs]), np.array([s for s, *_ in jobs]),
        [points[s][idx] for s, idx, _ in jobs], sigma, absolute)
    stop = 0
    for s, idx, key in jobs:
        if out[s] is None:
            m = len(points[s])
            out[s] = (np.zeros(m), np.full(m, np.inf), np.zeros(m, np.int64),
                      np.full((m, 2), -1, np.int64), np.full(m, np.inf))
        part = slice(stop, stop + len(idx))
        stop += len(idx)
        for x, value in zip(out[s], (deviation[part], threshold[part], where[part],
                                     key[[c - 1, c]], plain[part]), strict=True):
            x[idx] = value
    return out


def _cross_deviations(prepared, heights, curves: _Curves, sigma: float, absolute: float):
    """Each point's deviation from its section as predicted by the sections around it.

    ``prepared`` as in :func:`find_outliers`, ``heights`` theirs, ``curves`` their curves
    (:func:`_section_curves`). Returns per section (deviation, threshold, position, nearest, the
    threshold without the height-model term), each (m,) or None where the section is not tested
    (an infinite threshold for a point not tested);
    ``position`` is the foot's sample index (sections' samples correspond by index), ``nearest``
    (m, 2) the sections next to the point in its prediction (the adjacent ones, or those of
    :func:`_fallback`); and per section the sample index of each of its points on its own samples
    (None where it has none).
    """
    n = len(prepared)
    c = CROSS_SECTIONS
    points = [x[2] for x in prepared]
    mine = np.flatnonzero(curves.has)
    # where each section's own points sit along its samples (for comparing sections by place)
    own = [None] * n
    if mine.size:
        vertex = _polyline_offsets(list(curves.samples[mine]), [points[k] for k in mine])[1]
        for k, v in zip(mine, np.split(vertex, np.cumsum([len(points[k]) for k in mine])[:-1]),
                        strict=True):
            own[k] = v
    untested = [None if x is None else np.ones(len(x), bool) for x in own]
    out = [None] * n
    # the sections with c sections on either side: from the adjacent ones
    tested = np.array([s for s in range(c, n - c) if curves.has[s - c:s + c + 1].all()],
                      dtype=np.int64)
    if tested.size:
        sets = tested[:, None] + np.r_[-c:0, 1:c + 1]
        results = _cross_tests(curves, heights, sets, tested, [points[s] for s in tested],
                               sigma, absolute)
        stops = np.cumsum([len(points[s]) for s in tested])[:-1]
        for s, deviation, threshold, where, by_gap, plain in zip(
                tested, *(np.split(x, stops) for x in results), strict=True):
            untested[s] = by_gap
            out[s] = (deviation, threshold, where, np.tile([s - 1, s + 1], (len(where), 1)),
                      plain)
    # step 6: the points at or next to an adjacent section's gap, from the sections that cover
    # the place
    extra = _fallback(curves, own, points, heights, untested, sigma, absolute)
    for s, e in enumerate(extra):
        if e is None:
            continue
        if out[s] is None:
            out[s] = e
        else:
            use = e[1] < out[s][1]                      # the tighter test of the two
            out[s] = tuple(np.where(use[:, None] if a.ndim == 2 else use, b, a)
                           for a, b in zip(out[s], e, strict=True))
    return out, own


def _around(own, values, sections: np.ndarray, position: np.ndarray):
    """For points whose neighbour in a prediction is section ``sections[i]`` and whose foot is
    sample ``position[i]``: that section's ``values`` (per section, one per point) at its 4
    points nearest the place by sample index (2 before, 2 after, round the section), (N, 4), and
    (N,) bool: which points have such a section (one with its own points placed, ``own``)."""
    f2 = 2 * _CROSS_SAMPLES
    size = np.array([0 if o is None else len(o) for o in own], dtype=np.int64)
    start = np.r_[0, np.cumsum(size)[:-1]]
    placed = [k for k, o in enumerate(own) if o is not None]
    order = [np.argsort(own[k], kind="stable") for k in placed]
    # one sorted key for all sections: section * 2F + sample index
    key = np.concatenate([k * f2 + own[k][o] for k, o in zip(placed, order, strict=True)])
    value = np.concatenate([values[k][o] for k, o in zip(placed, order, strict=True)])
    valid = (sections >= 0) & (sections < len(own))
    valid[valid] = size[sections[valid]] > 0
    k = sections[valid]
    at = np.searchsorted(key, k * f2 + position[valid]) - start[k]
    return value[start[k, None] + (at[:, None] + np.arange(-2, 2)) % size[k, None]], valid


def _cross_clears(cross, own, flags, absolute: float) -> list:
    """The in-section flags that the other sections clear (step 7): per section (m,) bool, the
    flagged points whose cross-section deviation is under :data:`CROSS_CLEARS` ``* absolute``
    where no section next to the point in its prediction has a flagged point at that place (left
    out of its curve, which is then off there)."""
    out = [np.zeros(len(flag), bool) for flag in flags]
    tested = [s for s, (c, flag) in enumerate(zip(cross, flags, strict=True))
              if c is not None and flag.any()]
    if not tested:
        return out
    # every such section's points at once
    clear = np.concatenate([flags[s] & np.isfinite(cross[s][1])
                            & (np.abs(cross[s][0]) < CROSS_CLEARS * absolute) for s in tested])
    position = np.concatenate([cross[s][2] for s in tested])
    nearest = np.concatenate([cross[s][3] for s in tested])
    for col in range(nearest.shape[1]):
        around, valid = _around(own, flags, nearest[:, col], position)
        clear[np.flatnonzero(valid)[around.any(axis=1)]] = False
    for s, part in zip(tested, np.split(clear, np.cumsum([len(flags[s]) for s in tested])[:-1]),
                       strict=True):
        out[s] = part
    return out


def _cross_flags(cross, own, inside):
    """The cross-section stage's outliers: a point beyond its threshold that is the strongest
    within 2 points in its section and stronger than the adjacent sections' points at the same
    place (an outlier there bends this section's prediction by 2/3 of its size). ``inside``: per
    section the in-section ratio ``|deviation| / threshold``."""
    # an adjacent section's point explains this one if its cross-section ratio is as large, or
    # its in-section ratio 2/3 as large (its outlier moves this prediction by 2/3 of its size)
    ratios = []
    for c, r_in in zip(cross, inside, strict=True):
        r_in = r_in / CROSS_EXPLAINS
        ratios.append(r_in if c is None else np.maximum(r_in, np.abs(c[0]) / c[1]))
    tested = [c for c in cross if c is not None]
    if not tested:
        return [None] * len(cross)
    # every tested section's points at once
    sizes = np.array([len(c[0]) for c in tested])
    start, size = np.repeat(np.r_[0, np.cumsum(sizes)[:-1]], sizes), np.repeat(sizes, sizes)
    r = np.concatenate([np.abs(c[0]) / c[1] for c in tested])
    position = np.concatenate([c[2] for c in tested])
    nearest = np.concatenate([c[3] for c in tested])
    flag = r > 1.0
    for shift in (1, 2):
        flag &= (r >= r[_cyclic(start, size, -shift)]) & (r >= r[_cyclic(start, size, shift)])
    for col in range(nearest.shape[1]):
        around, valid = _around(own, ratios, nearest[:, col], position)
        flag[valid] &= r[valid] > around.max(axis=1)
    parts = iter(np.split(flag, np.cumsum(sizes)[:-1]))
    return [None if c is None else next(parts) for c in cross]


def _mismatched(cross, prepared, heights) -> list[tuple[int, float, float, float]]:
    """Step 8: the sections unlike their neighbours. A run of adjacent sections whose points
    deviate from the cross-section prediction (``cross``, :func:`_cross_deviations`) by a median
    of more than :data:`MISMATCH_RATIO` thresholds has one near it: a section whose curve is far
    from its neighbours' bends their predictions (by 2/3 of its offset), and its own points may
    be right (a section measured on one side only) or, where its shape is far from theirs, less
    off than a neighbour's (the samples' correspondence fails). So the culprit, within
    :data:`CROSS_SECTIONS` of the run, is the section that, left out, leaves the others there
    consistent: each section's area and centroid (over the sections' median size and its
    square) against the cubic in height through its 4 nearest other sections, measures linear
    in the sections that need no correspondence. Returns per run (index into ``prepared``, its
    area's relative and its centroid's offset (mm) from that prediction, the run's largest
    |deviation| (mm))."""
    n = len(cross)
    ratio = np.zeros(n)
    for k, c in enumerate(cross):
        if c is not None and np.isfinite(c[4]).sum() > _WINDOW:
            ok = np.isfinite(c[4])
            ratio[k] = float(np.median(np.abs(c[0][ok]) / c[4][ok]))
    high = np.flatnonzero(ratio > MISMATCH_RATIO)
    runs = [r for r in np.split(high, np.flatnonzero(np.diff(high) > 1) + 1) if r.size]
    if not runs:
        return []
    # area and centroid of each ordered polygon
    shape = np.array([(_signed_area(q), *_polygon_centroid(q)) for _, _, q, _ in prepared])
    size = float(np.median([np.ptp(q, axis=0).max() for _, _, q, _ in prepared]))
    unit = np.array([size * size, size, size])

    def predicted(j: int, without: int) -> np.ndarray:
        """Section j's shape from the 4 sections nearest it (2 + 2 where there are), not
        ``without``."""
        near = sorted(sorted((i for i in range(n) if i not in (j, without)),
                             key=lambda i: (abs(i - j), i))[:4])
        return _lagrange(heights[near][None, :], heights[[j]])[0] @ shape[near]

    out = []
    for run in runs:
        reach = range(max(int(run[0]) - CROSS_SECTIONS, 0),
                      min(int(run[-1]) + CROSS_SECTIONS + 1, n))
        left_out = [sum(float(np.linalg.norm((shape[j] - predicted(j, k)) / unit))
                        for j in reach if j != k) for k in reach]
        k = reach[int(np.argmin(left_out))]
        expected = predicted(k, k)
        largest = max(float(np.max(np.abs(cross[r][0][np.isfinite(cross[r][1])]))) for r in run)
        out.append((k, float(shape[k, 0] / expected[0] - 1.0),
                    float(np.linalg.norm(shape[k, 1:] - expected[1:])), largest))
    return out


def _ordered(uv: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """A section's points in order round it and their camber coordinates (the cached ordering)."""
    order, _, t = _order(_as_points2(uv, "points2"))
    return uv[order], t


def find_outliers(measurement, *, absolute: float = ABSOLUTE_THRESHOLD,
                  noise: float | None = None) -> OutlierReport:
    """Find the gross outliers of every section of a measurement.

    Parameters
    ----------
    measurement : Measurement
        As read (``bladerepair.io.measurement.read_measurements``), probe radius compensated.
    absolute : float
        Smallest flagged deviation with a regular window (mm).
    noise : float, optional
        Probe noise (mm); by default estimated from the measurement itself.

    Returns
    -------
    OutlierReport

    Notes
    -----
    Sections are ordered as the repair orders them (all at once, ``section._order_sections``, and
    cached for the repair); a section that cannot be ordered is skipped here (the repair then
    says why). Each stage runs on every point of every section at once (one batch of predictions
    for all sections and one of the leave-two-out variants of the points beyond their threshold,
    one tree for all polyline offsets); only each section's two closed quintics of the
    cross-section stage are per section.
    """
    frame = measurement.frame
    prepared = []
    untested = []
    planar = [frame.to_plane(p)[0] for p in measurement.points]
    _order_sections(planar)  # all at once into the ordering cache, which the loop then reads
    not_intact = np.array([st != "intact" for st in measurement.status], dtype=bool)
    places = []
    for s in range(measurement.n_sections):
        uv = planar[s]
        try:
            order = order_points(uv)
        except Exception:  # noqa: BLE001 - the repair names the problem; here: not tested
            untested.append(int(measurement.section_ids[s]))
            continue
        if len(order) < _WINDOW + 1:
            untested.append(int(measurement.section_ids[s]))
            continue
        ordered = uv[order]
        camber = _ordered(uv)[1]
        # An intact section has no gap by definition; the gap finder's nose rule (a step that
        # turns the outline by > 120 degrees) fires on an outlier at a small edge, which would
        # cut the windows there and hide it.
        # A defective section's gaps are those its intact neighbours do not share (a blunt
        # trailing edge's corners are "gaps" on every section: section.defect_gaps).
        if measurement.status[s] == "intact":
            gaps = []
        elif measurement.status[s] == "defective":
            gaps = defect_gaps(ordered, camber,
                               [_ordered(planar[k]) for k in nearest_intact(not_intact, s)])
        else:
            gaps = find_gaps(ordered)
        prepared.append((s, order, ordered, gaps))
        places.append(camber_fractions(camber))   # where its points are, to compare sections
    if not prepared:
        return OutlierReport(outliers=(), noise=0.0 if noise is None else float(noise),
                             n_points=int(measurement.n_points), n_tested=0,
                             untested_sections=tuple(untested))
    # the in-section stage: every point of every section in one batch
    sizes = [len(ordered) for _, _, ordered, _ in prepared]
    bounds = _bounds(sizes)
    start = np.repeat([a for a, _ in bounds], sizes)
    size = np.repeat(sizes, sizes)
    # every point's variants (for the reach); the test uses those of the points beyond their
    # threshold at zero noise only (:func:`_predictions`)
    every = _predictions([(ordered, gaps, None) for _, _, ordered, gaps in prepared], absolute,
                         every=True)
    beyond = _beyond(every[0], absolute)
    variants = every[:1] + [{**v, "ok": v["ok"] & beyond} for v in every[1:]]
    if noise is None:
        sigma = _noise_estimate(_deviations(variants, 0.0, absolute), start, size)
    else:
        sigma = float(noise)
    d = _deviations(variants, sigma, absolute)
    threshold = d.threshold(sigma)
    reach = _reach(every, sigma, absolute)
    flags = _flags([(ordered, gaps) for _, _, ordered, gaps in prepared], d, threshold, start,
                   size, sigma, absolute)
    turns = [_turns(ordered) for _, _, ordered, _ in prepared]
    flags = [f & ~_corner(ordered, gaps, f, d.deviation[a:b], sigma, turns=t)
             for (_, _, ordered, gaps), f, (a, b), t in zip(prepared, flags, bounds, turns,
                                                            strict=True)]
    shape = _repeated(places, flags, [d.deviation[a:b] for a, b in bounds], turns)
    flags = [f & ~x for f, x in zip(flags, shape, strict=True)]
    n_tested = int(d.testable.sum())
    heights = np.array([measurement.heights[s] for s, *_ in prepared], dtype=np.float64)
    curves = _section_curves(prepared, flags)
    cross, own = _cross_deviations(prepared, heights, curves, sigma, absolute)
    cleared = _cross_clears(cross, own, flags, absolute)
    if any(x.any() for x in cleared):  # back into the neighbours' curves, and tested again
        flags = [f & ~x for f, x in zip(flags, cleared, strict=True)]
        curves = _section_curves(prepared, flags, curves)
        cross, own = _cross_deviations(prepared, heights, curves, sigma, absolute)
    inside = np.where(d.testable, np.abs(d.deviation) / threshold, 0.0)
    extras = _cross_flags(cross, own, [inside[a:b] for a, b in bounds])
    # step 8: a section unlike its neighbours bends their predictions (by 2/3 of its offset), so
    # near it the cross-section stage flags nothing
    mismatched = _mismatched(cross, prepared, heights)
    unreliable = {k for m in mismatched
                  for k in range(m[0] - CROSS_SECTIONS - 1, m[0] + CROSS_SECTIONS + 2)}
    outliers = []
    unchecked = []
    for k, ((s, order, *_), (a, b), flag, c, extra) in enumerate(zip(prepared, bounds, flags, cross,
                                                                     extras, strict=True)):
        deviation, limit = d.deviation[a:b], threshold[a:b]
        # the reach: the smallest outlier, of the worse sign, either stage flags at each point
        # (infinite: not tested)
        smallest = reach[a:b]
        if c is not None and k not in unreliable:
            smallest = np.minimum(smallest, c[1] + np.abs(c[0]))
        # the shape puts these points this far off: an outlier there is not told from it
        smallest = np.where(shape[k], np.maximum(smallest, np.abs(deviation)), smallest)
        if extra is not None and k not in unreliable:
            deviation = np.where(flag, deviation, c[0])
            limit = np.where(flag, limit, c[1])
            flag = flag | (extra & ~shape[k])
        blind = ((smallest > GROSS_OUTLIER) | shape[k]) & ~flag   # (a flagged point is reported)
        if blind.any():
            unchecked.append(Unchecked(
                section_id=int(measurement.section_ids[s]),
                rows=tuple(sorted(int(r) for r in measurement.rows[s][order[blind]])),
                largest=float(smallest[blind].max())))
        for i in np.flatnonzero(flag):
            index = int(order[i])
            outliers.append(Outlier(
                section_id=int(measurement.section_ids[s]), index=index,
                row=int(measurement.rows[s][index]), deviation=float(deviation[i]),
                threshold=float(limit[i])))
    outliers.sort(key=lambda o: o.row)
    alone = tuple(int(measurement.section_ids[s]) for (s, *_), c in zip(prepared, cross,
                                                                          strict=True) if c is None)
    return OutlierReport(outliers=tuple(outliers), noise=sigma,
                         n_points=int(measurement.n_points), n_tested=n_tested,
                         untested_sections=tuple(untested), in_section_only=alone,
                         mismatched=tuple(Mismatch(int(measurement.section_ids[prepared[k][0]]), *x)
                                          for k, *x in mismatched),
                         unchecked=tuple(unchecked))


def without_outliers(measurement, report: OutlierReport):
    """A copy of the measurement without the reported outliers.

    Heights are recomputed from the remaining points. Raises
    :class:`~bladerepair.errors.InputError` if a section would be left with fewer points than a
    section needs (:data:`bladerepair.io.measurement.MIN_POINTS_PER_SECTION`).
    """
    from bladerepair.errors import InputError
    from bladerepair.io.measurement import MIN_POINTS_PER_SECTION, Measurement

    if not report.outliers:
        return measurement
    drop: dict[int, list[int]] = {}
    for o in report.outliers:
        drop.setdefault(o.section_id, []).append(o.index)
    points, normals, rows, heights = [], [], [], []
    label = measurement.path or "measurement"
    for s in range(measurement.n_sections):
        sid = int(measurement.section_ids[s])
        keep = np.ones(len(measurement.points[s]), bool)
        keep[drop.get(sid, [])] = False
        if keep.sum() < MIN_POINTS_PER_SECTION:
            raise InputError(
                f"{label}: section {sid}: dropping its {int((~keep).sum())} outliers leaves "
                f"{int(keep.sum())} points, fewer than the {MIN_POINTS_PER_SECTION} a section needs; "
                "re-measure the section")
        p = measurement.points[s][keep]
        points.append(p)
        q = measurement.normals[s]
        normals.append(None if q is None else q[keep])
        rows.append(measurement.rows[s][keep])
        heights.append(float(np.mean(p @ measurement.frame.axis)))
    return Measurement(path=measurement.path, frame=measurement.frame,
                       section_ids=measurement.section_ids, heights=np.array(heights),
                       status=measurement.status, points=tuple(points), normals=tuple(normals),
                       rows=tuple(rows), comments=measurement.comments)
