"""The pictures a curator looks at: the best view coloured by saliency with a colour bar,
thumbnails, PNG bytes, and per-vertex colours for a coloured PLY.

Saliency is shown on a log scale mapped robustly: ``log`` of the saliency (zeros are lifted
to the smallest positive value), then the 2nd-98th percentiles stretched to [0, 1] and the
tails clipped, so a handful of extreme vertices neither wash out the rest nor take the whole
colour range. The colour map is Turbo (warm = salient: blue, cyan, green, yellow, red; its
nearly black ends trimmed), built in as a 256-entry table; it keeps enough lightness across
its range for the relief to stay readable under the light shading the pictures use. No
matplotlib at runtime.
"""

from __future__ import annotations

import io
import os
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from workers.geometry.render import Renderer, default_renderer
from workers.geometry.views import Camera

__all__ = [
    "TURBO",
    "colour_map",
    "png_bytes",
    "saliency_colours",
    "saliency_levels",
    "saliency_picture",
    "thumbnail",
]


def _turbo_table(count: int = 256, low: float = 0.05, high: float = 0.95) -> NDArray[np.uint8]:
    # Google's Turbo colour map, in its published polynomial approximation (Apache-2.0,
    # A. Mikhailov / R. Du), sampled once into a table. Both ends of Turbo are nearly black;
    # the table keeps [0.05, 0.95] so the lowest and highest saliency stay light enough to
    # show the shading of the relief.
    x = np.linspace(low, high, count)
    powers4 = np.stack([np.ones_like(x), x, x**2, x**3], axis=1)
    powers2 = np.stack([x**4, x**5], axis=1)
    red4 = np.array([0.13572138, 4.61539260, -42.66032258, 132.13108234])
    green4 = np.array([0.09140261, 2.19418839, 4.84296658, -14.18503333])
    blue4 = np.array([0.10667330, 12.64194608, -60.58204836, 110.36276771])
    red2 = np.array([-152.94239396, 59.28637943])
    green2 = np.array([4.27729857, 2.82956604])
    blue2 = np.array([-89.90310912, 27.34824973])
    rgb = np.stack(
        [
            powers4 @ red4 + powers2 @ red2,
            powers4 @ green4 + powers2 @ green2,
            powers4 @ blue4 + powers2 @ blue2,
        ],
        axis=1,
    )
    return np.clip(np.rint(rgb * 255), 0, 255).astype(np.uint8)


#: The colour map: (256, 3) uint8, low to high.
TURBO: NDArray[np.uint8] = _turbo_table()


def colour_map(levels: ArrayLike) -> NDArray[np.uint8]:
    """Levels in [0, 1] (clipped) to Turbo RGB.

    Parameters
    ----------
    levels : (...) float
        Clipped to [0, 1]; 0 is the cold end, 1 the warm end.

    Returns
    -------
    (..., 3) uint8
        RGB from :data:`TURBO`, nearest of its 256 entries.

    References
    ----------
    .. [1] A. Mikhailov, "Turbo, An Improved Rainbow Colormap for Visualization", Google AI
       Blog, 2019: the colour map.
    .. [2] Seed 001, "Analysing the Decorative Style of 3D Heritage Collections based on
       Shape Saliency", §5.1 and Fig. 5: "warmer colour denotes salient regions".
    """
    t = np.clip(np.asarray(levels, dtype=np.float64), 0.0, 1.0)
    out: NDArray[np.uint8] = TURBO[np.rint(t * (len(TURBO) - 1)).astype(np.int64)]
    return out


#: Decades of saliency shown below its 99th percentile (lower values take the lowest colour).
#: The diffusion reading is a curvature: on a moulding most of it lies within a decade of the
#: top, and at 3 decades every curved surface took the same orange (looked at side by side
#: with 1.5, 1 and a linear scale on Laurana and three mouldings).
DISPLAY_DECADES: float = 1.0


def saliency_levels(
    saliency: ArrayLike, *, percentiles: tuple[float, float] = (2, 98)
) -> NDArray[np.float64]:
    """Per-vertex saliency to [0, 1]: log, then the given percentiles stretched to 0 and 1.

    Values are lifted to the smallest positive saliency, and to :data:`DISPLAY_DECADES` below
    the 99th percentile, before the log; when the percentiles
    coincide (most vertices equal) the full range is used instead; a constant saliency maps
    to 0 everywhere (nothing stands out).

    Parameters
    ----------
    saliency : (n,) float
        Finite, non-negative per-vertex saliency.
    percentiles : (2,) float, default (2, 98)
        The percentiles of the log saliency mapped to 0 and 1.

    Returns
    -------
    (n,) float64
        Levels in [0, 1].

    Raises
    ------
    ValueError
        If the saliency is negative or not finite.

    References
    ----------
    .. [1] Seed 001, "Analysing the Decorative Style of 3D Heritage Collections based on
       Shape Saliency", §5.1: the saliency map is shown as "the logarithm of" the aggregated
       saliency "for a better visualisation effect".
    """
    s = np.asarray(saliency, dtype=np.float64).reshape(-1)
    if not np.all(np.isfinite(s)) or np.any(s < 0):
        raise ValueError("saliency must be finite and non-negative")
    positive = s[s > 0]
    if len(positive) == 0:
        return np.zeros(len(s))
    # at most DISPLAY_DECADES below the 99th percentile: a flat face's round-off (1e-15)
    # would otherwise stretch the scale over decades and paint everything else one colour
    floor = max(float(positive.min()), float(np.percentile(s, 99)) * 10.0**-DISPLAY_DECADES)
    logs = np.log(np.maximum(s, floor))
    low, high = np.percentile(logs, percentiles)
    if not high > low:
        low, high = logs.min(), logs.max()
    if not high > low:
        return np.zeros(len(s))
    levels: NDArray[np.float64] = np.clip((logs - low) / (high - low), 0.0, 1.0)
    return levels


