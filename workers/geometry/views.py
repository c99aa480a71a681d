"""The best 2D view of a mesh (seed 001 §5.2, Eq. 6-8) and the cameras and visibility it
rests on.

300 candidate viewpoints are spread uniformly over a sphere around the object (a golden-angle
spiral) whose radius is twice that of the tight bounding sphere; each camera looks at the
sphere's centre. For each viewpoint ``v`` the observed saliency ``X(v)`` is the sum of the
saliency of the vertices visible from ``v`` (Eq. 6) and the visibility ``Y(v)`` their number
(Eq. 7); both are min-max normalised to [0, 1] and the best view maximises ``X + Y`` (Eq. 8).

Visibility is a real occlusion test on a depth buffer (see
:meth:`workers.geometry.render.Renderer.visibility`): a vertex is seen when it is the nearest
surface along its pixel (within a tolerance of a couple of pixel footprints) *and* its
surface faces the camera. The facing test matters for scans, which are open surfaces: seen
from behind, a scanned face shows its inside (the material or the wall it was cut from), and
without it the back of a moulding would score like its front. :func:`visible_vertices_raycast`
is the one-ray-per-vertex reference the depth buffer is checked against.

The camera model is a pinhole (perspective) camera. From twice the tight radius the bounding
sphere subtends a field of view of ``2 asin(1/2) = 60°``; that fov frames the whole sphere,
so every candidate camera sees all of the object. For the depth buffer and for pictures, the
image window is then tightened to the object's projected bounding box (off-axis), so pixels
are not wasted on empty sphere.
"""

from __future__ import annotations

from collections.abc import Iterator, Sequence
from typing import NamedTuple

import numpy as np
from numpy.typing import ArrayLike, NDArray

from workers.geometry.render import (
    Renderer,
    Window,
    default_renderer,
    look_at,
    perspective,
    pixel_matrix,
    vertex_normals,
    visibility_tolerance,
)

__all__ = [
    "BestView",
    "Camera",
    "best_view",
    "bounding_sphere",
    "depth_resolution",
    "iter_visible_vertices",
    "render_best_view",
    "sphere_viewpoints",
    "viewpoint_cameras",
    "visible_vertices",
    "visible_vertices_raycast",
]

_GOLDEN_ANGLE = np.pi * (3.0 - np.sqrt(5.0))


class Camera(NamedTuple):
    """A pinhole camera: everything needed to re-render a view exactly.

    ``fov_degrees`` is the full (square) field of view used when ``window`` is ``None``;
    ``window`` ``(left, right, bottom, top)`` is an explicit, possibly off-axis, image window
    on the plane at unit distance in front of the eye (tangent units). ``near``/``far`` bound
    the depth range drawn.
    """

    eye: NDArray[np.float64]
    target: NDArray[np.float64]
    up: NDArray[np.float64]
    fov_degrees: float
    near: float
    far: float
    window: Window | None = None

    @property
    def direction(self) -> NDArray[np.float64]:
        """Unit vector from the target to the eye (where the camera sits, seen from the
        object)."""
        d = np.asarray(self.eye, dtype=np.float64) - np.asarray(self.target, dtype=np.float64)
        out: NDArray[np.float64] = d / np.linalg.norm(d)
        return out

    def view_matrix(self) -> NDArray[np.float64]:
        return look_at(self.eye, self.target, self.up)

    def image_window(self) -> Window:
        if self.window is not None:
            return self.window
        t = float(np.tan(np.radians(self.fov_degrees) / 2))
        return (-t, t, -t, t)

    def projection_matrix(self) -> NDArray[np.float64]:
        return perspective(self.image_window(), self.near, self.far)

    def framed(self, vertices: ArrayLike, margin: float = 0.05) -> Camera:
        """The same eye, target and up with a square window fitted to the object: the
        projected bounding box is centred and spans ``1 - 2 margin`` of the image's larger
        dimension; near/far are fitted to the object's depth range."""
        if not 0 <= margin < 0.5:
            raise ValueError(f"margin must be in [0, 0.5), not {margin}")
        points = _hull_points(np.asarray(vertices, dtype=np.float64))
        tx, ty, z = _tangent(self.view_matrix(), points)
        half = max(tx.max() - tx.min(), ty.max() - ty.min(), 1e-12) / 2 / (1 - 2 * margin)
        cx, cy = (tx.max() + tx.min()) / 2, (ty.max() + ty.min()) / 2
        window = (float(cx - half), float(cx + half), float(cy - half), float(cy + half))
        near, far = float(z.min()) * 0.99, float(z.max()) * 1.01 + 1e-12
        return self._replace(window=window, near=near, far=far)


