"""The one home of celproxy's tolerances and default weights.

Every threshold that decides whether input is accepted, and (as later steps join) every weight of the
paper's energy terms, lives here with its unit and its reason. Nothing else hard-codes them.
"""

from __future__ import annotations

from dataclasses import dataclass

from .errors import InputError

__all__ = ["REFINE_SPANS", "REFINE_STEPS", "DEGENERATE_WARP", "PRIOR_CUT_SPEED", "SEARCH_AZIMUTHS", "SEARCH_ELEVATIONS", "SEARCH_BAND", "SEARCH_MIN_BAND", "SEARCH_SCALES",
           "SEARCH_MAX_RATE", "REFINE_EXTRA", "REFINE_AZIMUTHS", "REFINE_ELEVATIONS",
           "REFINE_MARGIN", "REFINE_SHIFT", "SEGMENT_OVERLAP", "LB_CELLS", "SkeletonWeights", "SKELETON_WEIGHTS", "Tolerances", "TOL", "ScanSettings", "SCAN_SETTINGS", "PointWeights", "POINT_WEIGHTS", "DEFAULT_LIMB_RADII", "CameraWeights", "RegistrationWeights", "CAMERA_WEIGHTS", "REGISTRATION_WEIGHTS",
           "DEFAULT_FOCAL_FACTOR", "FRAME_BLOCK", "FRAME_THREADS", "OutputRules", "OUTPUT_RULES", "WarpSettings", "WARP_SETTINGS", "PLAUSIBLE_DEPTH_RATIO", "POSE_MISMATCH_RATIO", "JsonLimits", "JSON_LIMITS", "InputLimits", "INPUT_LIMITS"]

#: The fitted prior's median depth may differ from the depth the drawing's size implies (focal × 3D
#: spread / 2D spread) by at most this factor before celproxy warns (a wrong camera or a runaway fit).
PLAUSIBLE_DEPTH_RATIO: float = 2.0

#: Under a known camera, a registered prior whose reprojection RMS exceeds this fraction of the drawn
#: figure's size (its bounding-box diagonal, median over the frames) is reported as a pose mismatch: on
#: the prior × truth matrix fits at or below 0.056 were within 6 cm of depth, those above 0.11 were
#: 0.3-0.4 m off (ten cells, measured).
POSE_MISMATCH_RATIO: float = 0.10

#: Default focal length as a multiple of the image width: a 50 mm lens on a 36 mm-wide frame.
DEFAULT_FOCAL_FACTOR: float = 1.4

#: Frames per block where a step's frames are independent and computed as stacked arrays (level 3's
#: closed form and joint angles): blocks of this size keep the arrays in cache, so the time grows with
#: the frames and not faster (measured at 20,000 frames: the closed form 0.42 -> 0.25 s).
FRAME_BLOCK: int = 2048
#: ... and the threads over such blocks (celproxy.core.blocks; at most OMP_NUM_THREADS and the cores):
#: level 3's markers at 20,000 frames 1.25 -> 0.95 s on 2 cores (measured).
FRAME_THREADS: int = 2

#: Drawn markers a frame (with its window) needs, not all on one line, for a camera to be estimated or
#: the prior registered under a known one; and a drawing shares with its prior for the fit to start.
MIN_MARKERS: int = 4


@dataclass(frozen=True)
class Tolerances:
    #: A drawn marker may lie outside the image by at most this fraction of the image's larger side
    #: (limbs leave the frame; a point further out is a unit or axis mistake).
    image_margin: float = 0.5
    #: A rotation matrix read from a file is accepted when ‖RᵀR − I‖∞ and |det R − 1| are below this.
    rotation_orthonormality: float = 1e-4
    #: OpenPose/COCO keypoints below this confidence are marked not visible (user-settable).
    keypoint_confidence: float = 0.1
    #: A second OpenPose detection is merged into the followed person when its keypoints lie within
    #: this fraction of the person's size from the previous frame's pose.
    person_merge_distance: float = 0.5


TOL = Tolerances()


