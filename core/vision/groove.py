"""2D groove detection in LED frames: the gap is a dark curve on bright metal.

Two algorithms behind one function, :func:`detect_groove`:

``GrooveParams.paper()`` — the paper's detector as published (Zeng et al. 2017): threshold
at 20 % of the image maximum; in each of 4 vertical strips, per column the centre of the
longest run below the threshold; a Hough transform per strip (Δρ = 10 px, Δθ = 5°) whose
maximum cell's points are kept; linear interpolation of the whole curve.

``GrooveParams()`` (default, improved) — every ``column_step``-th column: up to four dark
spots on lit metal as candidates (:mod:`core.vision._profile_kernels`), each with its profile
across the groove judged against the *local* base (the bright bands above and below,
interpolated linearly, so shading and glare edges do not tilt it): depth, half-darkness
width, darkness integral (the gap width, whatever the blur), symmetry, the base's
balance, and a sub-pixel centre from the darkness centroid in a window of the gap's own
width (texture beside it does not pull it). Narrow candidates are linked into tracklets
(each joins the track that predicts it best); chains are grown from the strongest
tracklets across gaps (tack welds, crossing scratches) by the chain end's line, and the
strongest chain, each join's misfit costing strength, is the groove: where a scratch
crosses, the straight continuation wins (a join's misfit is its offset from the chain's
end line and its change of direction; a tracklet enters a chain where it is on that
line). Per point a confidence (width and integral
against the neighbours, symmetry, contrast, light balance); a column below
``min_confidence`` or off the curve through its neighbours is *bridged* (flagged, a
quadratic through the measurements either side), never a biased measurement. The
curve runs from the first to the last measured point, and where the seam ends inside
the image (a plate edge) the end is found to the pixel and reported (``ends``).

Pixel coordinates follow ``docs/formats.md``: ``[u, v]``, centre of the top-left
pixel at ``[0, 0]``.
"""

from __future__ import annotations

import functools
import itertools
from dataclasses import dataclass, field
from typing import Literal

import cv2
import numpy as np
from numpy.typing import NDArray

from core.bounds import bounded, check_bounds, param
from core.vision import _chain_kernels, _curve_kernels, _profile_kernels
from core.vision._fits import line_fit
from core.vision.columns import dark_candidates


