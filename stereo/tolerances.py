"""The curve matcher's parameters, in one place: one frozen dataclass and its default.

Pixels are image pixels (``u`` columns, ``v`` rows), depths metres along ``k``; costs are in
the matcher's integer units (:attr:`MatcherOptions.cost_scale` per unit of ``1 - ZNCC``).
docs/stereo-matcher.md explains each choice and what it costs in time and memory.
"""

from __future__ import annotations

from dataclasses import dataclass, replace


@dataclass(frozen=True)
class MatcherOptions:
    """Parameters of :func:`stereo.matcher.match` (defaults: :data:`MATCHER`).

    Attributes
    ----------
    window : int, px, odd
        Side of the square ZNCC window in camera 1 (and in image 2 resampled along the curves).
    cost : str
        ``"zncc"`` (windowed zero-mean normalised cross-correlation) or ``"census"`` (Hamming
        distance of census transforms, scaled to the same ``[0, 2 cost_scale]``).
    census_window, census_stride : int
        The census samples: a ``census_window`` square grid at ``census_stride`` pixels.
    label_step : float, px
        Step of the candidate columns ``u2 = u1 + d`` (1: one label per column of image 2;
        0.5: sub-column labels, twice the volume).
    first_label_step : float, px
        The label step of the first pass (the whole depth range); the refinement passes use
        ``label_step``. A coarser first pass is cheaper; it need only land within
        ``refine_radius`` labels.
    first_stride : int
        The first pass matches every ``first_stride``-th row and column only, on low-passed
        images, with labels ``first_stride`` times ``first_label_step`` apart (a coarse level:
        ``first_stride**3`` times fewer cells, and a window that covers that many times more of
        the surface); 1: at every pixel. Needs ``refine_passes >= 1`` when above 1.
    cost_scale : int
        Integer cost per unit of ``1 - ZNCC`` (ZNCC in [-1, 1]: costs in ``[0, 2 cost_scale]``).
    invalid_cost : int
        Cost of a label that is not a candidate (fake structure, off the detector or the time
        range, outside the depth range): the largest cost, so it never wins where a real one exists.
    p1, p2 : int
        SGM penalties (cost units) for a label change of one step between neighbours, and for
        a larger one.
    paths : int
        SGM aggregation directions, 4 (horizontal, vertical) or 8 (and the diagonals).
    flat_std : float
        Linear-luminance standard deviation (over the window) below which a camera-1 window is
        textureless: its ZNCC is undefined, it gets the neutral cost ``cost_scale`` (SGM
        fills it in from its neighbours) and a lower confidence.
    lr_tolerance : float, px
        Left-right check: the camera 2 -> camera 1 match of ``(u2, v2)`` must come back within
        this distance of ``(u1, v1)``, else the pixel is invalid.
    lr_scale_max, lr_scale_agree : float
        Every left-right check measures the round trip in the coarser image's pixels
        (:func:`stereo.matcher.left_right`): where the surface is ``F`` times compressed in the
        other camera, by both maps' slopes agreeing within ``lr_scale_agree``, the tolerance is
        ``F`` times wider, ``F`` at most ``lr_scale_max`` (1: in the first camera's pixels).
    min_confidence : float
        Pixels whose confidence (1 - best / second best aggregated cost) is below this are invalid.
    depth_margins : (float, float)
        The default depth range (from sparse matches) is widened to ``[z_lo / m_near, z_hi * m_far]``:
        sparse matches are rare on the strongly distorted near surfaces (the floor under the
        camera), so the near side gets the wider margin.
    depth_percentiles : (float, float)
        Percentiles of the sparse matches' depths taken as ``z_lo``, ``z_hi`` (robust to outliers).
    min_sparse_matches : int
        Fewer epipolar-consistent sparse matches than this: no default depth range (an error
        that asks for one).
    sparse_curve_px : float
        A sparse match is kept when it lies within this many pixels (along ``v``) of the
        epipolar curve of its camera-1 point (Eq. 14).
    orb_features : int
        ORB keypoints per image for the sparse matches (SIFT keypoints are added to them).
    sift_ratio : float
        Lowe's ratio test of the SIFT matches.
    refine_passes : int
        Passes after the first, each searching ``refine_radius`` labels either side of the
        previous pass's left-right-checked matches (smoothed over ``base_sigma`` pixels): the
        resampled image 2 then follows the surface's slant across the window.
    refine_radius : int, labels
        The search radius of every refinement pass. Narrowing it in the later passes (16 -> 4)
        scored the same on fig4a at 16 % less time, but let a winner inside a narrow search
        pass where the truth is outside the depth range (12 % of such pixels called valid on
        the analytic plane, against 4 % at 16: tests/stereo/test_matcher.py), so it stays.
    fill_order : int
        How the smoothed centres fill the pixels without a checked match: 0 the Gaussian-weighted
        mean, 1 the Gaussian-weighted plane (:func:`stereo.matcher._normalised_convolution`), which
        carries a slanted surface's slant into a hole instead of its rim's mean.
    base_lr_tolerance : float, px
        The left-right tolerance of the matches a refinement pass is centred on (looser than
        ``lr_tolerance``: the centre need only be within ``refine_radius`` of the truth).
    table_spacing : float, px
        Grid of the refinement's curve table (:class:`stereo.resample.CurveTable`), interpolated
        linearly between its entries.
    base_sigma, final_sigma : float, px
        The smoothing of the first refinement pass's centres and of the last; the passes between
        go geometrically from one to the other (:meth:`refine_sigma`): wide first, to carry
        good matches into the regions the first pass got wrong, then narrow, so that the
        resampled image 2 follows the surface's slant pixel by pixel.
    range_step : float, px
        Spacing of the coarse samples of the curves used to find the candidate columns.
    range_rows : int
        The matcher's label set is found from every ``range_rows``-th row of camera 1.
    pm_iterations : int
        Scans of the slanted-window search after the refinement passes
        (:func:`stereo.patchmatch.patchmatch`); 0: none.
    pm_search_px, pm_search_slope : float
        The first random perturbation of a pixel's hypothesis, in ``U`` (pixels of camera 2)
        and in each slope (``du2/du1``, ``du2/dv1``); each next one is half the size, down to
        0.05 px.
    pm_sample_step : int
        The slanted window's samples: every ``pm_sample_step``-th row and column of the
        ``window`` square (1: all ``window**2``).
    pm_min_support : int
        A slanted-window answer counts only where at least this many of its 8 neighbours lie on
        its plane (:func:`stereo.matcher.coherent`); elsewhere the pass's own match stays.
    pm_cost_ratio : float
        ... and only where its cost (``1 - ZNCC``) is at most this many times the lower quartile
        of the direction's coherent answers' costs (:func:`stereo.matcher.matches_as_well`);
        inf: no such bound.
    pm_seed : int
        The slanted-window search's random generator seed (the result is deterministic).
    pm_row_error : float, px
        The search's window samples take their curve row ``v_b`` interpolated linearly between
        exact rows at camera ``b``'s whole columns around each pixel's current match
        (:func:`stereo.patchmatch._knot_row`) where the interpolation's error bound (the rows'
        second difference / 8) is at most this; elsewhere, and off that stretch, the exact row.
        0: the exact row for every sample (the search before, bit for bit).
    pm_skip_idle : bool
        From the second scan on, a pixel whose hypothesis changed neither in the last scan nor
        so far in this one tries no random perturbation (its random numbers are still drawn).
    carry_margin, carry_bound, carry_distinct : float
        The carried-back check (:mod:`stereo.carried`): a slanted answer that fails the
        left-right check is valid where camera 2's window under its plane, carried back, costs
        at most ``carry_margin`` times camera 2's own answer there plus ``ref``, and at most
        ``carry_bound`` times ``ref``, and where the answer's own cost rises by at least
        ``carry_distinct`` times ``ref`` ``carry_shift`` px either side along its curve
        (``ref``: the lower :data:`CARRY_REFERENCE` percentile of camera 1's window costs).
        ``carry_margin`` 0: no such check (the matcher before it).
    carry_shift : float, px
        How far either side the answer must be a distinct minimum (above).
    carry_hidden : float, in (0, 1]
        A confirmed answer is dropped where a valid answer's landing rounds to one of the 3 x 3
        pixels of camera 2 around its own landing's, more than this fraction nearer camera 2
        (its ``z_k`` there, Eq. 16): camera 2 sees that surface at the landing, so the answer's
        point is hidden from it (:func:`stereo.carried.hidden`). 1: never dropped.
    """

    window: int = 7
    cost: str = "zncc"
    census_window: int = 5
    census_stride: int = 2
    label_step: float = 1.0
    first_label_step: float = 1.0
    first_stride: int = 2
    cost_scale: int = 256
    invalid_cost: int = 512
    p1: int = 12
    p2: int = 160
    paths: int = 8
    flat_std: float = 2e-3
    lr_tolerance: float = 1.0
    lr_scale_max: float = 10.0
    lr_scale_agree: float = 1.5
    min_confidence: float = 0.0
    depth_margins: tuple[float, float] = (2.2, 1.3)
    depth_percentiles: tuple[float, float] = (5.0, 95.0)
    min_sparse_matches: int = 12
    sparse_curve_px: float = 1.5
    orb_features: int = 4000
    sift_ratio: float = 0.8
    refine_passes: int = 4
    refine_radius: int = 16
    base_lr_tolerance: float = 3.0
    table_spacing: float = 0.25
    base_sigma: float = 8.0
    final_sigma: float = 4.0
    fill_order: int = 1
    range_step: float = 2.0
    range_rows: int = 4
    pm_iterations: int = 3
    pm_search_px: float = 4.0
    pm_search_slope: float = 0.5
    pm_sample_step: int = 1
    pm_min_support: int = 5
    pm_cost_ratio: float = 6.0
    pm_seed: int = 0
    pm_row_error: float = 0.01
    pm_skip_idle: bool = True
    carry_margin: float = 2.0
    carry_bound: float = 20.0
    carry_distinct: float = 0.5
    carry_shift: float = 2.0
    carry_hidden: float = 0.1

    def __post_init__(self):
        if int(self.window) != self.window or self.window < 3 or self.window % 2 == 0:
            raise ValueError(f"window: expected an odd whole number >= 3, got {self.window}")
        if self.cost not in ("zncc", "census"):
            raise ValueError(f"cost: expected 'zncc' or 'census', got {self.cost!r}")
        if self.census_window**2 - 1 > 64 or self.census_window < 3 or self.census_window % 2 == 0:
            raise ValueError(f"census_window: expected an odd side of 3..8 (at most 64 bits), got {self.census_window}")
        if not (self.label_step > 0 and self.first_label_step > 0):
            raise ValueError(f"label_step: expected > 0 pixels, got {self.label_step}, {self.first_label_step}")
        if int(self.first_stride) != self.first_stride or self.first_stride < 1:
            raise ValueError(f"first_stride: expected a whole number >= 1, got {self.first_stride}")
        if self.first_stride > 1 and self.refine_passes < 1:
            raise ValueError(
                f"first_stride: a coarse first pass ({self.first_stride}) needs refine_passes >= 1, "
                f"got {self.refine_passes}"
            )
        if self.fill_order not in (0, 1):
            raise ValueError(f"fill_order: expected 0 (mean) or 1 (plane), got {self.fill_order}")
        if self.refine_radius < 1:
            raise ValueError(f"refine_radius: expected >= 1 labels, got {self.refine_radius}")
        if self.paths not in (4, 8):
            raise ValueError(f"paths: expected 4 or 8, got {self.paths}")
        if not 0 <= self.p1 <= self.p2:
            raise ValueError(f"p1, p2: expected 0 <= p1 <= p2, got {self.p1}, {self.p2}")
        if self.invalid_cost < 2 * self.cost_scale:
            raise ValueError(f"invalid_cost: expected >= 2 cost_scale = {2 * self.cost_scale}, got {self.invalid_cost}")
        if 8 * (self.invalid_cost + self.p2) >= 2**16:
            raise ValueError("invalid_cost, p2: 8 paths of (invalid_cost + p2) must fit the uint16 aggregate")
        if not (self.lr_scale_max >= 1 and self.lr_scale_agree > 1):
            raise ValueError(
                f"lr_scale_max, lr_scale_agree: expected >= 1 and > 1, got {self.lr_scale_max}, {self.lr_scale_agree}"
            )
        if not 0 <= self.pm_min_support <= 8:
            raise ValueError(f"pm_min_support: expected 0..8 of the 8 neighbours, got {self.pm_min_support}")
        if not self.pm_cost_ratio >= 1:
            raise ValueError(f"pm_cost_ratio: expected >= 1 (inf: no bound), got {self.pm_cost_ratio}")
        if not self.pm_row_error >= 0:
            raise ValueError(f"pm_row_error: expected >= 0 px (0: exact rows), got {self.pm_row_error}")
        if not self.carry_margin >= 0:
            raise ValueError(f"carry_margin: expected >= 0 (0: no carried-back check), got {self.carry_margin}")
        if not self.carry_bound >= 1:
            raise ValueError(f"carry_bound: expected >= 1 (reference costs), got {self.carry_bound}")
        if not self.carry_distinct >= 0:
            raise ValueError(f"carry_distinct: expected >= 0 (reference costs), got {self.carry_distinct}")
        if not self.carry_shift > 0:
            raise ValueError(f"carry_shift: expected > 0 px, got {self.carry_shift}")
        if not 0 < self.carry_hidden <= 1:
            raise ValueError(f"carry_hidden: expected a fraction in (0, 1] (1: off), got {self.carry_hidden}")
        if not min(self.depth_margins) >= 1:
            raise ValueError(f"depth_margins: expected both >= 1, got {self.depth_margins}")

    def refine_sigma(self, index: int) -> float:
        """The smoothing of refinement pass ``index`` (0 first): ``base_sigma`` to ``final_sigma``, geometric."""
        if self.refine_passes <= 1:
            return float(self.base_sigma)
        return float(self.base_sigma * (self.final_sigma / self.base_sigma) ** (index / (self.refine_passes - 1)))

    def with_(self, **changes) -> MatcherOptions:
        """A copy with some fields changed (checked again)."""
        return replace(self, **changes)


#: The defaults.
MATCHER = MatcherOptions()

#: ``1 - ZNCC``: the least "typical good cost" of :func:`stereo.matcher.matches_as_well`. A pair
#: imaged without noise (the analytic plane: a quartile of 0.0011) keeps its bound above
#: float rounding; the rendered rooms' quartiles (0.007-0.04) are far above it.
PM_COST_FLOOR = 1e-3

#: Percentile of camera 1's window costs (``1 - ZNCC`` of the slanted search, every scored pixel)
#: taken as the pair's good-match cost by the carried-back check (:mod:`stereo.carried`): its
#: best tenth, 0.015-0.02 on the multiscale rooms, 0.003 on the checker room, the floor on the
#: analytic plane.
CARRY_REFERENCE = 10.0