@dataclass(frozen=True)
class CameraWeights:
    """Weights of the camera estimation (paper §3.3; METHOD.md step 3).

    Each term enters the least squares as weight × residual: reprojection in pixels, the ground term
    in metres (the camera centre's height below ``mu``; zero above it), roll in degrees, and the frame
    to frame change of (yaw, pitch, roll) in degrees and of the centre in metres. So ``ground`` and
    ``smoothness`` are pixels per metre (and per degree): what a metre below ``mu``, or a degree or a
    metre of change between two frames, costs against the prior's reprojection.

    The paper's 0.0005 for ω₂ and ω₄ are for its own units; in pixels they leave every frame's camera
    free: on the shared matrix (docs/evaluation.md §7, camera estimated) the cameras then jumped up to
    16 m between frames (second difference) and went 1.7 m under the floor, and on Watercolor-Man the
    renders of two frames came out empty (the floor hid the scene). 20 and 20 keep the camera steady
    (second difference at most 0.7 m, the lowest camera 5 cm below the floor, held-out clips) at a
    cost of 2 cm in the prior's mean depth error (0.553 → 0.574 m).
    """

    reprojection: float = 1.0  # ω₁
    ground: float = 20.0  # ω₂
    roll: float = 0.0005  # ω₃
    smoothness: float = 20.0  # ω₄
    mu: float = 1.0  # µ, metres: the height the camera should keep above the ground
    window: int = 1  # K/2: frames on each side of frame i in its reprojection window
    #: Weight of the window's other frames relative to frame i (a camera that tracks the character
    #: moves within the window, so its neighbours' reprojection is only approximately its own).
    window_weight: float = 0.3


@dataclass(frozen=True)
class RegistrationWeights:
    """Registering the prior under a known camera (METHOD.md step 3, "When the camera is known").

    The slide o_i (the per-frame horizontal offset of the whole pose, metres, x and z) enters as
    ``slide_smoothness`` × its second difference and ``slide_size`` × its value, both in pixels per
    metre, beside reprojection in pixels.
    The prior's scale s (about its centre on the floor) enters as ``scale_prior`` × log s.
    """

    slide_smoothness: float = 300.0
    slide_size: float = 2.0
    yaw_starts: int = 8  # initial yaw angles tried, evenly spaced
    yaw_refined: int = 3  # of those, the ones with the least starting cost are refined
    fit_scale: bool = True  # let the prior change size (its feet on the floor make size observable)
    scale_prior: float = 20.0  # pixels per unit of log scale: a weak pull towards the prior's own size
    #: pixels per unit of log(projected size / drawn size), per frame: the prior's image is as large as
    #: the drawing's even where the poses differ (without it, a poorly matching prior shrinks into the
    #: distance, where every marker's error is merely the drawing's own spread)
    size_weight: float = 300.0
    #: metres: a prior whose lowest foot marker stays higher above y = 0 is lowered to this height
    #: (rigs put the foot joints 2 to 10 cm above the sole; at a low camera the floor sets the depth)
    floor_band: float = 0.045
    #: hard bounds of the prior's size change (a child to a giant): beyond them the fit runs away
    scale_bounds: tuple[float, float] = (0.5, 2.0)
    #: under a known camera the mirrored prior is kept only when its reprojection RMS is below (1 − this) ×
    #: the captured one's; with the cameras estimated (both labellings fitted to the end) the labelling
    #: other than the view search's is kept only when it is below (1 − this) × the search's.
    #: A performance done with the other hand puts a whole limb off: a dab, a wave, an arabesque drawn
    #: mirrored, their clips as captured for prior, reproject at 0.00–0.09× mirrored. A symmetric motion's
    #: two labellings differ by pose mismatch alone: down to 0.70× in the prior × truth matrix, 0.85× on
    #: two walks at views it does not use (each labelling started from its own timing)
    mirror_margin: float = 0.35
    #: rounds of re-timing under the registration, then registering again (METHOD.md step 3)
    timing_rounds: int = 2
    #: clip seconds on each side of the current timing searched when re-timing under the registration
    timing_reach_s: float = 1.0
    loss: str = "soft_l1"  # robust loss of the full solve: a few badly matched poses do not drag the rest
    loss_scale: float = 10.0  # pixels: residuals beyond this count less than quadratically
    #: the floor anchors (celproxy.prior.register.floor_anchors): pixels per metre of camera depth by
    #: which a drawn foot planted on the floor holds the prior's same foot at its depth; 0 turns them off
    floor_anchor: float = 600.0
    #: a drawn foot counts as planted where its ray's point on the floor moves slower than this (m/s,
    #: over the frames on either side): a foot in the air moves its floor point by metres per second
    anchor_speed: float = 0.3
    #: the prior's foot marker height on the floor: this percentile of its heights over the clip; a
    #: prior's foot within ``anchor_band`` (m) of it counts as down and anchors at its own height
    anchor_percentile: float = 5.0
    anchor_band: float = 0.05


