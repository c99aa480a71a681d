"""The best 2D view (seed 001 §5.2, Eq. 6-8): viewpoints, tight sphere, depth-buffer
visibility, the best view of a generated moulding, and the pictures made of it."""

from __future__ import annotations

import io

import numpy as np
import pytest
import trimesh
from scipy.optimize import minimize
from scipy.spatial import cKDTree

from synthetic import MouldingSpec, generate_moulding
from workers.geometry import pictures, views
from workers.geometry.render import EGL_HELP, Renderer, default_renderer, pixel_matrix

try:
    RENDERER = default_renderer().info["GL_RENDERER"]  # creates the context
except RuntimeError as exc:  # no EGL driver on this machine
    pytest.skip(f"no headless OpenGL: {exc}", allow_module_level=True)


@pytest.fixture(scope="module")
def moulding():
    return generate_moulding(MouldingSpec(pattern="egg-and-dart", target_vertices=5000))


def _canonical(g) -> np.ndarray:
    rotation = np.array(g.truth["frame"]["rotation"])
    translation = np.array(g.truth["frame"]["translation"])
    return (g.vertices - translation) @ rotation  # canonical -> posed is R p + t


def _band(g) -> np.ndarray:
    """Vertices of the decorated member: its rise up the wall (canonical z)."""
    profile = g.truth["profile"]
    heights = [e["height"] for e in profile["elements"]]
    member = profile["band_member"]
    low = sum(heights[:member])
    high = low + heights[member]
    z = _canonical(g)[:, 2]
    return (z > low) & (z < high)