@dataclass(frozen=True)
class GrooveParams:
    """Settings of :func:`detect_groove` (defaults: the improved detector; ``paper()``
    the paper's). Each field: default, unit, range and what it does, in its declaration."""

    mode: Literal["improved", "paper"] = param(
        "improved", doc="the improved detector (column candidates chained along the seam) "
        "or the paper's (threshold, strips, Hough)")
    column_step: int = bounded(4, 1, 64, unit="px", doc="columns between the sampled "
                               "columns (improved)")
    row_step: int = bounded(4, 1, 32, unit="px", doc="rows between the samples of the "
                            "candidate search (then refined)")
    max_depth_ratio: float = bounded(0.6, 0.0, 1.0, lo_open=True, doc="a candidate's "
                                     "darkest pixel is below this fraction of its local base")
    candidates: int = bounded(2, 1, 8, doc="dark spots kept per column")
    candidate_separation: int = bounded(6, 1, 200, unit="px", doc="rows between two "
                                        "candidates of a column")
    max_width_factor: float = bounded(2.0, 1.0, 20.0, doc="dark spots wider than this × "
                                      "the groove's width form no tracks")
    seeds: int = bounded(5, 1, 50, doc="chains grown from the strongest tracklets, the "
                         "strongest kept")
    min_confidence: float = bounded(0.6, 0.0, 1.0, doc="a column below this confidence is "
                                    "bridged, not measured")
    base_gap: int = bounded(12, 1, 100, unit="px", doc="rows between the candidate and "
                            "the bright bands beside it")
    base_rows: int = bounded(12, 1, 100, unit="px", doc="rows of each bright band")
    window: int = bounded(8, 1, 64, unit="px", doc="half window (rows) of the sub-pixel "
                          "centroid and width")
    min_base_fraction: float = bounded(0.06, 0.0, 1.0, doc="of full scale: darker "
                                       "surroundings are no lit metal")
    link_tolerance_px: float = bounded(2.5, 0.1, 50.0, unit="px", doc="continuity "
                                       "between neighbouring candidates")
    max_slope: float = bounded(1.0, 0.01, 10.0, doc="|dv/du| the groove may have in "
                               "the image (1: 45°)")
    min_chain_fraction: float = bounded(0.15, 0.0, 1.0, doc="of the sampled columns, to "
                                        "call a groove found")
    end_island_points: int = bounded(6, 0, 1000, doc="a chain's end reached only across a "
                                     "long bridge is no measurement unless it holds this "
                                     "many measured columns (a scratch at the image's "
                                     "edge chained through a 60 px bridge)")
    end_island_gap_px: float = bounded(32.0, 1.0, 10000.0, unit="px", doc="an unmeasured "
                                       "run at least this long separates such an end")
    threshold_fraction: float = bounded(0.2, 0.0, 1.0, doc="paper: pixels darker than "
                                        "this fraction of the image's maximum are the gap")
    strips: int = bounded(4, 1, 64, doc="paper: vertical strips the image is cut into")
    hough_rho_px: float = bounded(10.0, 0.1, 100.0, unit="px", doc="paper: the Hough "
                                  "transform's distance resolution")
    hough_theta_deg: float = bounded(5.0, 0.1, 45.0, unit="deg", doc="paper: the Hough "
                                     "transform's angle resolution")

    def __post_init__(self) -> None:
        check_bounds(self)

    @classmethod
    def paper(cls) -> GrooveParams:
        """The paper's algorithm, as published."""
        return cls(mode="paper")


@dataclass(frozen=True)
class GrooveDetection:
    """Result of :func:`detect_groove`.

    ``pixels``: N×2 float64 ``[u, v]`` along the groove, ordered by u, at most
    ``column_step`` px apart (1 px in paper mode), interpolated stretches included;
    ``interpolated``: N bools, True where the point was bridged (no measurement there);
    ``width_px``: N gap widths across the groove in px (NaN where interpolated or not
    measured); ``depth``: N darkest-pixel / local-base ratios (NaN where not measured;
    empty in paper mode); ``confidence``: N values 0..1 (0 where bridged; in paper mode
    1 measured, 0 interpolated); ``ends``: whether the seam was found to end inside the
    image at the first / last point (a plate edge, the joint's end), which is then a
    measured end point, never an extrapolation; ``valid`` False with a ``reason`` when
    no groove was found.
    """

    valid: bool
    pixels: NDArray[np.float64]
    interpolated: NDArray[np.bool_]
    width_px: NDArray[np.float64]
    reason: str = ""
    depth: NDArray[np.float64] = field(default_factory=lambda: np.zeros(0))
    confidence: NDArray[np.float64] = field(default_factory=lambda: np.zeros(0))
    ends: tuple[bool, bool] = (False, False)

    @property
    def median_width_px(self) -> float:
        """Median measured gap width (px), NaN when none was measured."""
        w = self.width_px[np.isfinite(self.width_px)]
        return _median(w) if w.size else float("nan")

    @staticmethod
    def failed(reason: str) -> GrooveDetection:
        return GrooveDetection(False, np.zeros((0, 2)), np.zeros(0, bool), np.zeros(0), reason)


def _median(x: np.ndarray) -> float:
    """np.median of a 1-D array without NaN, by np.partition (a fraction of np.median's
    overhead on the few hundred values of a frame)."""
    k = x.size // 2
    part = np.partition(x, [k - 1, k] if x.size % 2 == 0 else [k])
    return float(0.5 * (part[k - 1] + part[k])) if x.size % 2 == 0 else float(part[k])


