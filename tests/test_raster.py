"""The triangle rasterizer of the renders: kernel against its numpy reference, coverage by
pixel centres, and the pictures it gives against matplotlib's own drawing of the faces."""

from __future__ import annotations

import numpy as np
import pytest

from meshsmooth import models
from meshsmooth.kernels.raster import fill_triangles, fill_triangles_numpy
from meshsmooth.viz import figures
from meshsmooth.viz.render import fit_view, new_axes, render_mesh, render_panel


@pytest.mark.parametrize("grow", [0.0, 0.25, 1.5])
def test_kernel_equals_the_numpy_reference(grow):
    rng = np.random.default_rng(3)
    P = rng.uniform(-5, 45, size=(300, 3, 2))
    P[:40] = P[:40, :1] + rng.uniform(0, 2, size=(40, 3, 2))  # tiny ones
    P[40] = [[1, 1], [5, 5], [9, 9]]  # zero area: skipped
    colors = rng.integers(0, 256, size=(300, 4), dtype=np.uint8)
    a = fill_triangles(P, colors, np.zeros((37, 41, 4), np.uint8), grow=grow)
    b = fill_triangles_numpy(P, colors, np.zeros((37, 41, 4), np.uint8), grow=grow)
    assert np.array_equal(a, b)
    assert a.any()


def test_a_triangle_covers_the_pixel_centres_inside_it():
    rng = np.random.default_rng(8)
    for _ in range(20):
        P = rng.uniform(0, 30, size=(1, 3, 2))
        img = fill_triangles(P, np.array([[1]], np.uint8), np.zeros((30, 30, 1), np.uint8))
        i, j = np.mgrid[0:30, 0:30]
        c = np.stack([j + 0.5, i + 0.5], axis=-1)
        a, b, d = P[0]
        # barycentric signs of each centre (exact ties have probability zero here)
        def side(p, q):
            return (q[0] - p[0]) * (c[..., 1] - p[1]) - (q[1] - p[1]) * (c[..., 0] - p[0])
        s = np.stack([side(a, b), side(b, d), side(d, a)])
        inside = (s > 0).all(axis=0) | (s < 0).all(axis=0)
        assert np.array_equal(img[..., 0] == 1, inside)


def test_two_triangles_of_a_square_tile_it_and_later_ones_are_on_top():
    square = np.array([[[2.0, 2.0], [12.0, 2.0], [12.0, 9.0]], [[2.0, 2.0], [12.0, 9.0], [2.0, 9.0]]])
    img = fill_triangles(square, np.array([[1], [2]], np.uint8), np.zeros((12, 14, 1), np.uint8))
    covered = img[..., 0] > 0
    assert covered.sum() == 10 * 7 and covered[2:9, 2:12].all()  # no gap, nothing outside
    big, small = [[0.0, 0.0], [14.0, 0.0], [0.0, 12.0]], [[1.0, 1.0], [5.0, 1.0], [1.0, 5.0]]
    over = fill_triangles(np.array([big, small]), np.array([[1], [2]], np.uint8),
                          np.zeros((12, 14, 1), np.uint8))
    under = fill_triangles(np.array([small, big]), np.array([[2], [1]], np.uint8),
                           np.zeros((12, 14, 1), np.uint8))
    assert (over[..., 0] == 2).sum() > 0 and not (under[..., 0] == 2).any()


def _pixels(ax):
    fig = ax.figure
    fig.canvas.draw()
    return np.asarray(fig.canvas.buffer_rgba())[..., :3].copy()


@pytest.mark.parametrize("name, scalars", [("cad-part", False), ("irregular-bunny", True)])
def test_raster_render_matches_the_drawn_collection(name, scalars):
    m = models.get(name)
    view = fit_view([m.V], elevation=25, azimuth=-60)
    s = np.linalg.norm(m.V, axis=1) if scalars else None
    images = []
    for raster in (False, True):
        ax = new_axes(figsize=(3.0, 2.6), dpi=120)
        render_mesh(m.V, m.F, ax=ax, view=view, scalars=s, raster=raster)
        images.append(_pixels(ax))
    drawn, filled = images
    assert drawn.shape == filled.shape
    fg_drawn, fg_filled = (~(img == 255).all(axis=-1) for img in images)
    # the same silhouette but for pixels along it
    assert (fg_drawn != fg_filled).mean() < 0.01
    # the same colours, but where faces smaller than a pixel meet (which one covers a pixel
    # centre differs from Agg's coverage rule there): the same picture at 4x4 pixels
    d = np.abs(drawn.astype(int) - filled.astype(int))
    assert d[fg_drawn].mean() < 5.0
    h, w = (n // 4 * 4 for n in d.shape[:2])
    a, b = (img[:h, :w].astype(float).reshape(h // 4, 4, w // 4, 4, 3).mean(axis=(1, 3))
            for img in images)
    assert np.abs(a - b).mean() < 2.0


def test_study_figures_fill_their_faces_as_images_in_one_axes():
    m = models.get("cad-part")
    fig = figures.comparison_grid_figure(m, m, [{"label": "x", "V_tau": m.V, "V_5tau": m.V,
                                                 "F": m.F}])
    (panels,) = fig.axes  # one axes for all panels: reference, noisy, x at τ and at 5τ
    assert len(panels.images) == 4 and not panels.collections


@pytest.mark.parametrize("name, scalars", [("cad-part", False), ("irregular-bunny", True)])
def test_a_panel_is_the_raster_render_in_axes_of_its_rectangle_pixel_for_pixel(name, scalars):
    # the panel places its image and title itself; matplotlib's axes (equal aspect, the
    # image's extent, the title's pad) must give the same pixels
    m = models.get(name)
    view = fit_view([m.V], elevation=25, azimuth=-60)
    s = np.linalg.norm(m.V, axis=1) if scalars else None
    box = (0.05, 0.04, 0.9, 0.7)
    images = []
    for panel in (False, True):
        fig = figures._new_figure(3.1, 2.7, dpi=120)
        if panel:
            render_panel(fig, box, m.V, m.F, view=view, scalars=s, title="(□) taubin\nτ = 3")
        else:
            render_mesh(m.V, m.F, ax=fig.add_axes(box), view=view, scalars=s, raster=True,
                        title="(□) taubin\nτ = 3")
        fig.canvas.draw()
        images.append(np.asarray(fig.canvas.buffer_rgba())[..., :3].copy())
    assert (images[0] != 255).any()
    assert np.array_equal(images[0], images[1])