CAMERA_WEIGHTS = CameraWeights()
REGISTRATION_WEIGHTS = RegistrationWeights()


@dataclass(frozen=True)
class PointWeights:
    """Level 1, attachment points (paper §3.4.1 and appendix; METHOD.md step 4a).

    Rows of the stacked system and their weights: the ray constraint (the cross product
    x̃ × M X = 0, divided by the prior's depth so its residual is in pixels), the prior's depth
    m₃ᵀX = m₃ᵀX̃ (metres), temporal smoothness X_i − X_{i+1} (metres), the normalisation
    [0 0 0 1] X = 1, and a weak pull of the whole point to the prior X̃ (metres) that only matters
    where a marker is not drawn (it keeps the system determined there).
    """

    ray: float = 1000.0  # per pixel: dominant, so the solution lies on the drawn rays (≤ 0.01 px)
    depth: float = 1.0  # per metre
    smoothness: float = 0.1  # per metre and frame
    normalisation: float = 1000.0
    prior: float = 0.05  # per metre


POINT_WEIGHTS = PointWeights()

#: Level 2 default half-widths of each limb at its (start, end) marker, metres (a slim adult), used
#: where the drawing gives no box and the image scan fails; also what the scene generator draws.
DEFAULT_LIMB_RADII: dict[str, tuple[float, float]] = {
    "torso": (0.13, 0.15),
    "neck": (0.05, 0.05),
    "l_upper_arm": (0.05, 0.04), "r_upper_arm": (0.05, 0.04),
    "l_forearm": (0.04, 0.03), "r_forearm": (0.04, 0.03),
    "l_hand": (0.03, 0.035), "r_hand": (0.03, 0.035),
    "l_thigh": (0.08, 0.055), "r_thigh": (0.08, 0.055),
    "l_shin": (0.05, 0.04), "r_shin": (0.05, 0.04),
    "l_foot": (0.04, 0.03), "r_foot": (0.04, 0.03),
}