def _check_image(image: np.ndarray) -> np.ndarray:
    if not isinstance(image, np.ndarray):
        raise ValueError("image must be a numpy array")
    if image.ndim != 2:
        raise ValueError(f"image must be 2-D (single channel), got shape {image.shape}")
    if image.dtype not in (np.uint8, np.uint16):
        raise ValueError(f"image must be uint8 or uint16, got {image.dtype}")
    if image.shape[0] < 32 or image.shape[1] < 32:
        raise ValueError(f"image too small: {image.shape}")
    return image


def detect_groove(image: np.ndarray, params: GrooveParams | None = None) -> GrooveDetection:
    """Find the groove (the dark gap) in an LED frame.

    Parameters
    ----------
    image : (H, W) uint8 or uint16
        The LED frame (grey values, any strides), as the camera delivered it.
    params : GrooveParams, optional
        The detector's settings (default: the improved detector).

    Returns
    -------
    GrooveDetection
        ``pixels`` (N, 2) px [u, v] along the groove ordered by u (image frame, pixel
        centres at integers), ``interpolated`` (N,) bridged points, ``width_px`` (N,) px,
        ``depth`` and ``confidence`` (N,) 0..1; ``valid`` False with a ``reason`` when no
        groove was found (never an exception for a frame without one).
    """
    image = _check_image(image)
    params = params or GrooveParams()
    if params.mode == "paper":
        return _detect_paper(image, params)
    return _detect_improved(image, params)


# -- the improved detector -------------------------------------------------------------
@dataclass(frozen=True)
class _Candidates:
    """Per sampled column (n) × slot (k): the profile figures of
    :mod:`core.vision._profile_kernels` (``prof`` n×k×8, the others its fields)."""

    prof: np.ndarray
    centre: np.ndarray
    depth: np.ndarray
    fwhm: np.ndarray
    integral: np.ndarray
    asym: np.ndarray
    base: np.ndarray
    base_asym: np.ndarray
    saturated: np.ndarray


def _candidates(image: np.ndarray, cols: np.ndarray, p: GrooveParams) -> _Candidates:
    full = float(np.iinfo(image.dtype).max)
    rows, ratio = dark_candidates(image, cols, p.row_step, p.candidates,
                               p.candidate_separation, p.base_gap + p.base_rows // 2,
                               p.min_base_fraction * full)
    prof = _profile_kernels.profiles(image, cols, rows, ratio, p.row_step, p.base_gap, p.base_rows,
                        p.window, 0.98 * full, p.max_depth_ratio)
    return _Candidates(prof, *(prof[..., i] for i in range(len(_profile_kernels.FIELDS))))


@dataclass(frozen=True)
class _Tracks:
    """Tracklets stored flat: tracklet t holds the points ``start[t]:start[t]+size[t]`` of
    ``j`` (column index, increasing within it) and ``q`` (slot); ``strength`` Σ(1 − depth)
    and ``depth`` the mean depth of each."""

    j: np.ndarray
    q: np.ndarray
    start: np.ndarray
    size: np.ndarray
    strength: np.ndarray
    depth: np.ndarray


def _tracks(tid: np.ndarray, depth: np.ndarray) -> _Tracks:
    """The tracklets of :func:`core.vision._chain_kernels.link_tracks` with ≥ 2 points."""
    return _Tracks(*_chain_kernels.tracklets(tid, depth))  # (compiled)


def _endline_fit(u: np.ndarray, v: np.ndarray, left: bool, k: int = 6) -> tuple[float, float]:
    """(slope, v at the end) of a line fitted to the last k points of a chain end."""
    uu, vv = (u[:k], v[:k]) if left else (u[-k:], v[-k:])
    if uu.size < 2:
        return 0.0, float(vv[0] if left else vv[-1])
    slope, icpt = line_fit(uu, vv)
    end_u = uu[0] if left else uu[-1]
    return float(slope), float(slope * end_u + icpt)