class BestView(NamedTuple):
    """The result of :func:`best_view`.

    ``observed_saliency`` and ``visibility`` are X and Y of Eq. 6-7 min-max normalised to
    [0, 1] (all zero when constant over the views), ``raw_saliency`` and ``raw_visible`` the
    sums and counts before normalisation, ``score`` = X + Y, ``index`` its argmax (the first
    on a tie), ``direction`` the unit viewpoint, ``visible`` the vertices seen from it, and
    ``centre``/``radius`` the tight bounding sphere.
    """

    camera: Camera
    index: int  # type: ignore[assignment]  # a field, shadowing tuple.index
    direction: NDArray[np.float64]
    observed_saliency: NDArray[np.float64]
    visibility: NDArray[np.float64]
    raw_saliency: NDArray[np.float64]
    raw_visible: NDArray[np.int64]
    visible: NDArray[np.bool_]
    score: NDArray[np.float64]
    centre: NDArray[np.float64]
    radius: float


def sphere_viewpoints(count: int = 300) -> NDArray[np.float64]:
    """``count`` unit vectors spread uniformly over the sphere: the golden-angle (Fibonacci)
    spiral, equal-area bands in z with successive points turned by the golden angle.
    Deterministic."""
    if count < 1:
        raise ValueError("need at least one viewpoint")
    i = np.arange(count, dtype=np.float64)
    z = 1.0 - (2.0 * i + 1.0) / count
    r = np.sqrt(np.clip(1.0 - z * z, 0.0, None))
    phi = i * _GOLDEN_ANGLE
    return np.column_stack([r * np.cos(phi), r * np.sin(phi), z])


# ---- tight bounding sphere ----------------------------------------------------------------


def bounding_sphere(points: ArrayLike) -> tuple[NDArray[np.float64], float]:
    """The minimal enclosing sphere ``(centre, radius)`` of a point set.

    Welzl's algorithm in its incremental form (exact; expected linear time over a shuffled
    order, fixed seed so the result is deterministic), run on the convex hull's vertices only
    (the minimal sphere of a set is that of its hull). Ritter's one-pass approximation
    happens to be exact on elongated shapes such as mouldings but can be 10 % too large on
    compact irregular ones (a Gaussian cloud), which would move every viewpoint out by as
    much; the exact sphere costs ~10 ms for 50k vertices.
    """
    p = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    if len(p) == 0:
        raise ValueError("no points")
    hull = _hull_points(p)
    order = np.random.default_rng(0).permutation(len(hull))
    pts = hull[order]
    scale = float(np.abs(pts - pts.mean(axis=0)).max()) or 1.0
    centre, r2 = _welzl(pts, [], (1e-10 * scale) ** 2)
    # Guard against round-off: the sphere must contain every input point.
    r = float(np.sqrt(max(r2, np.max(np.sum((p - centre) ** 2, axis=1)))))
    return centre, r


def _hull_points(points: NDArray[np.float64]) -> NDArray[np.float64]:
    if len(points) < 5:
        return points
    try:
        from scipy.spatial import ConvexHull

        return points[ConvexHull(points).vertices]
    except Exception:  # flat or degenerate (QhullError): every point is a candidate
        return np.unique(points, axis=0)