@dataclass(frozen=True)
class ScanSettings:
    """Tolerances of the level-2 limb-width scan (:mod:`celproxy.proxies.scan`). Lengths are pixels unless named ``*_of_length`` / ``*_of_image``
    (fractions of the limb's 2D length / of the image's larger side); colours are on a 0–1 scale.
    """

    #: Where along A→B (fractions of its length) the stations near A and near B lie: ``(first, last)``;
    #: away from the joints, where the neighbouring limbs overlap the scan.
    stations_a: tuple[float, float] = (0.20, 0.35)
    stations_b: tuple[float, float] = (0.65, 0.80)
    #: Stations per end, evenly spaced over the range above (ends included; a single one in its middle).
    stations_per_end: int = 5
    #: Sample spacing along each ray, pixels (rays are sampled bilinearly).
    step: float = 0.5
    #: The search stops at this half-width: the smaller of a fraction of the limb's length and a
    #: fraction of the image's larger side (cartoon limbs are rarely wider than they are long).
    max_half_width_of_length: float = 1.0
    max_half_width_of_image: float = 0.25
    #: Limbs shorter than this in the image (pixels) are not scanned (their stations would coincide).
    min_length: float = 6.0
    #: Line art: a pixel is dark (an outline) when its luminance is below (1 − this) × the background's.
    dark_contrast: float = 0.3
    #: Filled figures: a pixel is background when every channel is within this of the background colour.
    background_tolerance: float = 0.1
    #: ... and a painted limb ends, inside the first background pixel, where its contrast with the paper
    #: falls to this fraction of its largest across the edge's faint halo (34 widths measured by hand on
    #: Watercolor-Man, benchmarks/bench_radii.py: at the first background pixel the half-widths were
    #: 1.12x the hand's, 15/34 within 15 %; at 0.35 1.01x, 25/34, alike on either half of the frames;
    #: 0.5 gave 0.96x)
    paint_edge_fraction: float = 0.35
    #: Line art: an edge lies in the middle of the outline stroke (the limb's contour; the paper's "first
    #: black pixel" is its inner side, the same for a thin pen line, 7 px short on a 15 px marker stroke)
    #: when the stroke ends within max(stroke_min_cap, stroke_of_inner × its inner distance) pixels; a
    #: longer dark run is a dark region beside the limb, not its outline, and the inner side is kept.
    stroke_of_inner: float = 1.0
    stroke_min_cap: float = 6.0
    #: Line art: a station whose axis point lies on a stroke (the marker put on one of a thin limb's two
    #: outlines) measures from that stroke to the nearest next one on either side, when the two are at
    #: most this fraction of the limb's length apart (a limb's full width is 0.1-0.35 of its length).
    contour_pair_of_length: float = 0.5
    #: ... unless the other side's next stroke is less than this many times as far: strokes about as near
    #: on both sides put the stroke at the axis in the limb's middle (a crease), or make it the outline of
    #: a nearer limb over this one (on the bundled sample, 1.5 let 10 such limb-frames through, 8 of them
    #: at about half their width, 2.5 two, 3 none; AnimatedDrawings char2's thin limbs measure alike at
    #: 1.5 and 3)
    contour_ambiguity: float = 3.0
    #: The background colour is the median of a border strip this fraction of the image's smaller side
    #: wide (at least one pixel).
    border_of_image: float = 0.02
    #: An edge must last this long along the ray (pixels): one noisy pixel (JPEG ringing) is not an edge.
    edge_run: float = 1.0
    #: An edge nearer the axis than this (pixels) counts as "at the axis": the station sits on a line.
    min_side: float = 2.0
    #: A limb whose mean half-width at an end is below max(min_half_width, min_half_width_of_length × L)
    #: is too thin to trust (a stick figure's line, scanned as a filled figure).
    min_half_width: float = 2.0
    min_half_width_of_length: float = 0.02
    #: Filled figures: where one side of a limb's end finds no edge at all (it lies against another
    #: painted limb) and the other a clear one, take the limb as symmetric there (one-sided) ...
    one_sided: bool = True
    #: ... when that side's half-width is at least this fraction of the limb's length (limbs are 0.1-0.35
    #: of their length wide; an axis along the figure's outline gives a fraction of that).
    one_sided_min_of_length: float = 0.08
    #: Filled figures: a station whose axis point is off the figure measures the strip of figure nearest
    #: it within this fraction of the limb's length (a marker beside a limb drawn as one thick stroke).
    off_figure_of_length: float = 0.1
    #: A segmentation mask's edge moves in to the drawing's own edge (the outline's middle, the paint's
    #: end) found within this many pixels inside it (AnimatedDrawings' masks lie 2-3.5 px beyond the
    #: figure, measured on char1-char4: ``_within_mask`` in the scan).
    mask_margin: float = 6.0
    #: At least this fraction of the stations of each side and end must find an edge.
    min_valid_fraction: float = 0.8
    #: The stations of one side and end disagree (an overlap) when their interquartile range exceeds
    #: this fraction of their median plus ``spread_slack`` pixels (pixel noise on narrow limbs).
    max_spread: float = 0.35
    spread_slack: float = 2.0
    #: One side's half-width may be at most this many times the other's (plus ``spread_slack``); beyond,
    #: the two edges belong to different strokes (the axis runs beside a limb drawn as one line).
    max_side_ratio: float = 4.0
    #: Automatic style: an axis sample is paint when it is not background-coloured and lies at least
    #: this fraction of the figure's size (the diagonal of the markers' bounding box; at least 1 px)
    #: inside the non-background region: deeper than a pen stroke, which is thin beside the figure.
    paint_depth_of_figure: float = 0.01
    #: Automatic style: "filled" when at least this fraction of the axis samples is paint, else "line"
    #: (the axis runs through the light interior of line art, or along the strokes of a stick figure).
    filled_fraction: float = 0.5

    def __post_init__(self) -> None:
        for name in ("stations_a", "stations_b"):
            lo, hi = getattr(self, name)
            if not 0.0 <= lo <= hi <= 1.0:
                raise InputError(f"{name} must be (first, last) with 0 <= first <= last <= 1, got {(lo, hi)}",
                                 field=name)
        if self.stations_per_end < 1:
            raise InputError("stations_per_end must be at least 1", field="stations_per_end")
        if not self.step > 0:
            raise InputError("step must be a positive number of pixels", field="step")