def _chain(tracks: _Tracks, u: np.ndarray, v: np.ndarray, depth: np.ndarray,
           p: GrooveParams) -> tuple[np.ndarray, np.ndarray]:
    """The groove: chains grown from the strongest tracklets (compiled,
    :func:`core.vision._chain_kernels.grow_chain`): at each end, the tracklet beyond it that
    continues the chain's end line best (tolerance growing with the gap, for curves),
    about as dark as the seed, and long enough across a long gap not to be a speck.
    Where a scratch crosses, both the groove and the scratch continue beyond the
    crossing: the straight continuation wins. Of those chains the strongest, each join's
    misfit (residual / tolerance) costing the strength of 8 columns (a groove arm
    continued by a scratch's arm is as strong as the groove, but bends where they
    meet)."""
    if tracks.start.size == 0:
        return np.zeros(0, np.intp), np.zeros(0, np.intp)
    step = float(u[1] - u[0]) if u.size > 1 else 1.0
    seeds = np.argsort(-tracks.strength)[: p.seeds]
    return _chain_kernels.strongest_chain(seeds.astype(np.int64), tracks.start, tracks.size,
                                          tracks.depth, tracks.j, tracks.q, u, v, depth,
                                          p.link_tolerance_px, step)


def _confidence(c: _Candidates, js: np.ndarray, qs: np.ndarray, p: GrooveParams
                ) -> np.ndarray:
    """Per chain point, 0..1: the profile against its neighbours along the chain — width
    (half-darkness and integral) against the local median, symmetry, contrast against
    the groove's and the balance of the light on its two sides. A crossing scratch, a
    tack's rim or a glare edge lowers it; a narrowing gap (narrow, shallower, symmetric)
    and light saturated on both sides (symmetric) do not."""
    # (compiled: against the narrower of the local and the whole chain's width — a
    # scratch running beside the gap over many columns widens the local median too; a
    # narrowing gap only ever gets narrower)
    return _profile_kernels.chain_confidence(c.prof, js, qs)  # (0 where a figure is NaN)


def _seam_end(image: np.ndarray, u_end: float, slope: float, v_end: float, direction: int,
              darkness: float, plate: float, p: GrooveParams) -> float | None:
    """Where the groove ends beyond a chain end at ``u_end`` (px; the chain's end line
    ``v_end`` + ``slope``·Δu): scanning single columns outward up to six column steps
    (columns near a plate's slanted edge are bridged: the light beside them is uneven),
    the u at which the darkness on the line falls to half the groove's ``darkness``
    (linear between the columns). None if it never does (the chain stopped for another
    reason), the image ends first, or a tack weld's bright bead follows on the line
    (brighter than the ``plate``'s light beside the groove: the gap goes on under it)."""
    h, w = image.shape
    g, b = p.base_gap, p.base_rows
    scan, bead = 6 * p.column_step, 5 * p.column_step
    # every column the scan and the bead check may need, read at once
    uc = int(round(u_end)) + direction * np.arange(1, scan + bead + 1)
    r = np.rint(v_end + slope * (uc - u_end)).astype(np.intp)
    valid = (uc >= 0) & (uc < w) & (r >= g + b) & (r < h - g - b)
    n_valid = int(np.argmin(valid)) if not valid.all() else valid.size  # the valid prefix
    if n_valid == 0:
        return None
    uc, r = uc[:n_valid], r[:n_valid]
    def rows(offsets: np.ndarray) -> np.ndarray:
        return image[r[:, None] + offsets[None, :], uc[:, None]].astype(np.float64)

    # the brighter band: near a plate's slanted edge the other may see the fixture
    base = np.maximum(np.maximum(np.median(rows(np.arange(-g - b, -g)), axis=1),
                                 np.median(rows(np.arange(g + 1, g + b + 1)), axis=1)), 1.0)
    core_v = rows(np.arange(-1, 2))
    # beyond a plate's edge nothing around the line is lit (a dark scratch beside the
    # gap leaves the farther rows lit)
    flank = rows(np.array([-p.window, p.window, -g - b, g + b])).max(axis=1) / plate
    dark = np.where(flank >= 0.5, 1.0 - core_v.min(axis=1) / base, 0.0).tolist()
    bright = (core_v.mean(axis=1) / plate).tolist()
    prev_u, prev_d = u_end, darkness
    for k in range(min(scan, n_valid)):
        d = dark[k]
        if d < 0.5 * darkness:
            t = (prev_d - 0.5 * darkness) / max(prev_d - d, 1e-9)
            u_e = prev_u + direction * t * abs(float(uc[k]) - prev_u)
            if any(x > 1.06 for x in bright[k + 2:k + bead]):
                return None  # a bright bead on the line: a tack weld, not the end
            return u_e
        prev_u, prev_d = float(uc[k]), d
    return None


