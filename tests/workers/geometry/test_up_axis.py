"""Which way is up (workers.geometry.up_axis), and best views drawn upright on real scans."""

from __future__ import annotations

import numpy as np
import pytest
import trimesh

from synthetic import MouldingSpec, generate_moulding
from tests.support.real_data import DEMOSTHENES, LAURANA, LION
from workers.geometry.mesh_io import load_mesh
from workers.geometry.render.camera import pixel_matrix
from workers.geometry.saliency import mesh_saliency
from workers.geometry.simplify import simplify
from workers.geometry.up_axis import (
    UP_AXES,
    axis_vector,
    estimate_up_axis,
    resolve_up_axis,
)
from workers.geometry.views import best_view, render_best_view

REAL = {"laurana": LAURANA, "lion": LION, "demosthenes": DEMOSTHENES}


def _real(name: str):  # type: ignore[no-untyped-def]
    path = REAL[name]
    return load_mesh(path, path.suffix.lstrip("."))


def test_axis_names_are_unit_vectors() -> None:
    for name in UP_AXES:
        vector = axis_vector(name)
        assert np.linalg.norm(vector) == 1 and vector["xyz".index(name[1])] in (1, -1)
    with pytest.raises(ValueError, match="up_axis must be one of"):
        axis_vector("up")


@pytest.mark.parametrize("name", sorted(REAL))
def test_real_busts_and_statues_are_y_up(name: str) -> None:
    mesh = _real(name)
    up = estimate_up_axis(mesh.vertices, mesh.faces)
    assert (up.axis, up.source) == ("+y", "estimate"), up
    assert "open base" in up.reason


def test_a_statue_standing_on_a_closed_plinth_is_found_by_its_base() -> None:
    plinth = trimesh.creation.box((4, 4, 1))
    figure = trimesh.creation.cylinder(0.8, 6)
    figure.apply_translation((0, 0, 3.5))
    statue = trimesh.util.concatenate([plinth, figure])
    # lie it down the way a Y-up exporter would: z -> -x
    statue.apply_transform(trimesh.transformations.rotation_matrix(-np.pi / 2, (0, 1, 0)))
    up = estimate_up_axis(statue.vertices, statue.faces)
    assert up.axis == "-x" and "flat base" in up.reason


@pytest.mark.parametrize("kind", ["moulding", "mould", "buck"])
def test_runs_stay_horizontal(kind: str) -> None:
    generated = generate_moulding(MouldingSpec(kind=kind, target_vertices=4_000))  # type: ignore[arg-type]
    up = estimate_up_axis(generated.vertices, generated.faces)
    assert up.axis == "+z" and "run along x" in up.reason


def test_the_curator_then_the_file_then_the_estimate() -> None:
    mesh = _real("demosthenes")
    v, f = mesh.vertices, mesh.faces
    assert resolve_up_axis("-x", "obj", v, f)[:2] == ("-x", "curator")
    assert resolve_up_axis(None, "glb", v, f)[:2] == ("+y", "file")
    assert resolve_up_axis("auto", "gltf", v, f)[:2] == ("+y", "file")
    assert resolve_up_axis(None, "obj", v, f)[:2] == ("+y", "estimate")
    with pytest.raises(ValueError):
        resolve_up_axis("sideways", "obj", v, f)


def _head_and_base_rows(name: str, up: np.ndarray) -> tuple[float, float, np.ndarray]:
    """Image rows (0 = top) of the highest and lowest tenth of the scan along its true up
    (+y for all three), seen from the best view chosen with ``up``; and the rendered image."""
    mesh = _real(name)
    v, f = mesh.vertices, mesh.faces
    small_v, small_f = simplify(v, f, target_faces=20_000)
    saliency = mesh_saliency(small_v, small_f)
    best = best_view(small_v, small_f, saliency, viewpoints=60, up=up)
    image = render_best_view(v, f, best.camera, size=128)
    framed = best.camera.framed(v)
    pixels = pixel_matrix(framed.view_matrix(), framed.image_window(), 128, 128)
    h = np.c_[v, np.ones(len(v))] @ pixels.T
    rows = 128 - h[:, 1] / h[:, 2]  # pixel_matrix counts from the bottom-left corner
    height = v[:, 1]
    head = rows[height >= np.quantile(height, 0.9)].mean()
    base = rows[height <= np.quantile(height, 0.1)].mean()
    return float(head), float(base), image


@pytest.mark.parametrize("name", sorted(REAL))
def test_best_views_of_the_real_scans_are_upright(name: str) -> None:
    mesh = _real(name)
    up = estimate_up_axis(mesh.vertices, mesh.faces).vector
    head, base, image = _head_and_base_rows(name, up)
    assert head < base - 10, (head, base)  # the head is drawn above the base
    # the image itself: the object's top rows hold the head's projection (pixels lit there)
    lit = np.flatnonzero((image > 0).any(axis=1))
    assert lit.min() <= head + 5 and lit.max() >= base - 5


def test_the_old_z_up_draws_laurana_upside_down() -> None:
    # what the issue reported: the check above can fail
    head, base, _ = _head_and_base_rows("laurana", np.array([0.0, 0.0, 1.0]))
    assert not head < base - 10


def test_the_colour_preview_keeps_the_scans_colours() -> None:
    from workers.geometry.pictures import PLASTER_RGB, colour_picture

    mesh = _real("demosthenes")
    v, f = mesh.vertices, mesh.faces
    best = best_view(v, f, mesh_saliency(v, f), viewpoints=30, up=axis_vector("+y"))
    # red above the middle, blue below, so the picture must be red at the top
    red_top = np.where((v[:, 1] > np.median(v[:, 1]))[:, None], [220, 30, 30], [30, 30, 220])
    picture = colour_picture(v, f, best.camera, red_top.astype(np.uint8), size=128)
    lit = (picture < 250).any(axis=2)
    rows = np.flatnonzero(lit.any(axis=1))
    top, bottom = picture[rows[:10]], picture[rows[-10:]]
    assert top[..., 0].mean() > top[..., 2].mean() and bottom[..., 2].mean() > bottom[..., 0].mean()
    plaster = colour_picture(v, f, best.camera, None, size=64)
    on = (plaster < 250).any(axis=2)
    ratio = plaster[on].mean(axis=0) / np.array(PLASTER_RGB)
    assert np.ptp(ratio) < 0.05  # plaster's hue, only darkened by the shading
    with pytest.raises(ValueError, match="colours must have shape"):
        colour_picture(v, f, best.camera, np.zeros((3, 3), dtype=np.uint8))