SCAN_SETTINGS = ScanSettings()


@dataclass(frozen=True)
class SkeletonWeights:
    """Level 3, the skeleton (paper §3.4.3; METHOD.md step 4c). Every row's residual is in metres.

    input : the modified pose x^m under the orthographic view (image-plane metres).
    prior : the time-aligned prior, per coordinate.
    bone : the linearised bone-length rows, divided by 2L so their residual is in metres.
    pca_dims : the subspace's size P (None: the full space).
    """

    input: float = 1.0
    prior: float = 0.3
    bone: float = 3.0
    pca_dims: int | None = 20
    #: Follow the drawing (celproxy.proxies.drawn_skeleton: bone lengths from the drawing, every marker
    #: on its drawn ray, planted feet); False: the paper's closed form on x^m with the prior's lengths.
    follow_drawing: bool = True
    #: ... its rows (metres): a drawn marker's distance from its ray; its offset along the ray from the
    #: level-1 depth (and an undrawn marker's from its level-1 point); the root-relative pose from the
    #: prior's; a planted foot's move between two contact frames
    ray: float = 1.0
    depth: float = 0.3
    pose: float = 0.05
    contact: float = 10.0
    #: times the bone rows are linearised about the current solution and the system solved again
    bone_iterations: int = 4
    #: the rig's offsets below a branching marker joint (a pelvis, a chest) fitted to the solved markers
    #: (celproxy.proxies.skeleton.fit_branch_offsets): on this many frames at most, evenly spread, with
    #: the joint angles solved again this many times
    branch_frames: int = 512
    branch_rounds: int = 2
    #: the joint angles' turn at a branching marker joint and the aim of each child's first own joint (a
    #: clavicle, a hip joint; celproxy.proxies.skeleton.markers_to_motion) alternate this many times: the
    #: turn is a compromise among the children that moves the joints aimed from (a CC rig's chest, 20°
    #: shrugs: 18 mm from the markers after one round, 9, 4.9, 2.6 mm after 2, 3, 4; 0.9 mm after 6)
    branch_aim_rounds: int = 4
    #: the quantile, over the frames, of a limb's level-1 length taken for its bone: a painted limb's
    #: drawn length varies from frame to frame; a bone longer than it is drawn can turn in depth to
    #: match it, one shorter cannot
    length_quantile: float = 0.5
    #: left and right limbs share one length unless the drawing's differ by more than this fraction
    asymmetry: float = 0.15
    #: a foot marker is planted where the prior's is within this height (m) of its lowest and slower
    #: than this speed (m/s)
    contact_height: float = 0.05
    contact_speed: float = 0.15
    #: ... and kept where the drawing agrees: its level-1 points stay within this distance (m) of their
    #: mean over the contact (a planted foot's level-1 points spread 1-3 cm; a prior that jumps, drawn
    #: walking, 10-20 cm)
    contact_drawn: float = 0.06


SKELETON_WEIGHTS = SkeletonWeights()


# ----------------------------------------------------------------------------------------------
# Choosing the prior from a library (celproxy.prior.search; find-prior)