def _refine_corners(u: np.ndarray, v: np.ndarray, k: int = 3, min_turn_deg: float = 8.0,
                    arm: int = 10) -> tuple[np.ndarray, np.ndarray]:
    """Sharp corners inside the image: near a kink the column centroids are pulled toward
    the inside, so the points within ``k`` samples of it (a change of direction over
    ``min_turn_deg`` between the chords ``k`` points back and ahead) are replaced by the
    two arms' lines, which meet at the corner. Returns (v, mask of the points near a
    corner)."""
    # (compiled; a short arm at the image's edge is as likely a crossing scratch: an arm
    # needs 6 points)
    return _chain_kernels.corners(u, v, k, float(np.radians(min_turn_deg)), arm)


@functools.cache
def _quadratic_operators(half: int, skip: int) -> tuple[np.ndarray, np.ndarray]:
    """For neighbours at offsets ±(skip+1..half): the weights that give a least-squares
    quadratic's value at offset 0, and the hat matrix (fit values at the neighbours)."""
    offs = np.r_[-half:-skip, skip + 1:half + 1].astype(np.float64)
    A = np.stack([np.ones_like(offs), offs, offs**2], axis=1)
    pinv = np.linalg.pinv(A)
    return pinv[0], (A @ pinv).T


class _NoGroove(Exception):
    """A stage of the improved detector found no groove; the reason is the result's."""


@dataclass(frozen=True)
class _Chain:
    """The chain through the candidates: sampled columns ``u_all`` (px), candidates ``c``
    and their rows ``v`` (columns × slots), the chain's columns ``js`` and slots ``qs``
    (in order along u), the confidence ``conf`` of its points and their rows ``c_v``
    (corners refined; ``kink``: the points at a corner)."""

    u_all: NDArray[np.float64]
    c: _Candidates
    v: NDArray[np.float64]
    js: NDArray[np.intp]
    qs: NDArray[np.intp]
    conf: NDArray[np.float64]
    c_v: NDArray[np.float64]
    kink: NDArray[np.intp]


@dataclass
class _Curve:
    """The groove from the first to the last measured point: ``span`` (indices into the
    sampled columns), ``pix`` K×2 (u, v px), ``interp`` K (bridged), ``width`` K (px
    across, NaN unmeasured), ``depth`` K, ``conf`` K; grown by the seam's ends."""

    span: NDArray[np.intp]
    pix: NDArray[np.float64]
    interp: NDArray[np.bool_]
    width: NDArray[np.float64]
    depth: NDArray[np.float64]
    conf: NDArray[np.float64]


def _detect_improved(image: np.ndarray, p: GrooveParams) -> GrooveDetection:
    """Stages: candidates chained into the groove, the points measured (confidence), the
    curve through them (bridged, outliers repaired, trimmed), the seam's ends."""
    try:
        chain = _chained(image, p)
        measured = _measured(chain, p)
        curve = _curve(image.shape[0], chain, measured, p)
    except _NoGroove as exc:
        return GrooveDetection.failed(str(exc))
    ends = (_add_end(image, chain, curve, 0, p), _add_end(image, chain, curve, 1, p))
    return GrooveDetection(True, curve.pix, curve.interp, curve.width, "", curve.depth,
                           curve.conf, ends)


