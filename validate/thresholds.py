"""Every threshold of the validator, in one place, with its unit and what it bounds.

Two tables:

- :class:`Thresholds` decides pass/fail of the checks on a rendered stereo pair
  (``report.json`` copies it under ``"thresholds"``, so a report says what it was judged by).
- :class:`RegressionTolerances` decides whether a re-rendered Figure 4 and its numbers still
  match the golden copies under ``tests/golden/``.

Change a value here and nowhere else; ``docs/validate.md`` explains the choices.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass


@dataclass(frozen=True)
class Thresholds:
    """Pass/fail limits of the checks of one scenario (see ``validate.checks``)."""

    #: Pixels. |detected marker centroid - ground-truth projection in the sidecar|, Euclidean,
    #: per camera (check 2). Measured on the single-pass renders (3 x 3
    #: supersampling) of the six shipped pairs: 0.063-0.093 px at worst per pair at full size,
    #: 0.063-0.149 px at the CI size 480 x 180 (docs/validate.md).
    detection_px: float = 0.3
    #: Pixels. |projection of the feature by the camera the validator was given - the
    #: observation stored in the sidecar|: the cameras under test reproduce the renderer's.
    #: The root finder polishes its roots to rounding level, so a right camera gives
    #: ~1e-13 px (the golden report: 2e-14 px at worst).
    reprojection_px: float = 1e-5
    #: Pixels. Epipolar distance (both the ``v`` residual and the perpendicular distance) of a
    #: ground-truth image point from the curve of its ground-truth partner, both directions.
    #: This tests the geometry alone: ~1e-6 px or better is expected.
    epipolar_truth_px: float = 1e-4
    #: Pixels. Perpendicular distance of a detected image point from the epipolar curve of
    #: its detected partner, both directions: the whole chain, renderer included. (The ``v``
    #: residual is reported too but not judged: where the curve is steep it multiplies the
    #: ``u`` error by the slope and says nothing about the geometry.)
    epipolar_detected_px: float = 0.5
    #: Multiple of the expected RMS. The aggregate epipolar check (``epipolar_detected_rms``):
    #: the RMS of all detected perpendicular distances, both directions, must be at most
    #: this many times the RMS that the detection noise measured in the same images
    #: predicts for right cameras (``validate.checks._rms_check``). Under independent
    #: Gaussian noise ``N * (RMS / expected)^2`` is about chi-square with ``N`` (the features,
    #: the two directions being nearly the same measurement) degrees of freedom: a factor of
    #: 3 is exceeded with probability < 1e-5 for N >= 3 (= ``min_features``), and leaves
    #: room for the detector's bias, which is not independent noise.
    epipolar_rms_factor: float = 3.0
    #: Pixels per coordinate: the smallest detection noise assumed by the aggregate check,
    #: the detector's accuracy on ideal synthetic discs (docs/validate.md: within 0.03 px;
    #: 0.02 px RMS), so that an unusually lucky set of detections does not shrink the limit
    #: below what the detector can do.
    detection_noise_floor_px: float = 0.02
    #: Relative. |triangulated point from ground-truth image points - known 3D point| /
    #: depth in camera 1: tests structure recovery (Eq. 11) alone.
    structure_truth_relative: float = 1e-6
    #: Multiple of the first-order error bound. A point triangulated from *detected* image
    #: points passes when its 3D error is at most this many times
    #: ``sum_c |d p / d x_c| * detection_px`` over the image coordinates ``x_c`` used by
    #: Eq. 11 (``u1, v1, u2``): the largest error that detections within ``detection_px``
    #: of the truth can cause, to first order. (Depth resolution varies with the baseline
    #: along the trajectory, so a fixed relative threshold would be either loose or wrong.)
    #: A point from a detection cut by the image edge has that camera's coordinates off by
    #: the marker's footprint as well; that widening (``cut_bound_m``) is added unscaled.
    structure_detected_bound_factor: float = 1.0
    #: Minimum number of features seen and detected in both images for a scenario to pass.
    min_features: int = 3
    #: Relative. Table 1 check (``validate.table1``): the row's depth ``z_w`` and epipolar
    #: curve ``v_k2`` against the general solver (Eq. 11, Eqs. 14-16) at the same
    #: correspondence, ``|row - general| / max(|general|, scale)`` (scale: the feature's
    #: depth for ``z_w``, camera 2's height for ``v_k2``), at the ground-truth and at the
    #: detected correspondence. Both are exact identities (ERRATA: <= 7e-14 on exact
    #: correspondences), so anything above rounding level is a wrong row or wrong parameters.
    table1_relative: float = 1e-9
    #: Multiple of the detection-driven bound. The row's values at the *detected*
    #: correspondence pass when ``|z_w - z_true| <= factor * sum_c |d z_w / d x_c| *
    #: detection_px`` (``x = u1, u2``; the rows' depths do not use ``v1``) and ``|v_k2(u1, v1,
    #: u2) - v2_detected| <= factor * (sum_c |d v_k2 / d x_c| + 1) * detection_px`` (``x = u1,
    #: v1, u2``; the 1 is the detected ``v2``'s own error).
    table1_detected_bound_factor: float = 1.0

    def as_dict(self) -> dict:
        return asdict(self)


@dataclass(frozen=True)
class RegressionTolerances:
    """Limits of the comparison of a re-rendered figure / report against its golden copy."""

    #: 8-bit levels. A pixel "differs" when any channel differs by more than this:
    #: below it a difference is sub-visible (renderer noise, antialiasing, PNG rounding).
    pixel_levels: int = 24
    #: Fraction of the figure's pixels allowed to differ (see ``pixel_levels``). A curve
    #: moved by one pixel changes ~1% of the pixels of a small figure; a shifted panorama,
    #: tens of percent.
    max_differing_fraction: float = 0.002
    #: Structural similarity (SSIM on the grey image, 7x7 Gaussian window, sigma 1.5),
    #: mean over the figure: must stay at or above this.
    min_ssim: float = 0.95
    #: Structural similarity of the worst 16x16 tile: a local change (a moved curve, a
    #: moved label) drops it well below this while the mean barely moves.
    min_tile_ssim: float = 0.80
    #: Pixels. Detected positions, ground-truth positions and epipolar distances of the
    #: report may move by this much (absolute) between a run and the golden numbers.
    pixel_abs: float = 0.02
    #: Metres, relative to depth: structure errors may move by this much.
    structure_relative: float = 1e-3
    #: Dense checks (``tests/golden/dense.json``): fractions of judged pixels within the
    #: photometric tolerance may move by this much (absolute).
    dense_fraction_abs: float = 0.01
    #: Pixels: the dense misalignment (check 3) may move by this much per direction.
    dense_misalignment_px: float = 0.01
    #: Relative: counts of judged pixels and correspondences may change by this fraction.
    dense_count_relative: float = 0.01
    #: Cells: the worst dense consistency ratio (check 4) may move by this much.
    dense_consistency_cells: float = 0.05
    #: Geometry-only numbers (``*_truth*``, ``reprojection``) are compared as "still below
    #: their threshold" rather than by value: they sit at rounding level (~1e-13 px) and
    #: change with the BLAS, not with the geometry.

    def as_dict(self) -> dict:
        return asdict(self)


@dataclass(frozen=True)
class DenseThresholds:
    """Pass/fail limits of the dense checks (``validate.dense``; docs/validate.md, "Dense checks")."""

    #: Pixels. Check 1: every ground-truth point (``render.dense``), projected by the camera
    #: under test (``PushbroomCamera.project``), lands on its own pixel centre: the nearest
    #: root's ``hypot(u - column, v - row)``. The point lies on the pixel's ray to rounding
    #: (~1e-15 m), so a right camera gives ~1e-12 px; the issue asks for 1e-6.
    reprojection_px: float = 1e-6
    #: Pixels. Check 2: every visible correspondence ``(u2, v2)`` lies on the epipolar curve of
    #: its pixel (``pushbroom.curve_at``: ``|v2 - v2_curve(u2)|``, which bounds the
    #: perpendicular distance), both ways, with the cameras under test.
    epipolar_px: float = 1e-6
    #: Pixels. The dense figure's header prints a worst value of checks 1 and 2 below this as
    #: "< 1e-08": there it is the root solver's last bits (``project`` stops within
    #: ``TOL.root_u`` = 1e-9 columns, which the curves' slopes turn into up to ~1e-8 px), and its
    #: digits change with the BLAS or the solver, not the geometry. ``report.json`` keeps the
    #: value; the golden numbers compare these checks as pass / fail (``RegressionTolerances``).
    figure_floor_px: float = 1e-8
    #: Linear intensity (luminance, 0..1). Check 3: a judged pixel "agrees" when
    #: ``|Y2(u2, v2) - Y1(u1, v1)|`` is at most this: 1 % of white, about 5 8-bit sRGB levels in
    #: the room's mid-greys. (Bilinear sampling of image 2 and the different footprints of the
    #: two pixels on the surface leave residuals of this order on fine texture.)
    photometric_tolerance: float = 0.01
    #: Fraction. Check 3's gross test (a wrong image, another scene): of the judged pixels that
    #: do not agree by chance, at least this fraction must agree, i.e. ``(fraction_within -
    #: chance) / (1 - chance)``, where ``chance`` is the fraction within the tolerance with
    #: image 2 sampled ``chance_shift_px`` away (``validate.dense_checks.chance_fraction``).
    #: Measured 2026-12-20 with right cameras: 0.51-0.72 over the 12 directions of the six
    #: shipped pairs at 480 x 180 (fraction within 0.68-0.83, chance 0.34-0.48), 0.34-0.35 on
    #: the multiscale granite pairs of a dataset at 320 x 192 (fraction within 0.46-0.48, which
    #: failed the former fixed minimum fraction of 0.5; chance 0.19); image 2 flipped (a wrong
    #: image) gives below 0 (fraction 0.015-0.07); a one-pixel shift 0.13-0.43, so the
    #: misalignment below is the real test.
    photometric_min_above_chance: float = 0.2
    #: Pixels. The displacement of image 2's samples that gives the chance level: beyond the
    #: texture's correlation, within the same surface's brightness.
    chance_shift_px: float = 4.0
    #: Pixels. Check 3 may compare both images smoothed by a Gaussian of this sigma (judging
    #: only pixels whose 3-sigma support lies on one object in both). 0 = not smoothed:
    #: measured on fig4a at the CI size, smoothing by 0.7-1.5 px *raised* the median residual
    #: from 1e-5 to 2e-3-5e-3 (the same image-space kernel covers different surface areas in
    #: the two cameras) and did not lower the right cameras' misalignment.
    smoothing_sigma_px: float = 0.0
    #: Pixels. Check 3: the misalignment of image 2 against the correspondence, the median over
    #: the tiles of image 1 of each tile's robustly fitted shift
    #: (``validate.dense.tile_misalignment``), must stay at or below this. A wrong camera
    #: shifts most tiles by a smooth field; a bias of the fit on some texture shifts a few.
    #: Measured at the CI size (docs/validate.md): right cameras 0.012-0.041 px over the 12
    #: directions of the six shipped pairs; a one-pixel shift of image 2 0.98-1.06 px (found
    #: to 6 %); fig4a's camera 2 off by a fifth of what the markers catch: 0.045-0.26 px.
    misalignment_px: float = 0.06
    #: Tiles (columns, rows) of image 1 for the misalignment, and the judged pixels a tile
    #: needs to count.
    misalignment_tiles: tuple = (6, 3)
    min_tile_pixels: int = 300
    #: Check 3's threshold follows the image where it cannot measure ``misalignment_px``:
    #: a direction whose tiles measure their shift to ``noise`` px per axis
    #: (``validate.dense_checks.tile_noise``: the scatter of each tile's four quadrants, the
    #: median over the tiles) is judged at ``max(misalignment_px, this x noise)``. A right
    #: render's median tile shift is ~1.18 x noise (the median of a Rayleigh distribution),
    #: spread by ~0.25 x noise over 14-18 tiles; measured 0.7-1.6 x over the 12 directions of
    #: the six shipped pairs at 480 x 180 and tiny.toml (no antialiasing) at 160 x 96.
    misalignment_noise_factor: float = 2.5
    #: Judged pixels a tile's quadrant needs to be fitted for the noise estimate.
    min_quadrant_pixels: int = 40
    #: Gauss-Newton iterations of the misalignment fit (the first unweighted, then Tukey).
    misalignment_iterations: int = 6
    #: The pose correction reported with check 3 (``validate.pose_fit``) is fitted to every
    #: this-many-th row and column of check 3's judged pixels (its Jacobian costs 6
    #: projections of their points).
    pose_stride: int = 2
    #: ... and at most about this many (a sparser stride on larger images): the cost stays
    #: that of the CI size (~1.3 s per direction), the jackknife's tiles keep ~1000 pixels each.
    pose_max_pixels: int = 20_000
    #: Radians. Check 3 judges no pixel where, for some light, the half vector of light and
    #: either camera's view direction is within this angle of the surface normal: there a
    #: Blinn highlight (view dependent) of the room's finishes (exponent ``1 / roughness``
    #: >= 20) reaches more than ``cos(0.6)^20`` = 2 % of its peak.
    highlight_angle_rad: float = 0.6
    #: Multiple of the local pixel footprint. Check 4: camera 1's point and camera 2's point
    #: bilinearly interpolated at the correspondence are the same surface point within this
    #: many target cells, a cell's size being the largest distance between its four corner
    #: points: the interpolated point lies in the corners' convex hull and the true point on
    #: the surface between them, so interpolation explains up to one cell (a cell across a
    #: box's edge or on a sphere: measured up to 0.67 on fig4a at the CI size).
    consistency_cells: float = 1.0
    #: Fraction. Check 4: detected marker centroids, rounded to the nearest pixel, must lie on
    #: a pixel whose object id is that marker's, for at least this fraction of detections
    #: (all of them: a centroid is inside its blob).
    marker_id_fraction: float = 1.0
    #: Pixels. Check 5 (``validate.absolute``): the object-id image rendered by each camera's
    #: own adapter (one sample per pixel) against the traced ``object_id``: per axis, the
    #: boundary crossings between neighbouring pixels that flip, over all crossings, i.e. the
    #: mean displacement of the boundaries, must be at most this. Right rays differ from the
    #: trace's by their single-precision rounding (~1e-4 px), so they flip only a pixel whose
    #: centre is on a boundary; the issue's goal is to catch 0.02 column or row: a common
    #: shift of 0.02 flips 2 % of the crossings of its axis, four times this.
    absolute_px: float = 0.005
    #: Pixels. Check 5 passes an axis whose flips, and a camera whose unexplained disagreeing
    #: pixels, are at most this many, whatever the mean: a few pixels on a boundary to rounding
    #: (measured 0-2 per camera on the shipped pairs) are no evidence of wrong rays, and a small
    #: image has few crossings (tiny at 128 x 64: ~200 per axis, so one pixel is 0.005 px).
    absolute_min_pixels: int = 3
    #: Check 6 (``validate.pose_fit.check_pose``): a camera's pose offset fitted to check 5's
    #: flipped boundary crossings fails when it rests on more than ``absolute_min_pixels``
    #: flips, moves the boundaries by more than ``absolute_px`` RMS and is significant: its
    #: largest ``|delta_k| / se_k`` (delete-one-tile jackknife over ``misalignment_tiles``) at
    #: least this. Measured 2026-12-20 at 480 x 180: right renders of the seven shipped pairs,
    #: both cameras, 0-2 flips per camera (offsets moving the boundaries <= 0.0052 px RMS, z <=
    #: 1.0); flips that no pose explains (fig4a camera 2's truth with 4-64 random crossings
    #: flipped, 300 trials) z <= 3.24 (95 %: 2.1-2.9); camera 2 rendered at a wrong pose: theta
    #: 3e-4 rad z 4.2, tz -4e-3 / 1e-2 m z 3.8 / 7.5 (ty 1e-3-3e-3 m 1.1-2.5: its parameters
    #: trade off, check 5 catches it).
    pose_min_z: float = 3.5

    def as_dict(self) -> dict:
        return asdict(self)


THRESHOLDS = Thresholds()
DENSE = DenseThresholds()
REGRESSION = RegressionTolerances()