#: Coarse view grid: this many azimuths, evenly spaced over the full turn (12: every 30°) ...
SEARCH_AZIMUTHS: int = 12
#: ... at these elevations, degrees (positive looks down on the character).
SEARCH_ELEVATIONS: tuple[float, ...] = (0.0, 20.0)
#: Sakoe-Chiba band of the search DTW, as a fraction of the drawing's frames (at least 2 frames).
SEARCH_BAND: float = 0.1
SEARCH_MIN_BAND: int = 2
#: Time scales tried: clip seconds per drawn second (1.25: the clip moves 25 % slower than the drawing).
SEARCH_SCALES: tuple[float, ...] = (0.8, 1.0, 1.25)
#: The search runs at the drawing's frame rate, but at most this many samples per second.
SEARCH_MAX_RATE: float = 30.0
#: The coarse search keeps this many distinct clips beyond ``top`` for the refinement to re-rank.
REFINE_EXTRA: int = 3
#: Refinement offsets around the coarse view, degrees.
REFINE_AZIMUTHS: tuple[float, ...] = (-10.0, 0.0, 10.0)
REFINE_ELEVATIONS: tuple[float, ...] = (-10.0, 0.0, 10.0)
#: The refinement lets the window move by this fraction of its length, or by REFINE_SHIFT seconds
#: if that is more (half a gait cycle: how far the other labelling's match lies).
REFINE_MARGIN: float = 0.25
REFINE_SHIFT: float = 0.6
#: Two segments of one clip are the same match when they share more than this fraction of the shorter.
SEGMENT_OVERLAP: float = 0.5
#: Entries of the distance matrices the lower bounds are computed in at once (float32: 4 bytes each).
LB_CELLS: int = 16_000_000


# ----------------------------------------------------------------------------------------------
# Timing of the prior (celproxy.pipeline)

#: Sub-frame timing refinement: clip frames searched on each side of the DTW's time, one pass per
#: span (coarse to fine), each in REFINE_STEPS steps.
REFINE_SPANS: tuple[float, ...] = (1.5, 0.4)
REFINE_STEPS: int = 5
#: A time warp that matches the drawing to less than this fraction of its duration in the prior is
#: reported (a prior that stands still where the drawing moves).
DEGENERATE_WARP: float = 0.25

#: m/s: a prior whose markers' centre moves faster than this between two clip frames jumps there (a cut,
#: the seam of a clip looped by joining it to itself: 4 m in one frame); a sprint is about 10 m/s
PRIOR_CUT_SPEED: float = 30.0


@dataclass(frozen=True)
class WarpSettings:
    """The slope-constrained time warp (celproxy.prior.timewarp.warp_path).

    Each drawn frame advances the prior by a bounded amount of its time, relative to the drawing's own
    pace: at least ``min_speed`` (so a 2 s drawing cannot collapse onto one prior pose), at most
    ``max_speed``. With ``allow_hold`` a drawn frame may also hold the prior still, at a cost of
    ``hold_penalty`` (in units of the normalised-pose distance) per held frame.
    """

    min_speed: float = 0.5
    max_speed: float = 3.0
    allow_hold: bool = False
    hold_penalty: float = 0.05
    #: drawn frames on each side over which the warp's times are averaged (its steps jitter)
    smoothing: int = 2


WARP_SETTINGS = WarpSettings()


# ----------------------------------------------------------------------------------------------
# Compositing the drawing over the renders (celproxy.compositing, METHOD.md step 5)

@dataclass(frozen=True)
class CompositeSettings:
    """Tolerances of the compositing (METHOD.md step 5).

    window_margin : the limb window's half-width is the collision volume's projected radius times this.
    window_pad_px : … plus this many pixels (the drawn line's own width, a radius a little small).
    dark_threshold : on the threshold path, a pixel is the figure's when its α is at least this
        (0.1: gray ≤ 229 in a line drawing; the soft edges of lines are part of the line).
    tie_px : limbs whose 2D distances to a pixel are within this many pixels are tied (depth decides).
    background_tolerance : in a segmentation without alpha, a pixel whose every channel is within this
        (0–1) of the background colour is background.
    """

    window_margin: float = 1.5
    window_pad_px: float = 3.0
    dark_threshold: float = 0.1
    tie_px: float = 1.0
    background_tolerance: float = 8.0 / 255.0
    #: The paper under a line drawing: the median colour of a border strip this fraction of the image's
    #: smaller side wide, taken as paper when every channel is at least ``paper_min`` and its darkest
    #: channel's median absolute deviation is at most ``paper_max_spread`` (an even sheet).
    paper_border: float = 0.02
    paper_min: float = 0.5
    paper_max_spread: float = 0.06
    #: pixels: composite refuses a drawing whose markers lie farther than this (median) from the proxy's
    #: attachment points in the image (level 1 puts them on the drawn markers: another shot's drawing)
    same_drawing_px: float = 2.0