def saliency_colours(saliency: ArrayLike) -> NDArray[np.uint8]:
    """Opaque RGBA vertex colours for a coloured PLY, e.g.
    ``workers.geometry.mesh_write.encode_ply(vertices, faces, saliency_colours(s))``.

    Parameters
    ----------
    saliency : (n,) float
        Finite, non-negative per-vertex saliency.

    Returns
    -------
    (n, 4) uint8
        :func:`colour_map` of :func:`saliency_levels`, alpha 255.

    References
    ----------
    .. [1] Seed 001, "Analysing the Decorative Style of 3D Heritage Collections based on
       Shape Saliency", §5.1 and Fig. 5: saliency maps, warmer colour = more salient.
    .. [2] A. Mikhailov, "Turbo, An Improved Rainbow Colormap for Visualization", Google AI
       Blog, 2019.
    """
    rgb = colour_map(saliency_levels(saliency))
    return np.concatenate([rgb, np.full((len(rgb), 1), 255, dtype=np.uint8)], axis=1)


def saliency_picture(
    vertices: ArrayLike,
    faces: ArrayLike,
    camera: Camera,
    saliency: ArrayLike,
    *,
    size: int = 256,
    margin: float = 0.05,
    shading: float = 0.5,
    renderer: Renderer | None = None,
) -> NDArray[np.uint8]:
    """The view from ``camera``, framed on the object, coloured by saliency
    (:func:`saliency_colours`) and lightly shaded, on white, with a colour bar at the right
    labelled ``high`` (top) and ``low`` (bottom).

    Parameters
    ----------
    vertices : (n, 3) float
    faces : (m, 3) int
    camera : Camera
        E.g. the best view's; reframed with :meth:`Camera.framed`.
    saliency : (n,) float
        Finite, non-negative per-vertex saliency.
    size : int, default 256
        Height of the picture and side of the view, pixels.
    margin : float, default 0.05
        As in :meth:`Camera.framed`.
    shading : float, default 0.5
        As in :meth:`workers.geometry.render.Renderer.coloured`.
    renderer : Renderer, optional
        Default :func:`workers.geometry.render.default_renderer`.

    Returns
    -------
    (size, size + bar, 3) uint8
        RGB; the bar is ``max(40, size // 5)`` pixels wide.

    References
    ----------
    .. [1] Seed 001, "Analysing the Decorative Style of 3D Heritage Collections based on
       Shape Saliency", §5.1 and Fig. 5 (saliency maps) and §5.2 (the best 2D view).
    """
    renderer = renderer or default_renderer()
    colours = saliency_colours(saliency)
    framed = camera.framed(vertices, margin)
    with renderer.upload(vertices, faces, colours=colours) as mesh:
        view = renderer.coloured(
            mesh, framed.view_matrix(), framed.projection_matrix(), size, shading=shading
        )
    return np.concatenate([view, _colour_bar(size)], axis=1)


#: The colour a scan without colours is shown in: unpainted plaster.
PLASTER_RGB: tuple[int, int, int] = (236, 230, 218)


def colour_picture(
    vertices: ArrayLike,
    faces: ArrayLike,
    camera: Camera,
    colours: ArrayLike | None = None,
    *,
    size: int = 512,
    margin: float = 0.05,
    shading: float = 0.85,
    renderer: Renderer | None = None,
) -> NDArray[np.uint8]:
    """The view from ``camera`` in the scan's own colours (or plaster), shaded, on white.

    Parameters
    ----------
    vertices : (n, 3) float
    faces : (m, 3) int
    camera : Camera
        E.g. the best view's; reframed with :meth:`Camera.framed`.
    colours : (n, 3) or (n, 4) uint8, optional
        Per-vertex colours as the file stores them (alpha ignored); ``None``:
        :data:`PLASTER_RGB` everywhere.
    size : int, default 512
        Side of the picture, pixels.
    margin : float, default 0.05
        As in :meth:`Camera.framed`.
    shading : float, default 0.85
        As in :meth:`workers.geometry.render.Renderer.coloured`: mostly lit, so the relief
        reads also where the colours are flat.
    renderer : Renderer, optional
        Default :func:`workers.geometry.render.default_renderer`.

    Returns
    -------
    (size, size, 3) uint8
        RGB.
    """
    renderer = renderer or default_renderer()
    n = len(np.asarray(vertices))
    if colours is None:
        rgba = np.tile(np.array([*PLASTER_RGB, 255], dtype=np.uint8), (n, 1))
    else:
        given = np.asarray(colours, dtype=np.uint8)
        if given.ndim != 2 or given.shape[0] != n or given.shape[1] not in (3, 4):
            raise ValueError(f"colours must have shape ({n}, 3) or ({n}, 4), not {given.shape}")
        rgba = np.concatenate([given[:, :3], np.full((n, 1), 255, dtype=np.uint8)], axis=1)
    framed = camera.framed(vertices, margin)
    with renderer.upload(vertices, faces, colours=rgba) as mesh:
        return renderer.coloured(
            mesh, framed.view_matrix(), framed.projection_matrix(), size, shading=shading
        )