def _chained(image: np.ndarray, p: GrooveParams) -> _Chain:
    """Dark candidates per sampled column, linked into tracklets (wide dark spots — a
    scratch over the gap, a tack's rim across it — form none) and chained."""
    w = image.shape[1]
    step = max(int(p.column_step), 1)
    u_all = np.arange(0, w, step, dtype=np.float64)
    c = _candidates(image, u_all.astype(np.int64), p)
    full = float(np.iinfo(image.dtype).max)
    # (compiled: usable candidates, dark enough on lit metal and not too wide; rows and
    # depths filled where there is no candidate)
    n_dark, track_ok, v, depth = _chain_kernels.track_candidates(
        c.prof, p.max_depth_ratio, p.min_base_fraction * full, p.max_width_factor)
    if n_dark < max(3, p.min_chain_fraction * u_all.size):
        raise _NoGroove(f"no dark groove: only {n_dark} of {u_all.size} columns have a "
                        "dark enough candidate")
    tid = _chain_kernels.link_tracks(u_all, v, track_ok, p.link_tolerance_px, 1.0, p.max_slope, 2)
    tracks = _tracks(tid, depth)
    js, qs = _chain(tracks, u_all, v, c.depth, p)
    if js.size < p.min_chain_fraction * u_all.size:
        raise _NoGroove(f"no continuous groove: the longest chain covers {js.size} of "
                        f"{u_all.size} columns")
    conf = _confidence(c, js, qs, p)
    c_v, kink = _refine_corners(u_all[js], v[js, qs])
    return _Chain(u_all, c, v, js, qs, conf, c_v, kink)


def _measured(chain: _Chain, p: GrooveParams) -> NDArray[np.bool_]:
    """Which chain points are measurements: confident, and clearly good beside a flagged
    one (a blob's blurred edge)."""
    measured = _curve_kernels.measured_points(chain.conf, p.min_confidence)  # (compiled)
    measured = _without_end_islands(measured, chain.u_all[chain.js], p)
    if np.count_nonzero(measured) < 3:
        raise _NoGroove("no groove column passed the profile checks")
    return measured


def _without_end_islands(measured: NDArray[np.bool_], u: NDArray[np.float64],
                         p: GrooveParams) -> NDArray[np.bool_]:
    """``measured`` (K bools along the chain, its columns ``u`` K px) without the few
    measurements at either end that only a long bridge joins to the rest: fewer than
    ``end_island_points`` before an unmeasured run of at least ``end_island_gap_px``
    (repeated inwards). What the chain holds on its own (enough measured columns at an
    end) is kept."""
    out = measured.copy()
    for order in (np.arange(len(out)), np.arange(len(out))[::-1]):
        while True:
            idx = order[out[order]]  # the measured points, from this end inwards
            if len(idx) <= p.end_island_points:
                return measured  # (too few in all: nothing to tell an island by)
            gaps = np.abs(np.diff(u[idx]))
            # the island: the measured points before the first long gap
            long = np.flatnonzero(gaps > p.end_island_gap_px)
            if not len(long) or long[0] + 1 >= p.end_island_points:
                break
            out[idx[:long[0] + 1]] = False
    return out


#: the outlier check: neighbours 2..6 samples away on each side (up to three bad points
#: in a row do not hide each other), a point off their quadratic by more than 0.7 px
_REPAIR_HALF, _REPAIR_SKIP, _REPAIR_LIMIT_PX = 6, 1, 0.7
#: measurements on either side of an unmeasured run that its quadratic bridge goes through
_BRIDGE_SIDE = 10