COMPOSITE_SETTINGS = CompositeSettings()


@dataclass(frozen=True)
class OutputRules:
    """How output folders are replaced (celproxy.io.outdir; docs/promises.md)."""

    #: Seconds a run waits for another run writing the same output folder before it gives up.
    lock_timeout_s: float = 600.0
    #: Seconds between two tries of a lock another run holds.
    lock_poll_s: float = 0.05
    #: How many of a folder's foreign files an error message names.
    foreign_listed: int = 5
    #: From this many frames on, the USD stage is written by a child process while the other files
    #: are written (usd-core holds the GIL throughout, so a thread does not help); below, the child's
    #: start (about 0.4 s) costs more than it saves.
    usd_aside_frames: int = 4000


OUTPUT_RULES = OutputRules()


@dataclass(frozen=True)
class JsonLimits:
    """What a celproxy JSON file may hold (celproxy.io.jsonfile.parse_json): bounds that keep a hostile
    file from reaching Python's recursion or integer-digit limits, or exhausting memory."""

    #: Deepest nesting of arrays and objects; the deepest format (celproxy.proxy) nests 6.
    max_depth: int = 32
    #: Digits of a whole number (frame counts, pixel sizes and indices need far fewer).
    max_int_digits: int = 15
    #: Bytes of one JSON file (a 20,000-frame drawing is about 40 MB).
    max_bytes: int = 1 << 30


JSON_LIMITS = JsonLimits()


@dataclass(frozen=True)
class InputLimits:
    """The accepted range of numbers in input files, checked as they are read (docs/promises.md)."""

    #: Frames per second of a drawing or a clip: (0, max_fps].
    max_fps: float = 1000.0
    #: Frames per second below which a drawing is refused (one frame a minute).
    min_fps: float = 1.0 / 60.0
    #: Pixels of an image side: 1..max_image_side.
    max_image_side: int = 65536
    #: Pixels of an image celproxy decodes (Pillow's decompression-bomb guard at this size): 100 MP, a
    #: 12,000 x 8,000 scan (4.5 GB to solve a 6000 x 4500 sequence, measured)
    max_image_pixels: int = 100_000_000
    #: Metres of any coordinate in a proxy, camera or clip (a km-sized scene is a unit mistake).
    max_coordinate_m: float = 1.0e5
    #: Pixels of a camera's intrinsics (focal length, principal point): a 65,536 px image with a long lens.
    max_focal_px: float = 1.0e7
    #: Joints of a BVH hierarchy.
    max_joints: int = 1000
    #: Bytes of a BVH file read by celproxy (a long clip is tens of MB).
    max_bvh_bytes: int = 1 << 30
    #: Bytes of an annotation export celproxy imports (a CVAT XML of a long shot is tens of MB).
    max_annotation_bytes: int = 1 << 30
    #: Largest magnitude of a BVH number (an offset in millimetres or an angle in degrees): 10 km in mm.
    max_bvh_value: float = 1.0e7
    #: Metres of a drawn character's standing height (--height): a doll to a giant.
    height_range: tuple[float, float] = (0.1, 10.0)


INPUT_LIMITS = InputLimits()


