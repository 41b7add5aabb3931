"""The one rectification: a photo of flat ground, its camera and attitude -> the level, nadir view.

Every path into recognition that is not a nadir frame of the grid's size goes through here:
the navigator (a camera tilted on its mount, or pitching with the body in transit), ``uasnav
locate`` (real photos with their EXIF/XMP camera) and ``uasnav replay`` (recorded video).

Geometry (pure, tested against full projection):

* Camera axes are OpenCV's and pixels address their centres (docs/architecture.md);
  ``ned_from_camera`` is the camera's attitude (:mod:`uasnav.frames` turns gimbal angles or a
  body mount into it); ``height_m`` is the height above the ground under the camera.
* A pixel ``p`` sees the ray ``d = ned_from_camera K^-1 p``; it meets the ground ``height_m``
  below where ``(north, east) = height_m (d_N, d_E) / d_D``. As a homography,
  ``(east, north, 1) ~ G p`` with ``G = diag(h, h, 1) [row_E; row_N; row_D] (ned_from_camera K^-1)``
  (:func:`ground_from_image`), offsets from the camera's nadir point, east first as every
  horizontal pair in this package. Pixels with ``d_D <= 0`` look at or above the horizon.

The rectified view is **level and heading-up** at a chosen ground sample distance: its top
points along ``heading_ned_rad``, the compass direction in which the photo's vertical centre line
runs up the image on the ground (for a nadir camera: where the image top points; for a tilted
one: where it looks). The recogniser turns it north-up itself with that heading (as it does with
every frame and the compass), masking the corners it rotates in, so that the composition is the
nadir, north-up view at the tile GSD without invalid borders. Of the photo's ground footprint only
the valid part is kept: the largest rectangle of at most ``max_extent_m`` inside it (within
``max_off_nadir_rad`` of the vertical: far, grazing ground is blurred and hidden by relief), the
nearest such to the camera. :attr:`Rectified.nadir_px` is where the camera itself stands in it,
so that a match gives the camera's ground position, not the image centre's.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import cv2
import numpy as np
from numpy.typing import ArrayLike, NDArray

from uasnav.errors import VisionError

FloatArray = NDArray[np.float64]

#: beyond this angle from the vertical the ground is not used (at 60 m: 129 m away)
DEFAULT_MAX_OFF_NADIR_RAD = math.radians(65.0)
#: rectangles within this fraction of the largest one are as good; the nearest to the camera wins
_AREA_TOLERANCE = 0.98


@dataclass(frozen=True)
class PinholeCamera:
    """Pinhole intrinsics of an image of ``width_px`` x ``height_px`` (pixel-centre convention).

    ``cx_px, cy_px`` is the principal point: ``((W - 1) / 2, (H - 1) / 2)`` for a centred one.
    Lens distortion is not modelled (a photo should be undistorted, e.g. DJI's dewarped JPEGs).
    """

    width_px: int
    height_px: int
    fx_px: float
    fy_px: float
    cx_px: float
    cy_px: float

    def __post_init__(self) -> None:
        if self.width_px < 2 or self.height_px < 2:
            raise VisionError(f"camera image must be at least 2x2 px, got {self.width_px}x{self.height_px}")
        for name in ("fx_px", "fy_px"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0):
                raise VisionError(f"camera {name} must be a positive number of pixels, got {value!r}")
        for name, size in (("cx_px", self.width_px), ("cy_px", self.height_px)):
            value = getattr(self, name)
            if not (math.isfinite(value) and -0.5 <= value <= size - 0.5):
                raise VisionError(
                    f"camera {name} must lie inside the image (0..{size - 1} px), got {value!r}"
                )

    @classmethod
    def from_hfov(cls, width_px: int, height_px: int, hfov_rad: float) -> PinholeCamera:
        """Square pixels, a centred principal point and a horizontal field of view."""
        if not (0.0 < hfov_rad < math.pi):
            raise VisionError(
                f"horizontal field of view must be in (0, 180) deg, got {math.degrees(hfov_rad)!r}"
            )
        focal = width_px / 2.0 / math.tan(hfov_rad / 2.0)
        return cls(width_px, height_px, focal, focal, (width_px - 1) / 2.0, (height_px - 1) / 2.0)

    @property
    def matrix(self) -> FloatArray:
        return np.array([[self.fx_px, 0.0, self.cx_px], [0.0, self.fy_px, self.cy_px], [0.0, 0.0, 1.0]])

    def resized(self, width_px: int, height_px: int) -> PinholeCamera:
        """The same camera for the image resized to ``width_px`` x ``height_px`` (pixel centres kept)."""
        sx, sy = width_px / self.width_px, height_px / self.height_px
        return PinholeCamera(
            width_px,
            height_px,
            self.fx_px * sx,
            self.fy_px * sy,
            (self.cx_px + 0.5) * sx - 0.5,
            (self.cy_px + 0.5) * sy - 0.5,
        )


def _check_view(ned_from_camera: ArrayLike, height_m: float) -> FloatArray:
    rotation = np.asarray(ned_from_camera, dtype=np.float64)
    if rotation.shape != (3, 3) or not np.all(np.isfinite(rotation)):
        raise VisionError(f"ned_from_camera must be a finite 3x3 rotation, got shape {rotation.shape}")
    if not np.allclose(rotation.T @ rotation, np.eye(3), atol=1e-6) or np.linalg.det(rotation) < 0:
        raise VisionError("ned_from_camera is not a proper rotation matrix")
    if not (math.isfinite(height_m) and height_m > 0.0):
        raise VisionError(
            f"height above the ground must be a positive number of metres, got {height_m!r}; "
            "rectification needs the camera above the ground"
        )
    return rotation


def ground_from_image(camera: PinholeCamera, ned_from_camera: ArrayLike, height_m: float) -> FloatArray:
    """3x3 ``G``: ``(east, north, 1) ~ G (col, row, 1)``, metres from the camera's nadir point.

    The third component of ``G p`` is the ray's downward part: positive for pixels that see the
    ground, zero or negative at and above the horizon.
    """
    rotation = _check_view(ned_from_camera, height_m)
    ned_from_pixel = rotation @ np.linalg.inv(camera.matrix)
    return np.array([height_m * ned_from_pixel[1], height_m * ned_from_pixel[0], ned_from_pixel[2]])


def image_from_ground(camera: PinholeCamera, ned_from_camera: ArrayLike, height_m: float) -> FloatArray:
    """3x3 ``H`` with ``(col, row, 1) ~ H (east, north, 1)``: where a ground point appears."""
    return np.asarray(np.linalg.inv(ground_from_image(camera, ned_from_camera, height_m)), dtype=np.float64)


def ground_points(homography: FloatArray, pixels_xy: ArrayLike) -> tuple[FloatArray, NDArray[np.bool_]]:
    """``[N, 2]`` (east, north) of pixels ``[N, 2]`` and whether each sees the ground."""
    p = np.asarray(pixels_xy, dtype=np.float64).reshape(-1, 2)
    h = np.c_[p, np.ones(len(p))] @ homography.T
    sees = h[:, 2] > 1e-12
    w = np.where(sees, h[:, 2], 1.0)
    return h[:, :2] / w[:, None], sees


def view_heading_ned_rad(camera: PinholeCamera, ned_from_camera: ArrayLike, height_m: float = 1.0) -> float:
    """The compass direction of the rectified view's top (see the module docstring).

    The ground direction in which the photo's vertical centre line runs up, at the principal
    point (at the bottom centre when the principal point sees no ground).
    """
    g = ground_from_image(camera, ned_from_camera, height_m)
    for col, row in ((camera.cx_px, camera.cy_px), (camera.cx_px, camera.height_px - 1.0)):
        points, sees = ground_points(g, [(col, row), (col, row - 1.0)])
        if sees.all():
            east, north = points[1] - points[0]
            return math.atan2(east, north)
    raise VisionError(
        "the camera looks at or above the horizon: no ground under its image centre to rectify; "
        "check the pitch (-90 deg = straight down)"
    )


@dataclass(frozen=True)
class Rectification:
    """Where the rectified view lies (pure geometry; :func:`rectify` applies it to pixels).

    ``rectified_from_image``: 3x3 homography from photo pixels to view pixels; ``gsd_m`` metres
    per view pixel; ``heading_ned_rad`` the compass direction of the view's top; ``nadir_px`` the
    view pixel ``(col, row)`` under the camera (it may lie outside the view); ``ground_from_view``
    ``[2, 3]``: view pixel -> (east, north) metres from the nadir point; ``footprint_en_m``
    ``[N, 2]``: the photo's usable ground footprint, (east, north) from the nadir point.
    """

    camera: PinholeCamera
    size_px: tuple[int, int]
    gsd_m: float
    heading_ned_rad: float
    rectified_from_image: FloatArray
    nadir_px: tuple[float, float]
    ground_from_view: FloatArray
    footprint_en_m: FloatArray

    @property
    def extent_m(self) -> tuple[float, float]:
        return self.size_px[0] * self.gsd_m, self.size_px[1] * self.gsd_m

    def ground_en_m(self, view_xy: ArrayLike) -> FloatArray:
        """(east, north) from the nadir point of view pixels ``[N, 2]`` (or one ``[2]``)."""
        p = np.asarray(view_xy, dtype=np.float64)
        return p @ self.ground_from_view[:, :2].T + self.ground_from_view[:, 2]

    @property
    def view_corners_en_m(self) -> FloatArray:
        """``[4, 2]`` ground corners of the view (top-left, top-right, bottom-right, bottom-left)."""
        w, h = self.size_px
        return self.ground_en_m(
            np.array([[-0.5, -0.5], [w - 0.5, -0.5], [w - 0.5, h - 0.5], [-0.5, h - 0.5]])
        )


def _clip_halfplane(polygon: FloatArray, normal: FloatArray, offset: float) -> FloatArray:
    """Sutherland-Hodgman: the part of a convex polygon ``[N, 2]`` with ``normal . p >= offset``."""
    out: list[FloatArray] = []
    n = len(polygon)
    for i in range(n):
        a, b = polygon[i], polygon[(i + 1) % n]
        da, db = float(normal @ a) - offset, float(normal @ b) - offset
        if da >= 0:
            out.append(a)
        if (da >= 0) != (db >= 0):
            out.append(a + (b - a) * (da / (da - db)))
    return np.array(out, dtype=np.float64).reshape(-1, 2)


def usable_footprint(
    camera: PinholeCamera,
    ned_from_camera: ArrayLike,
    height_m: float,
    *,
    max_off_nadir_rad: float = DEFAULT_MAX_OFF_NADIR_RAD,
) -> FloatArray:
    """``[N, 2]`` (east, north) polygon of the ground the photo shows within ``max_off_nadir_rad``
    of the vertical (convex; empty ``[0, 2]`` when it shows none)."""
    g = ground_from_image(camera, ned_from_camera, height_m)
    w, h = camera.width_px, camera.height_px
    image = np.array([[-0.5, -0.5], [w - 0.5, -0.5], [w - 0.5, h - 0.5], [-0.5, h - 0.5]])
    # Keep the part of the image whose rays point down by a margin: its ground image is bounded.
    depth_row = g[2]
    scale = float(np.max(np.abs(np.c_[image, np.ones(4)] @ depth_row))) or 1.0
    clipped = _clip_halfplane(image, depth_row[:2], 1e-6 * scale - depth_row[2])
    if len(clipped) < 3:
        return np.zeros((0, 2))
    polygon, _ = ground_points(g, clipped)
    radius = height_m * math.tan(max_off_nadir_rad)
    for angle in np.linspace(0.0, 2.0 * math.pi, 48, endpoint=False):
        normal = -np.array([math.cos(angle), math.sin(angle)])
        polygon = _clip_halfplane(polygon, normal, -radius)
        if len(polygon) < 3:
            return np.zeros((0, 2))
    return polygon


def _spans(polygon: FloatArray, ys: FloatArray) -> tuple[FloatArray, FloatArray]:
    """Left and right x of a convex polygon at each y (NaN where the line misses it)."""
    left = np.full(len(ys), np.inf)
    right = np.full(len(ys), -np.inf)
    for i in range(len(polygon)):
        (x1, y1), (x2, y2) = polygon[i], polygon[(i + 1) % len(polygon)]
        if abs(y2 - y1) < 1e-12:
            on = np.abs(ys - y1) < 1e-9
            left[on] = np.minimum(left[on], min(x1, x2))
            right[on] = np.maximum(right[on], max(x1, x2))
            continue
        t = (ys - y1) / (y2 - y1)
        inside = (t >= 0.0) & (t <= 1.0)
        x = x1 + t * (x2 - x1)
        left[inside] = np.minimum(left[inside], x[inside])
        right[inside] = np.maximum(right[inside], x[inside])
    missing = ~(left <= right)
    left[missing] = np.nan
    right[missing] = np.nan
    return left, right


def _rectangles(
    polygon: FloatArray, y_bottom: FloatArray, y_top: FloatArray, max_width: float
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """For (bottom, top) pairs: the widest rectangle's ``x0``, ``width`` (capped) and free span's left."""
    # A hair inside the ends: a footprint edge that should be level is level only to rounding.
    inset = 1e-7 * (1.0 + float(np.max(np.abs(polygon))))
    left_b, right_b = _spans(polygon, y_bottom + inset)
    left_t, right_t = _spans(polygon, y_top - inset)
    lefts, rights = np.fmax(left_b, left_t), np.fmin(right_b, right_t)
    width = np.minimum(rights - lefts, max_width)
    width = np.where(np.isfinite(width) & (width > 0) & (y_top > y_bottom), width, 0.0)
    # Nearest to the origin: slide the rectangle toward x = 0 within its free span.
    x0 = np.clip(-width / 2.0, lefts, rights - width)
    return np.nan_to_num(x0), width, lefts


def _distance_to_origin(x0: FloatArray, width: FloatArray, y0: FloatArray, height: FloatArray) -> FloatArray:
    dx = np.maximum(0.0, np.maximum(x0, -(x0 + width)))
    dy = np.maximum(0.0, np.maximum(y0, -(y0 + height)))
    return np.asarray(np.hypot(dx, dy))


def _pick(area: FloatArray, distance: FloatArray, largest: float = 0.0) -> int:
    """The nearest of the rectangles within 2 % of the largest area (``largest`` if it is larger);
    the largest among equals."""
    good = area >= _AREA_TOLERANCE * max(float(area.max()), largest)
    return int(np.lexsort((-area, np.where(good, np.round(distance, 6), np.inf)))[0])


def largest_rectangle(
    polygon_xy: FloatArray, max_size: tuple[float, float], step: float
) -> tuple[float, float, float, float] | None:
    """The axis-aligned rectangle ``(x0, y0, width, height)`` of at most ``max_size`` inside a
    convex polygon with the largest area (within 2 %), the nearest to the origin among those.

    For a convex polygon the left edge ``L(y)`` is convex and the right edge ``R(y)`` concave,
    so a rectangle over ``[y0, y1]`` fits iff it lies within ``max(L(y0), L(y1))`` and
    ``min(R(y0), R(y1))``: every (bottom, top) pair on a coarse grid is checked at once, and the
    best pair is refined to ``step``.
    """
    if len(polygon_xy) < 3:
        return None
    max_w, max_h = max_size
    y_low, y_high = float(polygon_xy[:, 1].min()), float(polygon_xy[:, 1].max())
    if y_high - y_low <= step:
        return None
    coarse = max(step, min(max_h, y_high - y_low) / 48.0)
    ys = np.unique(np.r_[np.arange(y_low, y_high, coarse), y_high])
    bottom, top = np.meshgrid(ys, ys, indexing="ij")
    keep = (top > bottom) & (top - bottom <= max_h + 1e-9)
    bottom, top = bottom[keep], top[keep]
    x0, width, _ = _rectangles(polygon_xy, bottom, top, max_w)
    if not (width > 0).any():
        return None
    area = width * (top - bottom)
    i = _pick(area, _distance_to_origin(x0, width, bottom, top - bottom))
    largest = float(area.max())
    # Refine the chosen pair to ``step`` within one coarse cell of each end.
    offsets = np.arange(-coarse, coarse + 0.5 * step, step)
    b = np.clip(bottom[i] + offsets, y_low, y_high)
    t = np.clip(top[i] + offsets, y_low, y_high)
    bottom, top = (v.ravel() for v in np.meshgrid(b, t, indexing="ij"))
    top = np.minimum(top, bottom + max_h)
    x0, width, _ = _rectangles(polygon_xy, bottom, top, max_w)
    area = width * (top - bottom)
    j = _pick(area, _distance_to_origin(x0, width, bottom, top - bottom), largest)
    if width[j] <= 0:
        return None
    return float(x0[j]), float(bottom[j]), float(width[j]), float(top[j] - bottom[j])


def plan_rectification(
    camera: PinholeCamera,
    ned_from_camera: ArrayLike,
    height_m: float,
    *,
    gsd_m: float,
    max_extent_m: tuple[float, float],
    max_off_nadir_rad: float = DEFAULT_MAX_OFF_NADIR_RAD,
) -> Rectification:
    """Where the level, heading-up view at ``gsd_m`` lies in the photo (module docstring).

    ``max_extent_m``: (across, along the heading) at most, e.g. the landmark tile's footprint.
    Raises :class:`VisionError` when the photo shows no usable ground.
    """
    if not (math.isfinite(gsd_m) and gsd_m > 0):
        raise VisionError(f"rectified gsd_m must be a positive number of metres per pixel, got {gsd_m!r}")
    if not all(math.isfinite(v) and v > 0 for v in max_extent_m):
        raise VisionError(f"max_extent_m must be two positive lengths, got {max_extent_m!r}")
    heading = view_heading_ned_rad(camera, ned_from_camera, height_m)
    footprint = usable_footprint(camera, ned_from_camera, height_m, max_off_nadir_rad=max_off_nadir_rad)
    if len(footprint) < 3:
        raise VisionError(
            "the photo shows no ground within "
            f"{math.degrees(max_off_nadir_rad):.0f} deg of the vertical; check the pitch (-90 deg = straight down)"
        )
    c, s = math.cos(heading), math.sin(heading)
    # (right, forward) of the heading frame from (east, north)
    heading_from_en = np.array([[c, -s], [s, c]])
    polygon = footprint @ heading_from_en.T
    rectangle = largest_rectangle(polygon, max_extent_m, gsd_m)
    if rectangle is None:
        raise VisionError("the photo's usable ground footprint is empty")
    x0, y0, width_m, height_rect_m = rectangle
    # Whole pixels inside the rectangle (a rectangle of exactly 640 x 0.15 m is 640 px, not 639).
    size = (
        max(1, math.floor(width_m / gsd_m + 1e-6)),
        max(1, math.floor(height_rect_m / gsd_m + 1e-6)),
    )
    # Centre the whole-pixel view in the rectangle.
    x0 += (width_m - size[0] * gsd_m) / 2.0
    y_top = y0 + height_rect_m - (height_rect_m - size[1] * gsd_m) / 2.0
    # View pixel (c, r) centre -> (right, forward): right = x0 + (c + .5) g, forward = y_top - (r + .5) g.
    heading_from_view = np.array(
        [[gsd_m, 0.0, x0 + 0.5 * gsd_m], [0.0, -gsd_m, y_top - 0.5 * gsd_m], [0.0, 0.0, 1.0]]
    )
    en_from_heading = np.eye(3)
    en_from_heading[:2, :2] = heading_from_en.T
    ground_from_view = en_from_heading @ heading_from_view
    view_from_ground = np.linalg.inv(ground_from_view)
    rectified_from_image = view_from_ground @ ground_from_image(camera, ned_from_camera, height_m)
    nadir = view_from_ground @ np.array([0.0, 0.0, 1.0])
    return Rectification(
        camera=camera,
        size_px=size,
        gsd_m=float(gsd_m),
        heading_ned_rad=heading,
        rectified_from_image=rectified_from_image / rectified_from_image[2, 2]
        if abs(rectified_from_image[2, 2]) > 1e-12
        else rectified_from_image,
        nadir_px=(float(nadir[0] / nadir[2]), float(nadir[1] / nadir[2])),
        ground_from_view=ground_from_view[:2].copy(),
        footprint_en_m=footprint,
    )


def rectify(image_bgr: NDArray[np.uint8], plan: Rectification) -> NDArray[np.uint8]:
    """The rectified view ``uint8 [h, w, (3)]`` of a photo (the plan's camera's size).

    A photo much finer than the view is averaged down first (``warpPerspective`` samples, it
    does not average): a 2.5 cm/px drone photo into a 15 cm/px view would otherwise alias.
    """
    height, width = image_bgr.shape[:2]
    if (width, height) != (plan.camera.width_px, plan.camera.height_px):
        raise VisionError(
            f"photo is {width}x{height} px but its camera model is for "
            f"{plan.camera.width_px}x{plan.camera.height_px}; give the camera of this image size"
        )
    # Finest ground sampling in the photo: its Jacobian at the footprint points nearest the nadir.
    source_gsd = _finest_photo_gsd_m(plan)
    homography = plan.rectified_from_image
    factor = source_gsd / plan.gsd_m
    if factor < 0.6:
        small_w, small_h = max(8, round(width * factor)), max(8, round(height * factor))
        image_bgr = np.asarray(cv2.resize(image_bgr, (small_w, small_h), interpolation=cv2.INTER_AREA))
        sx, sy = small_w / width, small_h / height
        # Pixel centres: small = (photo + 0.5) s - 0.5.
        photo_from_small = np.array([[1 / sx, 0.0, 0.5 / sx - 0.5], [0.0, 1 / sy, 0.5 / sy - 0.5], [0, 0, 1]])
        homography = homography @ photo_from_small
    return np.asarray(
        cv2.warpPerspective(
            image_bgr, homography, plan.size_px, flags=cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE
        ),
        dtype=np.uint8,
    )


def _finest_photo_gsd_m(plan: Rectification) -> float:
    """Metres per photo pixel at the view's best-resolved corner (the nearest ground)."""
    view_from_photo = plan.rectified_from_image
    w, h = plan.size_px
    best = math.inf
    for vx, vy in (
        (0.0, 0.0),
        (w - 1.0, 0.0),
        (0.0, h - 1.0),
        (w - 1.0, h - 1.0),
        ((w - 1) / 2, (h - 1) / 2),
    ):
        photo = np.linalg.solve(view_from_photo, np.array([vx, vy, 1.0]))
        if abs(photo[2]) < 1e-12:
            continue
        px = photo[:2] / photo[2]
        # View pixels per photo pixel along x and y, by finite differences.
        pts = np.array([[px[0], px[1], 1.0], [px[0] + 1.0, px[1], 1.0], [px[0], px[1] + 1.0, 1.0]])
        mapped = pts @ view_from_photo.T
        mapped = mapped[:, :2] / mapped[:, 2:3]
        stretch = max(np.linalg.norm(mapped[1] - mapped[0]), np.linalg.norm(mapped[2] - mapped[0]))
        best = min(best, float(stretch) * plan.gsd_m)
    return best if math.isfinite(best) else plan.gsd_m


__all__ = [
    "DEFAULT_MAX_OFF_NADIR_RAD",
    "PinholeCamera",
    "Rectification",
    "ground_from_image",
    "ground_points",
    "image_from_ground",
    "largest_rectangle",
    "plan_rectification",
    "rectify",
    "usable_footprint",
    "view_heading_ned_rad",
]