def _colour_bar(height: int) -> NDArray[np.uint8]:
    from PIL import Image, ImageDraw, ImageFont

    width = max(40, height // 5)
    font_size = max(9, height // 24)
    try:
        font: Any = ImageFont.load_default(size=font_size)
    except TypeError:  # Pillow < 10.1: the fixed bitmap font
        font = ImageFont.load_default()
    panel = Image.new("RGB", (width, height), (255, 255, 255))
    draw = ImageDraw.Draw(panel)
    label_height = int(np.ceil(font_size * 1.25)) + 2
    top, bottom = label_height + 2, height - label_height - 2
    strip_width = max(8, width // 4)
    left = (width - strip_width) // 2
    if bottom - top >= 2:
        levels = np.linspace(1.0, 0.0, bottom - top)
        strip = np.repeat(colour_map(levels)[:, None, :], strip_width, axis=1)
        panel.paste(Image.fromarray(strip), (left, top))
        draw.rectangle(
            (left - 1, top - 1, left + strip_width, bottom), outline=(96, 96, 96), width=1
        )
    for text, y in (("high", 1), ("low", height - label_height + 1)):
        box = draw.textbbox((0, 0), text, font=font)
        x = (width - (box[2] - box[0])) // 2 - box[0]
        draw.text((x, y - box[1] + 1), text, fill=(0, 0, 0), font=font)
    return np.asarray(panel, dtype=np.uint8).copy()


def thumbnail(image: ArrayLike, size: int = 128) -> NDArray[np.uint8]:
    """A copy shrunk (Lanczos) so that its longer side is at most ``size``, aspect kept.

    Parameters
    ----------
    image : (h, w), (h, w, 3) or (h, w, 4) uint8
    size : int, default 128
        The longest side allowed, pixels (never enlarged).

    Returns
    -------
    (h', w'[, c]) uint8
        ``max(h', w') <= size``, same channels.

    References
    ----------
    .. [1] C. E. Duchon, "Lanczos Filtering in One and Two Dimensions", Journal of Applied
       Meteorology 18(8), 1979: the resampling filter.
    .. [2] Seed 001, "Analysing the Decorative Style of 3D Heritage Collections based on
       Shape Saliency", §5.2 and Fig. 7: pictures of the best views.
    """
    from PIL import Image

    array = _as_image_array(image)
    picture = Image.fromarray(array)
    picture.thumbnail((size, size), Image.Resampling.LANCZOS)
    return np.asarray(picture, dtype=np.uint8).copy()


def png_bytes(image: ArrayLike) -> bytes:
    """A grayscale, RGB or RGBA uint8 image as PNG bytes.

    Parameters
    ----------
    image : (h, w), (h, w, 3) or (h, w, 4) uint8

    Returns
    -------
    bytes
        The PNG file.

    Raises
    ------
    ValueError
        If the image is not uint8 or has another shape.

    References
    ----------
    .. [1] Portable Network Graphics (PNG) Specification (Second Edition), W3C
       Recommendation, 2003 (ISO/IEC 15948:2004).
    """
    from PIL import Image

    buffer = io.BytesIO()
    Image.fromarray(_as_image_array(image)).save(buffer, format="PNG")
    return buffer.getvalue()


def _as_image_array(image: ArrayLike) -> NDArray[np.uint8]:
    array = np.asarray(image)
    if array.dtype != np.uint8:
        raise ValueError(f"images are uint8, not {array.dtype}")
    if not (array.ndim == 2 or (array.ndim == 3 and array.shape[2] in (3, 4))):
        raise ValueError(f"an image is (H, W), (H, W, 3) or (H, W, 4), not {array.shape}")
    return np.ascontiguousarray(array)


def read_grayscale(path: str | os.PathLike[str]) -> NDArray[np.uint8]:
    """A stored picture (e.g. a best view) as a grayscale array.

    Parameters
    ----------
    path : str or os.PathLike
        Any image Pillow reads (the stored best views are PNG).

    Returns
    -------
    (h, w) uint8
        Colour converted to luma (Pillow's ``"L"`` mode, ITU-R BT.601 weights).

    References
    ----------
    .. [1] Seed 001, "Analysing the Decorative Style of 3D Heritage Collections based on
       Shape Saliency", §5.2: the grayscale best views compared by SIFT flow.
    """
    from PIL import Image

    with Image.open(path) as image:
        return np.asarray(image.convert("L"))