@dataclass(frozen=True)
class RigMatching:
    """How a BVH rig is recognised as a humanoid by its structure (celproxy.core.rigs.match_rig).

    Lengths are fractions of the skeleton's *diameter* (the longest path between two joints of the rest
    pose: hand to toe, about 1.3 × the standing height), so that the rules hold in any unit.
    """

    #: A child branch of a joint counts as a limb when its longest path reaches this fraction of the
    #: diameter (arms and legs are 0.3-0.45 of it; fingers, toes, twist bones and the head 0.2 or less).
    limb_fraction: float = 0.2
    #: A limb chain needs at least this many joints with a bone of their own (zero offsets skipped).
    min_chain_joints: int = 3
    #: A chain is a leg when the line from its hub to its end lies within this angle of down (degrees;
    #: CMU's spread legs, hub to toe tip, are 29° off) ...
    leg_max_angle_deg: float = 50.0
    #: ... and its end lies within this fraction of the figure's height above its lowest joint (feet
    #: reach the floor; the hands of an A-pose end half-way up).
    foot_band: float = 0.25
    #: A chain whose hub-to-end line lies within this angle of up is a head (degrees).
    head_max_angle_deg: float = 45.0
    #: The bones of the head chain point within this angle of up (degrees).
    head_bone_max_angle_deg: float = 60.0
    #: The up direction estimated from the limbs snaps to the nearest axis within this angle (degrees).
    up_snap_deg: float = 30.0
    #: A joint whose offset is shorter than this fraction of the diameter sits on its parent.
    coincident_fraction: float = 1e-6
    #: The feet give the facing when their toes reach forward by this fraction of the leg's length ...
    facing_min_fraction: float = 0.02
    #: ... and that direction is at least this far from the line through the hips (degrees; turned-out
    #: ballet feet give none).
    facing_min_angle_to_hips_deg: float = 60.0
    #: A child of a hand joint within this angle of its main bone is a twist bone, not a finger (degrees).
    twist_max_angle_deg: float = 10.0


RIG_MATCHING = RigMatching()


# ----------------------------------------------------------------------------------------------
# The commands' defaults (the CLI's options and their help are generated from these)

@dataclass(frozen=True)
class CommandDefaults:
    """What a command does when an option is not given (``synth``'s are :class:`celproxy.synth.SynthOptions`'s)."""

    #: ``simulate --samples``: Cycles samples per pixel, a clean preview of cloth on 2 CPU cores.
    samples: int = 16
    #: ``simulate --resolution``: render size, percent of the drawing's.
    resolution: int = 100
    #: ``find-prior --top``: clips listed.
    top: int = 5
    #: ``demo``: what the demo simulates.
    demo_recipe: str = "skirt"
    #: ``batch --workers``: local Dask worker processes (one thread each).
    workers: int = 2


COMMAND_DEFAULTS = CommandDefaults()


@dataclass(frozen=True)
class SuggestSettings:
    """``celproxy propagate``: markers suggested between keyframes (:mod:`celproxy.prior.suggest`).

    Tracking is OpenCV's pyramidal Lucas–Kanade from the nearest keyframe on each side, started at the
    prior's suggestion; a track is kept when its forward–backward error is small and it stays near that
    suggestion (the prior says where the marker can be).
    """

    lk_window: int = 21  # pixels, the Lucas–Kanade window side
    lk_levels: int = 3  # pyramid levels above the image
    lk_iterations: int = 30
    forward_backward_px: float = 1.0  # a track whose return misses its start by more is dropped
    gate_fraction: float = 0.02  # of the image diagonal: a track this far from the prior's suggestion is dropped
    #: ... and, per marker, a track farther than gate_loo × the suggestion's own expected error (its
    #: left-out keyframes' RMS, at twice the spacing), but at least gate_min_px
    gate_loo: float = 2.0
    gate_min_px: float = 2.0
    track_px: float = 5.0  # px, the tracker's own expected error (on line art: the aperture problem along a line), against which a track and the suggestion are weighed
    confidence_px: float = 4.0  # pixels of disagreement that halve (roughly) a suggestion's confidence


SUGGEST_SETTINGS = SuggestSettings()
__all__ += ["SuggestSettings", "SUGGEST_SETTINGS"]


@dataclass(frozen=True)
class Settings:
    """Every weight class a solve uses, by section: what ``--weight SECTION.NAME=VALUE`` reaches."""

    camera: CameraWeights = CAMERA_WEIGHTS
    registration: RegistrationWeights = REGISTRATION_WEIGHTS
    warp: WarpSettings = WARP_SETTINGS
    points: PointWeights = POINT_WEIGHTS
    scan: ScanSettings = SCAN_SETTINGS
    skeleton: SkeletonWeights = SKELETON_WEIGHTS
    suggest: SuggestSettings = SUGGEST_SETTINGS


SETTINGS = Settings()

__all__ += ["RigMatching", "RIG_MATCHING", "MIN_MARKERS", "CommandDefaults", "COMMAND_DEFAULTS", "Settings", "SETTINGS"]