def _curve(height: int, chain: _Chain, measured: NDArray[np.bool_], p: GrooveParams
           ) -> _Curve:
    """The curve through the measured points, then through what is left of them. Each
    unmeasured run is bridged by a quadratic through up to 10 measurements on either side
    (it follows a curve instead of its chord). A measured point off the curve through its
    neighbours is no measurement either: on uniformly spaced stretches each point is
    checked against the quadratic through its neighbours 2..6 samples away on each side
    (a crossing scratch or a speck pulled it off), the chain's first and last 6 points
    against a line through the 8 measured points just inside them, unless their rows are
    where a centroid is clipped by the image's border. The curve runs from the first to
    the last measured point (never extrapolated); widths across the groove are the
    darkness integral shortened by the local slope (none where a saturated base clips the
    profile). (Compiled: :func:`core.vision._curve_kernels.curve`.)"""
    w0, hat = _quadratic_operators(_REPAIR_HALF, _REPAIR_SKIP)
    ok, span, pix, interp, width, depth, conf = _curve_kernels.curve(
        chain.u_all, chain.js, chain.qs, chain.c_v, measured, chain.kink, chain.c.prof,
        chain.conf, _REPAIR_HALF, _REPAIR_SKIP, w0, hat, _REPAIR_LIMIT_PX, p.window + 1.0,
        height - 2.0 - p.window, _BRIDGE_SIDE)
    if not ok:
        raise _NoGroove("no groove column passed the profile checks")
    return _Curve(span=span, pix=pix, interp=interp, width=width, depth=depth, conf=conf)