def _welzl(
    pts: NDArray[np.float64], boundary: list[NDArray[np.float64]], eps2: float
) -> tuple[NDArray[np.float64], float]:
    """The smallest sphere enclosing ``pts`` with ``boundary`` on its surface."""
    if boundary:
        centre, r2 = _sphere_through(boundary)
        start = 0
    else:
        centre, r2 = pts[0].copy(), 0.0
        start = 1
    while start < len(pts):
        d2 = np.sum((pts[start:] - centre) ** 2, axis=1)
        outside = np.flatnonzero(d2 > r2 * (1 + 1e-12) + eps2)
        if len(outside) == 0:
            break
        j = start + int(outside[0])
        if len(boundary) == 3:
            centre, r2 = _sphere_through([*boundary, pts[j]])
        else:
            centre, r2 = _welzl(pts[:j], [*boundary, pts[j]], eps2)
        start = j + 1
    return centre, r2


def _sphere_through(points: list[NDArray[np.float64]]) -> tuple[NDArray[np.float64], float]:
    """The smallest sphere with 1-4 given points on its surface (for 4, the circumsphere;
    degenerate configurations fall back to the smallest sphere through a subset that holds
    them all)."""
    a = points[0]
    if len(points) == 1:
        return a.copy(), 0.0
    if len(points) == 2:
        centre = (a + points[1]) / 2
        return centre, float(np.sum((a - centre) ** 2))
    rows = np.array([p - a for p in points[1:]])
    if len(points) == 3:
        gram = rows @ rows.T
        rhs = np.diag(gram) / 2
        if abs(np.linalg.det(gram)) > 1e-12 * np.trace(gram) ** 2:
            coefficients = np.linalg.solve(gram, rhs)
            centre = a + coefficients @ rows
            return centre, float(np.sum((a - centre) ** 2))
    elif abs(np.linalg.det(rows)) > 1e-12 * np.prod(np.linalg.norm(rows, axis=1)):
        centre = a + np.linalg.solve(rows, np.sum(rows**2, axis=1) / 2)
        return centre, float(np.sum((a - centre) ** 2))
    # Degenerate: the smallest sphere through a subset that contains all the points.
    best: tuple[NDArray[np.float64], float] | None = None
    pts = np.array(points)
    for size in range(2, len(points)):
        for subset in _combinations(len(points), size):
            centre, r2 = _sphere_through([pts[k] for k in subset])
            if np.all(np.sum((pts - centre) ** 2, axis=1) <= r2 * (1 + 1e-9) + 1e-300) and (
                best is None or r2 < best[1]
            ):
                best = (centre, r2)
        if best is not None:
            return best
    return best if best is not None else (pts.mean(axis=0), float(np.max(np.sum(rows**2, 1))))


def _combinations(n: int, k: int) -> Iterator[tuple[int, ...]]:
    from itertools import combinations

    return combinations(range(n), k)


# ---- cameras ------------------------------------------------------------------------------


def _up_for(direction: NDArray[np.float64], up: NDArray[np.float64]) -> NDArray[np.float64]:
    """``up`` unless it is (nearly) parallel to the viewing direction; then the world axis
    least aligned with it."""
    if np.linalg.norm(np.cross(direction, up)) > 1e-3 * np.linalg.norm(up):
        return up
    axis = np.zeros(3)
    axis[int(np.argmin(np.abs(direction)))] = 1.0
    return axis


def viewpoint_cameras(
    vertices: ArrayLike,
    directions: ArrayLike,
    *,
    radius_factor: float = 2.0,
    up: ArrayLike = (0.0, 0.0, 1.0),
    sphere: tuple[NDArray[np.float64], float] | None = None,
) -> list[Camera]:
    """One camera per unit direction, on the sphere of ``radius_factor`` x the tight
    bounding radius around its centre, looking at the centre; the fov ``2 asin(1 /
    radius_factor)`` frames the bounding sphere. ``up`` is the world's up (z in the
    generator's canonical frame)."""
    if not radius_factor > 1:
        raise ValueError("the viewpoints must lie outside the bounding sphere: radius_factor > 1")
    centre, radius = bounding_sphere(vertices) if sphere is None else sphere
    radius = max(radius, 1e-12)
    d = np.asarray(directions, dtype=np.float64).reshape(-1, 3)
    d = d / np.linalg.norm(d, axis=1, keepdims=True)
    up_ = np.asarray(up, dtype=np.float64)
    distance = radius_factor * radius
    fov = float(np.degrees(2 * np.arcsin(1 / radius_factor)))
    return [
        Camera(
            eye=centre + distance * di,
            target=centre.copy(),
            up=_up_for(di, up_),
            fov_degrees=fov,
            near=(distance - radius) * 0.99,
            far=(distance + radius) * 1.01,
        )
        for di in d
    ]