def _umbrella(vertices: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """A curvature proxy: distance of each vertex from the mean of its neighbours."""
    import scipy.sparse as sp

    i = faces[:, [0, 1, 2, 1, 2, 0]].ravel()
    j = faces[:, [1, 2, 0, 0, 1, 2]].ravel()
    a = sp.coo_matrix((np.ones(len(i)), (i, j)), shape=(len(vertices),) * 2).tocsr()
    a.data[:] = 1.0
    degree = np.asarray(a.sum(axis=1)).ravel()
    return np.linalg.norm(vertices - (a @ vertices) / degree[:, None], axis=1)


def _grid(size: float, z: float, count: int) -> tuple[np.ndarray, np.ndarray]:
    """A square of side ``size`` at height ``z``, normal +z, count x count vertices."""
    t = np.linspace(-size / 2, size / 2, count)
    x, y = np.meshgrid(t, t, indexing="ij")
    vertices = np.column_stack([x.ravel(), y.ravel(), np.full(x.size, z)])
    k = np.arange(count * count).reshape(count, count)
    a, b, c, d = k[:-1, :-1].ravel(), k[1:, :-1].ravel(), k[1:, 1:].ravel(), k[:-1, 1:].ravel()
    faces = np.concatenate([np.column_stack([a, b, c]), np.column_stack([a, c, d])])
    return vertices, faces


# ---- viewpoints and the tight sphere ----------------------------------------------------


def test_viewpoints_are_unit_uniform_and_deterministic():
    p = views.sphere_viewpoints(300)
    assert p.shape == (300, 3)
    np.testing.assert_allclose(np.linalg.norm(p, axis=1), 1.0, atol=1e-12)
    np.testing.assert_array_equal(p, views.sphere_viewpoints(300))
    assert np.linalg.norm(p.mean(axis=0)) < 0.01
    nearest = cKDTree(p).query(p, k=2)[0][:, 1]
    assert nearest.std() / nearest.mean() < 0.05  # nearly constant spacing
    assert nearest.min() > 0.85 * nearest.mean()
    # equal area: each octant holds about an eighth
    octant = (p[:, 0] > 0) * 4 + (p[:, 1] > 0) * 2 + (p[:, 2] > 0)
    assert np.all(np.abs(np.bincount(octant, minlength=8) - 300 / 8) <= 5)


def test_bounding_sphere_is_minimal():
    box = np.array(np.meshgrid([0, 2], [0, 1], [0, 3])).reshape(3, -1).T.astype(float)
    centre, radius = views.bounding_sphere(box)
    np.testing.assert_allclose(centre, [1, 0.5, 1.5], atol=1e-9)
    assert radius == pytest.approx(np.linalg.norm([2, 1, 3]) / 2)
    rng = np.random.default_rng(3)
    cloud = rng.normal(size=(3000, 3)) * [3.0, 1.0, 0.5] + [10, -4, 2]
    centre, radius = views.bounding_sphere(cloud)
    distances = np.linalg.norm(cloud - centre, axis=1)
    assert distances.max() <= radius * (1 + 1e-12)
    # no sphere found by direct minimisation of the largest distance is smaller
    best = minimize(
        lambda c: np.linalg.norm(cloud - c, axis=1).max(), cloud.mean(axis=0), method="Nelder-Mead"
    )
    assert radius <= best.fun + 1e-9
    # at least two points on the surface (a minimal sphere touches its set at 2-4 points)
    assert np.sum(distances > radius * (1 - 1e-9)) >= 2


# ---- visibility ------------------------------------------------------------------------


def test_a_vertex_behind_an_occluder_is_hidden_though_it_faces_the_camera():
    back, back_faces = _grid(2.0, 0.0, 21)
    front, front_faces = _grid(1.0, 1.0, 11)
    vertices = np.vstack([back, front])
    faces = np.vstack([back_faces, front_faces + len(back)])
    seen = views.visible_vertices(vertices, faces, [[0.0, 0.0, 1.0]])[0]
    camera = views.viewpoint_cameras(vertices, [[0.0, 0.0, 1.0]])[0]
    assert np.all((camera.eye - back) @ [0, 0, 1] > 0)  # every back vertex faces the eye
    extent = np.abs(back[:, :2]).max(axis=1)
    # the front square's shadow on the back one, seen from the eye (perspective)
    shadow = 0.5 * camera.eye[2] / (camera.eye[2] - 1.0)
    hidden, clear = extent < shadow - 0.1, extent > shadow + 0.1
    assert hidden.sum() > 50 and clear.sum() > 50
    assert not seen[: len(back)][hidden].any()
    assert seen[: len(back)][clear].all()
    assert seen[len(back) :].all()
    # the same without the facing test: the occlusion alone hides them
    occlusion = views.visible_vertices(vertices, faces, [[0, 0, 1.0]], front_facing=False)[0]
    assert not occlusion[: len(back)][hidden].any()


def test_a_box_inside_a_box_is_never_seen():
    outer = trimesh.creation.box(extents=(2, 2, 2))
    inner = trimesh.creation.box(extents=(1, 1, 1))
    vertices = np.vstack([outer.vertices, inner.vertices])
    faces = np.vstack([outer.faces, inner.faces + len(outer.vertices)])
    seen = views.visible_vertices(vertices, faces, views.sphere_viewpoints(300))
    assert not seen[:, 8:].any()
    # each outer corner is seen from the viewpoints in its octant (about 3/8 of them face it)
    assert np.all(seen[:, :8].mean(axis=0) > 0.1)


def test_large_triangles_occlude_at_any_resolution():
    # llvmpipe silently ends a shader invocation after 65535 loop iterations: triangles
    # covering many pixels are rasterised in tiles. Two triangles covering the whole view,
    # at a resolution where each spans ~10^5 pixels, in a batch with a list that must grow.
    back, back_faces = _grid(2.0, 0.0, 41)
    front = np.array([[-4.0, -4.0, 1.0], [4.0, -4.0, 1.0], [4.0, 4.0, 1.0], [-4.0, 4.0, 1.0]])
    vertices = np.vstack([back, front])
    faces = np.vstack([back_faces, np.array([[0, 1, 2], [0, 2, 3]]) + len(back)])
    directions = views.sphere_viewpoints(300)
    # looking down: every line of sight to the back square crosses the front one well inside
    directions = directions[directions[:, 2] > 0.7]
    renderer = Renderer()
    renderer._large_capacity = 4  # force the list to grow
    try:
        seen = views.visible_vertices(
            vertices, faces, directions, resolution=768, renderer=renderer
        )
        assert renderer._large_capacity > 4 and renderer.large_triangles > 0
    finally:
        renderer.release()
    assert not seen[:, : len(back)].any()
    assert seen[:, len(back) :].all()


def test_visibility_agrees_with_an_embree_ray_cast(moulding):
    pytest.importorskip("embreex")
    torus = trimesh.creation.torus(1.0, 0.3, major_sections=64, minor_sections=32)
    directions = views.sphere_viewpoints(30)
    for vertices, faces in ((moulding.vertices, moulding.faces), (torus.vertices, torus.faces)):
        cameras = views.viewpoint_cameras(vertices, directions)
        eyes = np.array([c.eye for c in cameras])
        reference = views.visible_vertices_raycast(vertices, faces, eyes)
        seen = views.visible_vertices(vertices, faces, cameras)
        agreement = (seen == reference).mean(axis=1)
        assert agreement.mean() >= 0.95
        assert agreement.min() >= 0.9


def test_batches_and_the_pipeline_fallback_agree(moulding):
    v, f = moulding.vertices, moulding.faces
    directions = views.sphere_viewpoints(40)  # more than one 32-view word
    together = views.visible_vertices(v, f, directions)
    for i in (0, 31, 32, 39):
        alone = views.visible_vertices(v, f, directions[i : i + 1])[0]
        np.testing.assert_array_equal(together[i], alone)

    class NoCompute(Renderer):
        has_compute = False  # type: ignore[assignment]

    fallback = NoCompute()  # and a second context in the process
    try:
        drawn = views.visible_vertices(v, f, directions[:8], renderer=fallback)
    finally:
        fallback.release()
    assert (drawn == together[:8]).mean() > 0.99


# ---- the best view ---------------------------------------------------------------------


def test_best_view_of_a_moulding_looks_at_the_ornament(moulding):
    v, f = moulding.vertices, moulding.faces
    out = np.array(moulding.truth["out"])
    band = _band(moulding)
    assert 0.2 < band.mean() < 0.9
    for saliency in (np.where(band, 1.0, 0.01), _umbrella(v, f)):
        best = views.best_view(v, f, saliency)
        assert best.direction @ out > 0.5
        assert best.camera.direction @ out > 0.5
        for values in (best.observed_saliency, best.visibility):
            assert values.shape == (300,)
            assert values.min() >= 0 and values.max() == 1.0
        assert best.index == int(np.argmax(best.observed_saliency + best.visibility))
        assert best.raw_visible.dtype == np.int64
        assert best.visible.shape == (len(v),) and best.visible.dtype == bool
        assert best.visible.sum() == best.raw_visible[best.index]
        assert best.raw_saliency[best.index] == pytest.approx(saliency[best.visible].sum())
        np.testing.assert_allclose(
            np.linalg.norm(best.camera.eye - best.centre), 2.0 * best.radius, rtol=1e-12
        )
    again = views.best_view(v, f, saliency)
    assert again.index == best.index
    np.testing.assert_array_equal(again.raw_visible, best.raw_visible)


def test_best_view_checks_its_saliency(moulding):
    v, f = moulding.vertices, moulding.faces
    with pytest.raises(ValueError):
        views.best_view(v, f, -np.ones(len(v)), viewpoints=4)
    with pytest.raises(ValueError):
        views.best_view(v, f, np.ones(len(v) - 1), viewpoints=4)


# ---- pictures --------------------------------------------------------------------------


@pytest.fixture(scope="module")
def front_camera(moulding):
    return views.viewpoint_cameras(moulding.vertices, [[0.15, 1.0, 0.3]])[0]


def test_render_is_framed_and_deterministic(moulding, front_camera):
    v, f = moulding.vertices, moulding.faces
    image = views.render_best_view(v, f, front_camera)
    assert image.shape == (256, 256) and image.dtype == np.uint8
    np.testing.assert_array_equal(image, views.render_best_view(v, f, front_camera))
    mask = image > 0  # black background; the ambient term keeps the object above 0
    assert not (mask[0].any() or mask[-1].any() or mask[:, 0].any() or mask[:, -1].any())
    rows, cols = np.flatnonzero(mask.any(axis=1)), np.flatnonzero(mask.any(axis=0))
    spans = (rows[-1] - rows[0] + 1) / 256, (cols[-1] - cols[0] + 1) / 256
    assert max(spans) > 0.7
    assert image.max() > 150  # lit
    small = views.render_best_view(v, f, front_camera, size=96)
    assert small.shape == (96, 96)


def test_saliency_picture_is_warm_where_salient_and_has_a_colour_bar(moulding, front_camera):
    v, f = moulding.vertices, moulding.faces
    salient = v[:, 0] > np.median(v[:, 0])  # one end of the moulding
    saliency = np.where(salient, 10.0, 0.1)
    picture = pictures.saliency_picture(v, f, front_camera, saliency)
    bar = max(40, 256 // 5)
    assert picture.shape == (256, 256 + bar, 3) and picture.dtype == np.uint8
    # where each half lands in the image
    framed = front_camera.framed(v)
    q = v @ pixel_matrix(framed.view_matrix(), framed.image_window(), 256, 256)[:3, :3].T
    q += pixel_matrix(framed.view_matrix(), framed.image_window(), 256, 256)[:3, 3]
    columns = q[:, 0] / q[:, 2]
    rgb = picture[:, :256].astype(int)
    obj = np.any(rgb < 250, axis=2)
    warmth = rgb[:, :, 0] - rgb[:, :, 2]
    for group, sign in ((salient, 1), (~salient, -1)):
        lo, hi = np.percentile(columns[group], [30, 70]).astype(int)
        region = obj.copy()
        region[:, : max(lo, 0)] = False
        region[:, hi + 1 :] = False
        assert sign * np.median(warmth[region]) > 40
    panel = picture[:, 256:].astype(int)
    strip = panel[:, bar // 2]
    coloured = np.flatnonzero(np.ptp(strip, axis=1) > 60)  # saturated: the strip, not text
    top, bottom = strip[coloured[2]], strip[coloured[-3]]
    assert top[0] - top[2] > 80  # high: warm
    assert bottom[2] - bottom[0] > 80  # low: cool
    # the labels: dark text above and below the strip
    assert panel[: coloured[0] - 1].min() < 100
    assert panel[coloured[-1] + 2 :].min() < 100


def test_saliency_colours_are_log_scaled_and_robust():
    s = np.concatenate([np.arange(1.0, 101.0), [1e12, 0.0]])
    levels = pictures.saliency_levels(s)
    assert levels.min() == 0.0 and levels.max() == 1.0
    assert np.all(np.diff(levels[:100]) >= 0)
    assert levels[99] - levels[0] > 0.9  # one outlier does not squash the rest
    assert levels[49] > 0.65  # log scale: 50 is well above the middle of 1..100 (linear: 0.49)
    # more than DISPLAY_DECADES below the 99th percentile (~100) take the lowest colour
    floor = 100 * 10.0**-pictures.DISPLAY_DECADES
    assert (levels[: int(floor) - 1] == 0).all() and levels[int(floor) + 1] > 0
    colours = pictures.saliency_colours(s)
    assert colours.shape == (len(s), 4) and colours.dtype == np.uint8
    assert np.all(colours[:, 3] == 255)
    high, low = colours[99].astype(int), colours[0].astype(int)
    assert high[0] > high[2] and low[2] > low[0]
    assert not pictures.saliency_levels(np.full(10, 3.0)).any()
    with pytest.raises(ValueError):
        pictures.saliency_levels([1.0, np.nan])


def test_png_bytes_round_trip_and_thumbnail(moulding, front_camera):
    from PIL import Image

    gray = views.render_best_view(moulding.vertices, moulding.faces, front_camera)
    rgb = pictures.saliency_picture(
        moulding.vertices, moulding.faces, front_camera, np.ones(len(moulding.vertices))
    )
    for image in (gray, rgb):
        data = pictures.png_bytes(image)
        assert data[:8] == b"\x89PNG\r\n\x1a\n"
        np.testing.assert_array_equal(np.asarray(Image.open(io.BytesIO(data))), image)
    small = pictures.thumbnail(rgb)
    assert max(small.shape[:2]) == 128 and small.shape[2] == 3
    assert small.shape[1] / small.shape[0] == pytest.approx(rgb.shape[1] / rgb.shape[0], rel=0.02)
    with pytest.raises(ValueError):
        pictures.png_bytes(gray.astype(np.float32))


def test_a_missing_egl_driver_is_a_clear_error():
    with pytest.raises(RuntimeError, match="libegl1") as info:
        assert Renderer(backend="no-such-backend").info
    assert "libgl1-mesa-dri" in str(info.value)
    assert "libgl1-mesa-dri" in EGL_HELP