def _add_end(image: np.ndarray, chain: _Chain, curve: _Curve, side: int, p: GrooveParams
             ) -> bool:
    """The seam's end on ``side`` (0: left, 1: right) inside the image, found to the
    pixel and never extrapolated past: added to ``curve`` (the end point, and the columns
    between it and the last measured one on the end line, bridged: the scan saw the gap
    there, the profile checks did not). True when there is one."""
    w = image.shape[1]
    step = max(int(p.column_step), 1)
    direction = -1 if side == 0 else 1
    c, js, qs, span = chain.c, chain.js, chain.qs, curve.span
    n_span = span.size
    # (the points of the curve before the other end's points were added)
    first = 0 if side == 0 else curve.pix.shape[0] - n_span
    if (direction < 0 and span[0] == 0) or (direction > 0 and span[-1] == chain.u_all.size - 1):
        return False  # the chain runs to the image's border
    if (direction < 0 and span[0] != js[0]) or (direction > 0 and span[-1] != js[-1]):
        return False  # the chain goes on beyond, unmeasured (bridged): not the seam's end
    u_span = curve.pix[first:first + n_span, 0]
    v_span = curve.pix[first:first + n_span, 1]
    idx = np.flatnonzero(~curve.interp[first:first + n_span])
    if idx.size < 3:
        return False
    sel = idx[:6] if direction < 0 else idx[-6:]
    end_i = int(sel[0] if direction < 0 else sel[-1])
    if end_i != (0 if direction < 0 else n_span - 1):
        return False  # the chain's end is bridged: no measured end
    darkness = 1.0 - _median(c.depth[js, qs])
    sl, v_first = _endline_fit(u_span[sel], v_span[sel], left=True)
    v_at = v_first + sl * (u_span[end_i] - u_span[sel[0]])
    plate = float(np.median(c.base[js[-6:], qs[-6:]] if direction > 0
                            else c.base[js[:6], qs[:6]]))
    u_e = _seam_end(image, float(u_span[end_i]), sl, float(v_at), direction, darkness, plate, p)
    if u_e is None or not 2 * step <= u_e <= w - 1 - 2 * step:
        return False  # (within two columns of the border an end is not told from it)
    u0 = float(u_span[end_i])
    between = u0 + direction * step * np.arange(1, int(abs(u_e - u0) // step) + 1)
    between = between[np.abs(between - u0) < abs(u_e - u0) - 0.5]
    us = np.r_[between, u_e] if direction > 0 else np.r_[u_e, between[::-1]]
    rows_ = np.stack([us, v_at + sl * (us - u0)], axis=1)
    k = us.size
    flags = np.r_[np.ones(k - 1, bool), False] if direction > 0 else np.r_[
        False, np.ones(k - 1, bool)]
    cf = np.where(flags, 0.0, curve.conf[first + end_i])
    nan = np.full(k, np.nan)
    if side == 0:
        curve.pix, curve.interp = np.r_[rows_, curve.pix], np.r_[flags, curve.interp]
        curve.width, curve.depth = np.r_[nan, curve.width], np.r_[nan, curve.depth]
        curve.conf = np.r_[cf, curve.conf]
    else:
        curve.pix, curve.interp = np.r_[curve.pix, rows_], np.r_[curve.interp, flags]
        curve.width, curve.depth = np.r_[curve.width, nan], np.r_[curve.depth, nan]
        curve.conf = np.r_[curve.conf, cf]
    return True


# -- the paper's detector --------------------------------------------------------------
def _longest_dark_runs(mask: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Per column of a boolean mask: (centre row of the longest True run, its length)."""
    h, w = mask.shape
    padded = np.zeros((w, h + 2), np.int8)
    padded[:, 1:-1] = mask.T
    d = np.diff(padded, axis=1)
    sc, sr = np.nonzero(d == 1)  # column, start row (row-major over the transposed)
    _, er = np.nonzero(d == -1)  # starts and ends pair up in the same order
    lengths = er - sr
    centre = np.full(w, np.nan)
    best = np.zeros(w, np.int64)
    if lengths.size:
        order = np.lexsort((lengths, sc))  # by column, then length
        last = np.r_[np.flatnonzero(np.diff(sc[order])), order.size - 1]
        pick = order[last]
        centre[sc[pick]] = 0.5 * (sr[pick] + er[pick] - 1)
        best[sc[pick]] = lengths[pick]
    return centre, best


def _detect_paper(image: np.ndarray, p: GrooveParams) -> GrooveDetection:
    h, w = image.shape
    top = int(image.max())
    if top == 0:
        return GrooveDetection.failed("blank image")
    mask = image < p.threshold_fraction * top
    centre, length = _longest_dark_runs(mask)
    keep_u: list[np.ndarray] = []
    keep_v: list[np.ndarray] = []
    edges = np.linspace(0, w, p.strips + 1).astype(int)
    theta_step = np.radians(p.hough_theta_deg)
    for a, b in itertools.pairwise(edges):
        cols = np.arange(a, b)
        ok = np.isfinite(centre[a:b])
        if ok.sum() < 2:
            continue
        pts = np.stack([cols[ok], centre[a:b][ok]], axis=1).astype(np.float32)
        max_rho = float(np.hypot(w, h))
        lines = cv2.HoughLinesPointSet(pts.reshape(-1, 1, 2), 1, 1, -max_rho, max_rho,
                                       p.hough_rho_px, 0.0, np.pi, theta_step)
        if lines is None or lines.size == 0:
            continue
        _votes, rho, theta = lines.reshape(-1, 3)[0]
        # HoughLinesPointSet cells are centred on its sampled (rho, theta)
        r = pts[:, 0] * np.cos(theta) + pts[:, 1] * np.sin(theta)
        inl = np.abs(r - rho) <= 0.5 * p.hough_rho_px
        keep_u.append(pts[inl, 0].astype(np.float64))
        keep_v.append(pts[inl, 1].astype(np.float64))
    if not keep_u or sum(k.size for k in keep_u) < 2:
        return GrooveDetection.failed("no dark run below 20 % of the maximum")
    u = np.concatenate(keep_u)
    v = np.concatenate(keep_v)
    order = np.argsort(u)
    u, v = u[order], v[order]
    grid = np.arange(int(u[0]), int(u[-1]) + 1, dtype=np.float64)
    vv = np.interp(grid, u, v)
    measured = np.isin(grid, u)
    return GrooveDetection(True, np.stack([grid, vv], axis=1), ~measured,
                           np.where(measured, np.interp(grid, u, length[u.astype(int)]
                                                        .astype(np.float64)), np.nan), "",
                           confidence=measured.astype(np.float64))