def _tangent(
    view: NDArray[np.float64], points: NDArray[np.float64]
) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
    q = points @ view[:3, :3].T + view[:3, 3]
    z = -q[:, 2]
    if not np.all(z > 0):
        raise ValueError(
            "the object must lie entirely in front of the camera (eye outside the object, "
            "looking at it)"
        )
    return q[:, 0] / z, q[:, 1] / z, z


def _view_matrices(cameras: Sequence[Camera]) -> NDArray[np.float64]:
    """:func:`workers.geometry.render.look_at` of many cameras at once: (k, 4, 4)."""
    eye = np.array([c.eye for c in cameras], dtype=np.float64).reshape(-1, 3)
    target = np.array([c.target for c in cameras], dtype=np.float64).reshape(-1, 3)
    up = np.array([c.up for c in cameras], dtype=np.float64).reshape(-1, 3)
    forward = target - eye
    forward /= np.linalg.norm(forward, axis=1, keepdims=True)
    side = np.cross(forward, up)
    side /= np.linalg.norm(side, axis=1, keepdims=True)
    true_up = np.cross(side, forward)
    views = np.zeros((len(eye), 4, 4))
    views[:, 0, :3], views[:, 1, :3], views[:, 2, :3] = side, true_up, -forward
    views[:, :3, 3] = -np.einsum("kij,kj->ki", views[:, :3, :3], eye)
    views[:, 3, 3] = 1.0
    return views


def _as_window(row: NDArray[np.float64]) -> Window:
    return (float(row[0]), float(row[1]), float(row[2]), float(row[3]))


def _visibility_windows(
    cameras: Sequence[Camera], views: NDArray[np.float64], hull: NDArray[np.float64]
) -> NDArray[np.float64]:
    """Per camera, the object's projected bounding box (squared up, 1 % margin) cut to the
    camera's own window: (k, 4) ``(left, right, bottom, top)``, empty (right <= left) when
    they do not overlap."""
    q = np.einsum("kij,hj->khi", views[:, :3, :3], hull) + views[:, None, :3, 3]
    z = -q[:, :, 2]
    if not np.all(z > 0):
        raise ValueError(
            "the object must lie entirely in front of the camera (eye outside the object, "
            "looking at it)"
        )
    tx, ty = q[:, :, 0] / z, q[:, :, 1] / z
    low_x, high_x, low_y, high_y = tx.min(1), tx.max(1), ty.min(1), ty.max(1)
    half = np.maximum(np.maximum(high_x - low_x, high_y - low_y), 1e-12) / 2 * 1.02
    cx, cy = (high_x + low_x) / 2, (high_y + low_y) / 2
    own = np.array([c.image_window() for c in cameras], dtype=np.float64).reshape(-1, 4)
    return np.column_stack(
        [
            np.maximum(cx - half, own[:, 0]),
            np.minimum(cx + half, own[:, 1]),
            np.maximum(cy - half, own[:, 2]),
            np.minimum(cy + half, own[:, 3]),
        ]
    )


# ---- visibility ---------------------------------------------------------------------------


def depth_resolution(vertex_count: int) -> int:
    """The default depth-buffer size for a mesh: ``1.5 sqrt(n)`` rounded up to a multiple
    of 64, within [256, 768]. An object fills roughly half its tight image and about half its
    vertices face a camera, so this gives some two pixels per visible vertex: each vertex's
    own surface is resolved around it (256 for 5k vertices, 384 for 50k, 768 from 260k)."""
    size = int(np.ceil(1.5 * np.sqrt(max(vertex_count, 1)) / 64.0)) * 64
    return int(min(max(size, 256), 768))


def iter_visible_vertices(
    vertices: ArrayLike,
    faces: ArrayLike,
    cameras_or_directions: Sequence[Camera] | ArrayLike,
    *,
    radius_factor: float = 2.0,
    resolution: int | None = None,
    tolerance_px: float = 1.0,
    front_facing: bool = True,
    normals: ArrayLike | None = None,
    up: ArrayLike = (0.0, 0.0, 1.0),
    chunk: int | None = None,
    renderer: Renderer | None = None,
) -> Iterator[tuple[int, NDArray[np.bool_]]]:
    """:func:`visible_vertices` in blocks of views: yields ``(first_view, (k, n) bool)``, so
    that many views of a large mesh need not be held at once."""
    v = np.asarray(vertices, dtype=np.float64)
    f = np.asarray(faces, dtype=np.int64)
    cameras = _as_cameras(v, cameras_or_directions, radius_factor, up)
    hull = _hull_points(v)
    resolution = depth_resolution(len(v)) if resolution is None else int(resolution)
    renderer = renderer or default_renderer()
    if chunk is None:
        chunk = max(32, ((64 << 20) // (resolution * resolution * 4)) // 32 * 32)
    n = vertex_normals(v, f) if normals is None else np.asarray(normals, dtype=np.float64)
    mesh = renderer.upload(v, f, normals=n)
    try:
        for start in range(0, len(cameras), chunk):
            block_cameras = cameras[start : start + chunk]
            block = np.zeros((len(block_cameras), len(v)), dtype=bool)
            views = _view_matrices(block_cameras)
            windows = _visibility_windows(block_cameras, views, hull)
            rows = np.flatnonzero((windows[:, 1] > windows[:, 0]) & (windows[:, 3] > windows[:, 2]))
            if len(rows):
                pixels, tolerances = [], []
                for i in rows:
                    window = _as_window(windows[i])
                    pixels.append(pixel_matrix(views[i], window, resolution, resolution))
                    tolerances.append(
                        visibility_tolerance(window, resolution, resolution, tolerance_px)
                    )
                eyes = np.array([block_cameras[i].eye for i in rows], dtype=np.float64)
                block[rows] = renderer.visibility(
                    mesh,
                    views[rows],
                    np.array(pixels),
                    eyes,
                    np.array(tolerances),
                    resolution,
                    resolution,
                    front_facing=front_facing,
                )
            yield start, block
    finally:
        mesh.release()


def visible_vertices(
    vertices: ArrayLike,
    faces: ArrayLike,
    cameras_or_directions: Sequence[Camera] | ArrayLike,
    *,
    radius_factor: float = 2.0,
    resolution: int | None = None,
    tolerance_px: float = 1.0,
    front_facing: bool = True,
    normals: ArrayLike | None = None,
    up: ArrayLike = (0.0, 0.0, 1.0),
    renderer: Renderer | None = None,
) -> NDArray[np.bool_]:
    """Which vertices each camera sees: (count, n) bool, by a depth buffer.

    ``cameras_or_directions`` is a sequence of :class:`Camera` or (count, 3) directions
    (cameras then sit as in :func:`viewpoint_cameras`). Each view's depth buffer is
    ``resolution`` pixels square (default :func:`depth_resolution`) over the object's
    projected bounding box. A vertex is visible when it lies within the camera's image, its
    depth is at most the farthest of the four depth samples around its pixel plus
    ``tolerance_px`` pixel footprints (see
    :func:`workers.geometry.render.visibility_tolerance`), and, with ``front_facing``, its
    normal (``normals``, default area-weighted) points towards the eye. The whole object
    must be in front of every camera.
    """
    blocks = [
        block
        for _, block in iter_visible_vertices(
            vertices,
            faces,
            cameras_or_directions,
            radius_factor=radius_factor,
            resolution=resolution,
            tolerance_px=tolerance_px,
            front_facing=front_facing,
            normals=normals,
            up=up,
            renderer=renderer,
        )
    ]
    n = np.asarray(vertices).reshape(-1, 3).shape[0]
    return np.concatenate(blocks) if blocks else np.zeros((0, n), dtype=bool)


def _as_cameras(
    vertices: NDArray[np.float64],
    cameras_or_directions: Sequence[Camera] | ArrayLike,
    radius_factor: float,
    up: ArrayLike,
) -> list[Camera]:
    if isinstance(cameras_or_directions, Camera):
        return [cameras_or_directions]
    if (
        isinstance(cameras_or_directions, Sequence)
        and len(cameras_or_directions) > 0
        and isinstance(cameras_or_directions[0], Camera)
    ):
        cameras = [camera for camera in cameras_or_directions if isinstance(camera, Camera)]
        if len(cameras) != len(cameras_or_directions):
            raise TypeError("a list of cameras must hold only Camera objects")
        return cameras
    directions = np.asarray(cameras_or_directions, dtype=np.float64).reshape(-1, 3)
    return viewpoint_cameras(vertices, directions, radius_factor=radius_factor, up=up)


def visible_vertices_raycast(
    vertices: ArrayLike,
    faces: ArrayLike,
    eyes: ArrayLike,
    *,
    tolerance: float | None = None,
    front_facing: bool = True,
    normals: ArrayLike | None = None,
    max_rays: int = 1 << 21,
) -> NDArray[np.bool_]:
    """The reference visibility: one ray per vertex per eye (trimesh's embree intersector;
    embreex must be installed). A vertex is visible when the first surface the ray from
    the eye towards it meets is at the vertex (no nearer than its distance minus
    ``tolerance``, default 1e-4 x the bounding radius) or is one of its own faces, and, with
    ``front_facing``, its normal faces the eye. (count, n) bool."""
    import trimesh
    from trimesh.ray.ray_pyembree import RayMeshIntersector

    v = np.asarray(vertices, dtype=np.float64)
    f = np.asarray(faces, dtype=np.int64)
    e = np.asarray(eyes, dtype=np.float64).reshape(-1, 3)
    mesh = trimesh.Trimesh(v, f, process=False, validate=False)
    intersector = RayMeshIntersector(mesh)
    if tolerance is None:
        tolerance = 1e-4 * bounding_sphere(v)[1]
    n = vertex_normals(v, f) if normals is None else np.asarray(normals, dtype=np.float64)
    plane_normals = np.cross(v[f[:, 1]] - v[f[:, 0]], v[f[:, 2]] - v[f[:, 0]])
    plane_points = v[f[:, 0]]
    out = np.zeros((len(e), len(v)), dtype=bool)
    per = max(1, max_rays // max(len(v), 1))
    for start in range(0, len(e), per):
        eye = e[start : start + per]
        origins = np.repeat(eye, len(v), axis=0)
        targets = np.tile(v, (len(eye), 1))
        rays = targets - origins
        distance = np.linalg.norm(rays, axis=1)
        directions = rays / distance[:, None]
        hit = intersector.intersects_first(origins, directions)
        ok = hit < 0  # nothing at all in the way
        got = ~ok
        tri = hit[got]
        # Distance along the ray to the plane of the triangle it hit first.
        denominator = np.einsum("ij,ij->i", plane_normals[tri], directions[got])
        numerator = np.einsum("ij,ij->i", plane_normals[tri], plane_points[tri] - origins[got])
        with np.errstate(divide="ignore", invalid="ignore"):
            t = numerator / denominator
        vertex = np.tile(np.arange(len(v)), len(eye))[got]
        own = np.any(f[tri] == vertex[:, None], axis=1)
        ok[got] = own | ~(t < distance[got] - tolerance)
        ok = ok.reshape(len(eye), len(v))
        if front_facing:
            ok &= (eye @ n.T - np.sum(n * v, axis=1)[None, :]) >= 0
        out[start : start + len(eye)] = ok
    return out


# ---- the best view ------------------------------------------------------------------------


def _minmax(values: NDArray[np.float64]) -> NDArray[np.float64]:
    low, high = float(values.min()), float(values.max())
    if not high > low:
        return np.zeros_like(values, dtype=np.float64)
    out: NDArray[np.float64] = (values - low) / (high - low)
    return out


def best_view(
    vertices: ArrayLike,
    faces: ArrayLike,
    saliency: ArrayLike,
    *,
    viewpoints: int = 300,
    radius_factor: float = 2.0,
    resolution: int | None = None,
    tolerance_px: float = 1.0,
    front_facing: bool = True,
    up: ArrayLike = (0.0, 0.0, 1.0),
    normals: ArrayLike | None = None,
    renderer: Renderer | None = None,
) -> BestView:
    """The viewpoint maximising normalised observed saliency plus normalised visibility.

    ``saliency`` is any non-negative per-vertex array (n,). The candidates are
    :func:`sphere_viewpoints` ``(viewpoints)`` at ``radius_factor`` x the tight bounding
    radius (:func:`bounding_sphere`) from its centre; visibility as in
    :func:`visible_vertices`. X(v) = Σ saliency over the visible vertices, Y(v) = their
    count, each min-max normalised; v* = argmax X + Y.
    """
    v = np.asarray(vertices, dtype=np.float64)
    f = np.asarray(faces, dtype=np.int64)
    s = np.asarray(saliency, dtype=np.float64).reshape(-1)
    if v.ndim != 2 or v.shape[1] != 3 or len(v) == 0:
        raise ValueError("vertices must be a non-empty (n, 3) array")
    if len(s) != len(v):
        raise ValueError(f"saliency has {len(s)} values for {len(v)} vertices")
    if not np.all(np.isfinite(s)) or np.any(s < 0):
        raise ValueError("saliency must be finite and non-negative")
    sphere = bounding_sphere(v)
    directions = sphere_viewpoints(viewpoints)
    cameras = viewpoint_cameras(v, directions, radius_factor=radius_factor, up=up, sphere=sphere)
    raw_saliency = np.zeros(len(cameras))
    raw_visible = np.zeros(len(cameras), dtype=np.int64)
    blocks = iter_visible_vertices(
        v,
        f,
        cameras,
        resolution=resolution,
        tolerance_px=tolerance_px,
        front_facing=front_facing,
        normals=normals,
        renderer=renderer,
    )
    for start, block in blocks:
        stop = start + len(block)
        raw_visible[start:stop] = block.sum(axis=1)
        raw_saliency[start:stop] = block @ s
    x = _minmax(raw_saliency)
    y = _minmax(raw_visible.astype(np.float64))
    score = x + y
    index = int(np.argmax(score))
    # The winner's mask, recomputed rather than kept for every view: the depth buffer is an
    # order-independent atomic minimum, so the result is bit-identical.
    visible = visible_vertices(
        v,
        f,
        [cameras[index]],
        resolution=resolution,
        tolerance_px=tolerance_px,
        front_facing=front_facing,
        normals=normals,
        renderer=renderer,
    )[0]
    return BestView(
        camera=cameras[index],
        index=index,
        direction=directions[index],
        observed_saliency=x,
        visibility=y,
        raw_saliency=raw_saliency,
        raw_visible=raw_visible,
        visible=visible,
        score=score,
        centre=sphere[0],
        radius=float(sphere[1]),
    )


def render_best_view(
    vertices: ArrayLike,
    faces: ArrayLike,
    camera: Camera,
    *,
    size: int = 256,
    margin: float = 0.05,
    renderer: Renderer | None = None,
) -> NDArray[np.uint8]:
    """The view from ``camera`` as a (size, size) uint8 grayscale image, framed on the
    object (:meth:`Camera.framed`: its bounding box centred, spanning ``1 - 2 margin`` of the
    larger dimension), Lambert-shaded on black (see
    :meth:`workers.geometry.render.Renderer.shaded`)."""
    renderer = renderer or default_renderer()
    framed = camera.framed(vertices, margin)
    with renderer.upload(vertices, faces) as mesh:
        return renderer.shaded(mesh, framed.view_matrix(), framed.projection_matrix(), size)
