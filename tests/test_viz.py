"""Tests of the picture layer: renderer, figures and HTML report (all headless, Agg)."""

from __future__ import annotations

import base64
import os
from html.parser import HTMLParser

import numpy as np
import pytest

from meshsmooth import models
from meshsmooth.errors import MeshsmoothError, MeshValidationError
from meshsmooth.geometry import face_centroids, face_normals
from meshsmooth.methods.style import default_style
from meshsmooth.viz import figures, render
from meshsmooth.viz.render import (PANELS_LABEL, View, fit_view, lambert, project, render_mesh,
                                   visible_faces)
from meshsmooth.viz.report import PNG_SIGNATURE, format_cell, write_report


def pixels(fig) -> np.ndarray:
    """RGB pixels (h, w, 3) uint8 of a figure drawn on its Agg canvas."""
    fig.canvas.draw()
    return np.asarray(fig.canvas.buffer_rgba())[..., :3].copy()


def pixel_at(ax, point_xy) -> np.ndarray:
    """RGB of the pixel under screen point ``point_xy`` (data coordinates of ``ax``)."""
    img = pixels(ax.figure)
    x, y = ax.transData.transform(point_xy)
    return img[img.shape[0] - 1 - int(y), int(x)]


def foreground(img) -> np.ndarray:
    return ~(img == 255).all(axis=-1)


def camera_direction(elevation, azimuth):
    """Unit vector from the scene towards the camera, z up, as in matplotlib's 3-D axes."""
    e, a = np.radians(elevation), np.radians(azimuth)
    return np.array([np.cos(e) * np.cos(a), np.cos(e) * np.sin(a), np.sin(e)])


# ---------------------------------------------------------------- views and projection


def test_view_frame_is_orthonormal_right_handed_and_follows_matplotlib_convention():
    for elev, azim in [(25, -60), (0, 0), (90, 30), (-40, 200)]:
        R = View(elevation=elev, azimuth=azim).basis()
        assert np.allclose(R @ R.T, np.eye(3), atol=1e-12)
        assert np.allclose(np.cross(R[0], R[1]), R[2], atol=1e-12)
        assert np.allclose(R[2], camera_direction(elev, azim), atol=1e-12)


@pytest.mark.parametrize("up, axis", [("z", 2), ("y", 1), ("x", 0)])
def test_up_axis_is_drawn_vertically(up, axis):
    xy, _ = project(np.eye(3)[[axis]], View(elevation=10, azimuth=35, up=up))
    assert abs(xy[0, 0]) < 1e-12 and xy[0, 1] == pytest.approx(np.cos(np.radians(10)))


def test_fit_view_frames_every_mesh_tightly():
    cad = models.get("cad-part").V
    moved = cad + np.array([4.0, -1.0, 0.5])
    view = fit_view([cad, moved], elevation=30, azimuth=-40, margin=0.05)
    xmin, xmax, ymin, ymax = view.extent
    pad = 0.05 * max(xmax - xmin, ymax - ymin) / 1.1
    for V in (cad, moved):
        xy, _ = project(V, view)
        assert (xy[:, 0] > xmin).all() and (xy[:, 0] < xmax).all()
        assert (xy[:, 1] > ymin).all() and (xy[:, 1] < ymax).all()
    both, _ = project(np.vstack([cad, moved]), view)
    lo, hi = both.min(axis=0), both.max(axis=0)
    assert lo[0] - xmin < pad + 1e-9 and xmax - hi[0] < pad + 1e-9
    both_3d = np.vstack([cad, moved])
    assert np.allclose(view.center, 0.5 * (both_3d.min(0) + both_3d.max(0)))


def test_perspective_enlarges_near_points():
    from dataclasses import replace

    base = View(elevation=15, azimuth=40, radius=1.0)
    right, _, toward = base.basis()
    V = np.array([0.3 * right + 0.5 * toward, 0.3 * right - 0.5 * toward])  # one line of sight
    xy_o, depth = project(V, base)
    xy_p, _ = project(V, replace(base, distance=4.0))
    assert np.allclose(xy_o, [[0.3, 0.0], [0.3, 0.0]]) and np.allclose(depth, [0.5, -0.5])
    assert np.allclose(xy_p[:, 0], [0.3 * 4 / 3.5, 0.3 * 4 / 4.5]) and np.allclose(xy_p[:, 1], 0)


def test_perspective_point_behind_camera_is_an_error():
    with pytest.raises(MeshsmoothError, match="behind the camera"):
        project(np.array([[0.0, 0, 0], [10.0, 0, 0]]), View(elevation=0, azimuth=0, distance=2.0))


@pytest.mark.parametrize("kwargs, match", [
    ({"up": "w"}, "up axis"), ({"radius": 0.0}, "radius"), ({"distance": 0.5}, "distance"),
])
def test_bad_view_parameters(kwargs, match):
    with pytest.raises(MeshsmoothError, match=match):
        View(**kwargs)


# ---------------------------------------------------------------- culling and depth order


@pytest.mark.parametrize("elev, azim", [(25, -60), (-70, 10), (0, 135)])
def test_back_faces_of_a_sphere_are_culled(elev, azim):
    m = models.get("sphere")
    order = visible_faces(m.V, m.F, View(elevation=elev, azimuth=azim))
    facing = face_normals(m.V, m.F) @ camera_direction(elev, azim)
    drawn = np.zeros(m.n_faces, bool)
    drawn[order] = True
    assert len(np.unique(order)) == len(order)
    assert (facing[drawn] > 0).all()
    assert (facing[~drawn] < 1e-9).all()  # every front face is drawn
    assert 0.45 < drawn.mean() < 0.55


def test_back_faces_culled_against_the_eye_in_perspective():
    m = models.get("sphere")
    view = fit_view([m.V], elevation=20, azimuth=70, distance=3.0)
    order = visible_faces(m.V, m.F, view)
    eye = view.center + 3.0 * view.radius * camera_direction(20, 70)
    to_eye = eye - face_centroids(m.V, m.F)
    facing = np.einsum("ij,ij->i", face_normals(m.V, m.F), to_eye)
    drawn = np.zeros(m.n_faces, bool)
    drawn[order] = True
    assert (facing[drawn] > 0).all() and (facing[~drawn] < 1e-9).all()
    assert drawn.mean() < 0.5  # a near eye sees less than a hemisphere


def test_faces_are_drawn_back_to_front():
    m = models.get("cad-part")
    d = camera_direction(35, -20)
    order = visible_faces(m.V, m.F, View(elevation=35, azimuth=-20), cull=False)
    depth = face_centroids(m.V, m.F)[order] @ d
    assert len(order) == m.n_faces
    assert (np.diff(depth) >= -1e-12).all()


def two_triangles(near_z, far_z):
    V = np.array([[0, 0, near_z], [2, 0, near_z], [0, 2, near_z],
                  [0.5, 0.5, far_z], [2.5, 0.5, far_z], [0.5, 2.5, far_z]], float)
    return V, np.array([[0, 1, 2], [3, 4, 5]])


@pytest.mark.parametrize("z0, z1, overlap_face", [(1.0, 0.0, 0), (0.0, 1.0, 1)])
def test_nearer_triangle_covers_the_overlap(z0, z1, overlap_face):
    from matplotlib.colors import ListedColormap

    V, F = two_triangles(z0, z1)
    view = fit_view([V], elevation=90, azimuth=-90)
    colors = np.array([[255, 0, 0], [0, 0, 255]])  # face 0 red, face 1 blue
    ax = render_mesh(V, F, view=view, scalars=[0.0, 1.0], cmap=ListedColormap(["red", "blue"]),
                     vmin=0, vmax=1, shading=0.0)
    at = lambda p: pixel_at(ax, project(np.array([p]), view)[0][0])  # noqa: E731
    assert np.array_equal(at([0.8, 0.8, 0.5]), colors[overlap_face])
    assert np.array_equal(at([0.2, 0.2, z0]), colors[0])
    assert np.array_equal(at([2.0, 0.8, z1]), colors[1])


# ---------------------------------------------------------------- shading and colours


def test_lambert_is_monotone_in_the_cosine_to_the_light():
    angles = np.linspace(0, np.pi, 181)
    normals = np.stack([np.sin(angles), np.zeros_like(angles), np.cos(angles)], axis=1)
    light = np.array([0.0, 0.0, 1.0])
    I = lambert(normals, light, ambient=0.25)
    cos = np.cos(angles)
    assert I[0] == pytest.approx(1.0)
    assert np.allclose(I[cos <= 0], 0.25)
    lit = cos > 0
    assert (np.diff(I[lit]) < 0).all()  # brighter for a larger cosine
    assert np.allclose(I[lit], 0.25 + 0.75 * cos[lit])
    with pytest.raises(MeshsmoothError, match="ambient"):
        lambert(normals, light, ambient=1.5)


def test_rendered_brightness_follows_the_cosine_to_the_light():
    # a fan of quads around the view axis, tilted by different amounts
    view0 = View(elevation=90, azimuth=-90)
    light = view0.light_direction()
    quads, tilts = [], [0.0, 0.4, 0.8, 1.1]
    for i, tilt in enumerate(tilts):
        x0 = 3.0 * i
        quads.append(np.array([[x0, 0, 0], [x0 + 2, 0, 2 * np.sin(tilt)], [x0 + 2, 2, 2 * np.sin(tilt)],
                               [x0, 2, 0]]))
    V = np.concatenate(quads)
    F = np.concatenate([[[4 * i, 4 * i + 1, 4 * i + 2], [4 * i, 4 * i + 2, 4 * i + 3]]
                        for i in range(len(quads))])
    view = fit_view([V], elevation=90, azimuth=-90)
    ax = render_mesh(V, F, view=view, shading=1.0, color=(1.0, 1.0, 1.0), ambient=0.1)
    cos = face_normals(V, F)[::2] @ light
    brightness = [int(pixel_at(ax, project(q.mean(axis=0, keepdims=True), view)[0][0]).sum())
                  for q in quads]
    assert np.array_equal(np.argsort(brightness), np.argsort(cos))


@pytest.mark.parametrize("vmin, vmax, end", [(3.0, 4.0, 0.0), (2.0, 3.0, 1.0), (4.0, 5.0, 0.0)])
def test_constant_field_takes_the_colormap_colour_at_the_limit(vmin, vmax, end):
    import matplotlib

    m = models.get("sphere")
    expected = np.round(np.array(matplotlib.colormaps["viridis"](end)[:3]) * 255)
    ax = render_mesh(m.V, m.F, scalars=np.full(m.n_vertices, 3.0), vmin=vmin, vmax=vmax, shading=0.0)
    img = pixels(ax.figure)
    fg = img[foreground(img)]
    assert len(fg) > 0.2 * img.shape[0] * img.shape[1]
    assert np.abs(fg.astype(int) - expected).max() <= 1


def test_shading_scales_the_colormap_colour():
    import matplotlib

    m = models.get("sphere")
    base = np.array(matplotlib.colormaps["viridis"](1.0)[:3])
    ax = render_mesh(m.V, m.F, scalars=np.ones(m.n_faces), vmin=0, vmax=1, shading=1.0)
    img = pixels(ax.figure)
    fg = img[foreground(img)].astype(float)
    scale = fg[:, 0] / (255 * base[0])
    assert scale.min() < 0.7 and scale.max() > 0.95  # shaded, so not one flat colour
    assert np.allclose(fg, 255 * scale[:, None] * base, atol=2.0)


def test_vertex_scalars_are_averaged_to_faces():
    V, F = two_triangles(0.0, 1.0)
    s = render.face_scalars(np.arange(6.0), 6, 2, F)
    assert np.allclose(s, [1.0, 4.0])


@pytest.mark.parametrize("values, on, match", [
    (np.zeros(5), "auto", "expected 6 .per vertex. or 2"),
    (np.zeros(4), "auto", "could be per vertex or per face"),
    (np.array([0.0, np.nan, 0, 0, 0, 0]), "auto", "scalar 1 .per vertex. is nan"),
    (np.zeros((6, 1)), "auto", "one-dimensional"),
    (np.zeros(6), "edges", "scalars_on must be"),
])
def test_bad_scalars(values, on, match):
    V, F = two_triangles(0.0, 1.0)
    n = 4 if len(values) == 4 else 6
    with pytest.raises(MeshsmoothError, match=match):
        render.face_scalars(values, n, 4 if n == 4 else 2, F, on=on)


def test_render_rejects_a_bad_mesh():
    with pytest.raises(MeshValidationError, match="face 0"):
        render_mesh(np.eye(3), [[0, 1, 5]])
    with pytest.raises(MeshsmoothError, match="vmax"):
        render_mesh(np.eye(3), [[0, 1, 2]], scalars=[1.0], vmin=2.0, vmax=1.0)


# ---------------------------------------------------------------- whole renders


def test_a_wireframe_ignores_the_colour_options_of_a_filled_surface():
    m = models.icosphere(1)
    view = fit_view([m.V])
    plain = render_mesh(m.V, m.F, view=view, wireframe=True).collections[-1]
    given = render_mesh(m.V, m.F, view=view, wireframe=True, scalars=np.arange(m.n_vertices),
                        vmin=5.0, vmax=1.0, cmap="no such map", color="no colour").collections[-1]
    assert np.array_equal(plain.get_facecolors(), given.get_facecolors())


@pytest.mark.parametrize("name", ["cad-part", "sphere"])
@pytest.mark.parametrize("wireframe", [False, True])
def test_rendered_image_is_not_blank(name, wireframe):
    m = models.get(name)
    ax = render_mesh(m.V, m.F, view=fit_view([m.V], elevation=30, azimuth=-50), wireframe=wireframe)
    img = pixels(ax.figure)
    fraction = foreground(img).mean()
    assert 0.15 < fraction < 0.9
    grey = img.astype(float).mean(axis=2)
    assert grey.std() > 15
    shades = len(np.unique(img[foreground(img)].reshape(-1, 3), axis=0))
    assert shades > 8  # faces at different angles get different shades


def test_open_surface_without_culling_shows_both_sides(grid):
    g = grid
    below = fit_view([g.V], elevation=-40, azimuth=30)
    culled = foreground(pixels(render_mesh(g.V, g.F, view=below).figure)).mean()
    both = foreground(pixels(render_mesh(g.V, g.F, view=below, cull=False).figure)).mean()
    assert culled == 0.0 and both > 0.2


# ---------------------------------------------------------------- figures


def curve(label, method, E_v, E_n, tau):
    return {"label": label, "method": method, "E_v": list(E_v), "E_n": list(E_n), "tau": tau}


def lines_by_label(ax):
    return {ln.get_label(): ln for ln in ax.lines}


def star_lines(ax):
    return [ln for ln in ax.lines if ln.get_marker() == "*"]


def test_curves_against_tau_are_sampled_at_rounded_multiples():
    E_v = [10, 8, 6, 5, 1, 2, 3, 4, 5, 6, 7, 8, 9, 10.5]  # 14 values, t = 0..13, argmin 4
    E_n = [9, 7, 4, 3, 2, 1.5, 1.8, 2, 3, 4, 5, 6, 7, 8]  # argmin 5
    fig = figures.error_curves_figure([curve("lap", "laplacian", E_v, E_n, 2.5)], x="tau")
    ax_v, ax_n = fig.axes[:2]
    t = [0, 3, 5, 8, 10, 13]  # round(k * 2.5), halves up
    for ax, E in ((ax_v, E_v), (ax_n, E_n)):
        ln = lines_by_label(ax)["lap"]
        assert np.array_equal(ln.get_xdata(), np.arange(6))
        assert np.allclose(ln.get_ydata(), np.asarray(E)[t])
    (sv,), (sn,) = star_lines(ax_v), star_lines(ax_n)
    assert np.allclose(sv.get_xydata(), [[4 / 2.5, 1.0]])
    assert np.allclose(sn.get_xydata(), [[5 / 2.5, 1.5]])


def test_curves_against_t_use_the_papers_marks_and_mark_the_minimum():
    rng = np.random.default_rng(1)
    marks = {"laplacian": "o", "mcf": "x", "taubin": "s", "bilaplacian": "^", "normal-mean": "+"}
    curves = [curve(m, m, rng.random(30), rng.random(30), 3.0) for m in marks]
    curves.append(curve("taubin 2", "taubin", rng.random(30), rng.random(30), 3.0))
    fig = figures.error_curves_figure(curves, x="t")
    ax_v, ax_n = fig.axes[:2]
    lines = lines_by_label(ax_v)
    for m, mark in marks.items():
        assert lines[m].get_marker() == mark
        assert np.array_equal(lines[m].get_xdata(), np.arange(30))
    a, b = lines["taubin"], lines["taubin 2"]
    assert (a.get_color(), a.get_linestyle()) != (b.get_color(), b.get_linestyle())
    stars = {tuple(s.get_xydata()[0]) for s in star_lines(ax_n)}
    assert stars == {(float(np.argmin(c["E_n"])), float(np.min(c["E_n"]))) for c in curves}
    assert fig.legends and len(fig.legends[0].get_texts()) == len(curves) + 1


def test_curves_of_methods_without_a_style_get_distinct_marks_from_their_names():
    # a method the figures have never heard of (a plug-in, or results of a method that is
    # not installed) is drawn with the default style of its name, not refused
    rng = np.random.default_rng(2)
    names = ["plugin-a", "plugin-b", "laplacian"]
    fig = figures.error_curves_figure([curve(m, m, rng.random(9), rng.random(9), 1.0)
                                       for m in names])
    lines = lines_by_label(fig.axes[0])
    for m in names[:2]:
        assert lines[m].get_marker() == default_style(m).marker
        assert lines[m].get_marker() not in "ox^s+"  # not one of the paper's marks
    assert lines["plugin-a"].get_color() != lines["plugin-b"].get_color()
    again = figures.error_curves_figure([curve("plugin-a", "plugin-a", [1, 0], [1, 0], 1.0)])
    assert lines_by_label(again.axes[0])["plugin-a"].get_marker() == lines["plugin-a"].get_marker()


@pytest.mark.parametrize("curves, x, match", [
    ([curve("a", "mcf", [1, 2], [1, 2], 0.0)], "tau", r"tau = 0.0; plotting against t/τ needs tau > 0"),
    ([curve("a", "mcf", [1, 2, 3], [1, 2], 1)], "t", "E_v has 3 values but E_n has 2"),
    ([curve("a", "mcf", [1, float("nan")], [1, 2], 1)], "t", r"curve 0 \('a'\) E_v is nan at t = 1"),
    ([{"label": "a", "method": "mcf", "E_v": [1]}], "t", "curve 0 lacks 'E_n'"),
    ([curve("a", "mcf", [1], [1], 1)], "k", "x must be 't' or 'tau'"),
    ([], "t", "no curves"),
])
def test_bad_curves(curves, x, match, tmp_path):
    with pytest.raises(MeshsmoothError, match=match):
        figures.plot_error_curves(curves, tmp_path / "c.png", x=x)
    assert not (tmp_path / "c.png").exists()


def read_png(path):
    import matplotlib.image as mpimg

    assert path.read_bytes().startswith(PNG_SIGNATURE)
    return (mpimg.imread(path)[..., :3] * 255).round().astype(np.uint8)


def test_plot_error_curves_writes_a_png(tmp_path):
    c = [curve("lap", "laplacian", [3, 2, 1, 2], [3, 1, 2, 3], 1.5)]
    out = figures.plot_error_curves(c, tmp_path / "curves.png", x="tau")
    assert out == tmp_path / "curves.png"
    img = read_png(out)
    assert img.shape[1] > img.shape[0] > 300 and 0.02 < foreground(img).mean() < 0.5


def smoothed_results(mesh, n=2):
    """Stand-ins for smoothing results: the mesh shrunk towards its centroid."""
    c = mesh.V.mean(axis=0)
    out = []
    for i in range(n):
        out.append({"label": f"method {i}", "method": ["laplacian", "taubin"][i % 2],
                    "V_tau": c + (mesh.V - c) * (0.9 - 0.1 * i),
                    "V_5tau": c + (mesh.V - c) * (0.7 - 0.1 * i), "F": mesh.F, "tau": 12.5 + i})
    return out


def test_comparison_grid_shares_one_frame_and_titles_iterations(tmp_path):
    m = models.get("cad-part")
    results = smoothed_results(m)
    fig = figures.comparison_grid_figure(m, (m.V + 0.01, m.F), results)
    (panels,) = fig.axes  # one axes holds every panel's image
    assert panels.get_label() == PANELS_LABEL
    assert len(panels.images) == 2 * (len(results) + 1)
    # one frame: panels of one size, each row on one line, the columns evenly spaced
    assert len({im.get_array().shape for im in panels.images}) == 1
    extents = [im.get_extent() for im in panels.images]  # left, right, bottom, top (pixels)
    rows = sorted({e[2] for e in extents})
    assert len(rows) == 2
    for y in rows:
        x = sorted(e[0] for e in extents if e[2] == y)
        assert len(x) == len(results) + 1 and np.ptp(np.diff(x)) <= 1
    titles = [t.get_text() for t in fig.texts]
    assert "(\u25cb) method 0\n\u03c4 = 12.5 (t = 13)" in titles
    assert "(\u25a1) method 1\n5\u03c4 = 67.5 (t = 68)" in titles
    out = figures.render_comparison_grid(m, (m.V + 0.01, m.F), results, tmp_path / "grid.png")
    img = read_png(out)
    assert img.shape[1] > img.shape[0] and 0.1 < foreground(img).mean() < 0.8


def test_iteration_labels():
    assert figures._iterations_text(1, 12) == "\u03c4 = 12"
    assert figures._iterations_text(5, 12) == "5\u03c4 = 60"
    assert figures._iterations_text(5, None) == "5\u03c4 iterations"


def test_error_maps_share_one_colour_scale(tmp_path):
    import matplotlib

    m = models.get("sphere")
    results = [{"label": "low", "V": m.V, "F": m.F, "values": np.zeros(m.n_vertices)},
               {"label": "high", "V": m.V, "F": m.F, "values": np.ones(m.n_faces)}]
    fig = figures.error_maps_figure(results, field="E_n", shading=0.0)
    img = pixels(fig)
    cmap = matplotlib.colormaps["viridis"]
    panels, colorbar = fig.axes  # the panels' axes and the colour bar
    assert len(panels.images) == 2
    for im, end in zip(panels.images, (0.0, 1.0)):
        x0, x1, y0, y1 = (int(v) for v in im.get_extent())
        crop = img[img.shape[0] - y1:img.shape[0] - y0, x0:x1]
        fg = crop[foreground(crop)].astype(int)
        assert len(fg) > 0.2 * crop.shape[0] * crop.shape[1]
        assert np.abs(fg - np.round(np.array(cmap(end)[:3]) * 255)).max() <= 1
    assert "normal deviation" in colorbar.get_xlabel()
    assert colorbar.get_xlim() == pytest.approx((0.0, 1.0))
    out = figures.render_error_maps(results, tmp_path / "maps.png", field="E_v")
    assert read_png(out).shape[1] > 300
    # saved at twice the resolution, the panels are twice as large (nothing drawn at a
    # fixed pixel size), and a tight box keeps both of them
    big = tmp_path / "maps2.png"
    fig.savefig(big, dpi=2 * fig.dpi)
    small, large = (foreground(img).any(axis=0) for img in (pixels(fig), read_png(big)))
    span = [np.ptp(np.flatnonzero(c)) for c in (small, large)]
    assert span[1] == pytest.approx(2 * span[0], abs=4)
    tight = tmp_path / "tight.png"
    fig.savefig(tight, bbox_inches="tight")
    assert np.ptp(np.flatnonzero(foreground(read_png(tight)).any(axis=0))) \
        == pytest.approx(span[0], abs=4)


def test_error_maps_bad_input(tmp_path):
    m = models.get("sphere")
    bad = [{"label": "x", "V": m.V, "F": m.F, "values": np.zeros(7)}]
    with pytest.raises(MeshsmoothError, match=r"result 0 \('x'\): scalars have length 7"):
        figures.render_error_maps(bad, tmp_path / "m.png")
    with pytest.raises(MeshsmoothError, match="field must be"):
        figures.render_error_maps(bad, tmp_path / "m.png", field="E_x")
    with pytest.raises(MeshsmoothError, match="result 0 lacks 'values'"):
        figures.render_error_maps([{"label": "x", "V": m.V, "F": m.F}], tmp_path / "m.png")


def test_model_overview_has_shaded_wireframe_and_noisy_panels(tmp_path):
    m = models.get("cad-part")
    fig = figures.model_overview_figure(m, (m.V * 1.01, m.F))
    assert [ax.get_title() for ax in fig.axes] == ["model", "wireframe", "noise added"]
    wire = fig.axes[1].collections[0]
    assert wire.get_linewidths()[0] > 0 and fig.axes[0].collections[0].get_antialiased()[0] == 0
    assert figures.render_model_overview(m, tmp_path / "o.png").exists()


def test_failed_figure_write_leaves_no_file(tmp_path, monkeypatch):
    from matplotlib.figure import Figure

    def broken_savefig(self, fname, **kwargs):
        with open(fname, "wb") as fh:
            fh.write(PNG_SIGNATURE + b"partial")
        raise OSError("disk full")

    m = models.get("sphere")
    res = [{"label": "a", "V": m.V, "F": m.F, "values": np.zeros(m.n_vertices)}]
    kept = tmp_path / "kept.png"
    kept.write_bytes(b"old")
    monkeypatch.setattr(Figure, "savefig", broken_savefig)
    with pytest.raises(OSError, match="disk full"):
        figures.render_error_maps(res, tmp_path / "new.png")
    with pytest.raises(OSError, match="disk full"):
        figures.render_error_maps(res, kept)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["kept.png"]
    assert kept.read_bytes() == b"old"


# ---------------------------------------------------------------- report


class Collector(HTMLParser):
    def __init__(self):
        super().__init__()
        self.tags, self.imgs, self.data, self.cells = [], [], [], []
        self._cell = None

    def handle_starttag(self, tag, attrs):
        self.tags.append(tag)
        attrs = dict(attrs)
        if tag == "img":
            self.imgs.append(attrs["src"])
        if tag in ("td", "th"):
            self._cell = [tag, attrs.get("class", ""), ""]

    def handle_endtag(self, tag):
        if tag in ("td", "th") and self._cell:
            self.cells.append(tuple(self._cell))
            self._cell = None

    def handle_data(self, data):
        self.data.append(data)
        if self._cell:
            self._cell[2] += data


def small_png(path, value):
    import matplotlib.image as mpimg

    mpimg.imsave(path, np.full((4, 5, 3), value, dtype=np.uint8))
    return path


def parse(path):
    p = Collector()
    p.feed(path.read_text(encoding="utf-8"))
    p.close()
    return p


def test_report_is_self_contained_and_escapes_user_text(tmp_path):
    a, b = small_png(tmp_path / "a.png", 10), small_png(tmp_path / "b.png", 200)
    evil = "<script>alert('x')</script> & more"
    out = write_report(tmp_path / "r.html", title=f"Study {evil}", sections=[
        {"heading": "Curves <b>", "text": f"First {evil}.\n\nSecond paragraph.",
         "images": [{"path": a, "caption": evil}, (b, "plain")]},
        {"heading": "Maps", "images": [str(a)]},
    ])
    text = out.read_text(encoding="utf-8")
    assert "<script" not in text and "<b>" not in text
    p = parse(out)
    assert "script" not in p.tags and "b" not in p.tags and "link" not in p.tags
    assert f"First {evil}." in p.data and "Curves <b>" in p.data
    assert len(p.imgs) == 3
    for src, f in zip(p.imgs, (a, b, a)):
        assert src.startswith("data:image/png;base64,")
        raw = base64.b64decode(src.split(",", 1)[1], validate=True)
        assert raw.startswith(PNG_SIGNATURE) and raw == f.read_bytes()
    assert p.tags.count("p") == 2 and p.tags.count("figcaption") == 2


def test_report_table_formats_and_highlights(tmp_path):
    rows = [["Laplacian", 0.0332512, 0.61, 12946], ["Taubin", 0.0101, 0.7, 12],
            ["bilaplacian", 0.0101, float("nan"), 7]]
    out = write_report(tmp_path / "t.html", title="t", sections=[
        {"heading": "Errors", "table": {"columns": ["method", "E_v", "E_n", "n"], "rows": rows,
                                         "highlight": {"E_v": "min", "E_n": "max"},
                                         "mark_rows": [2]}},
    ])
    p = parse(out)
    td = [c for c in p.cells if c[0] == "td"]
    by_row = [td[i * 4:(i + 1) * 4] for i in range(3)]
    assert [c[2] for c in by_row[0]] == ["Laplacian", "0.03325", "0.61", "12946"]
    assert by_row[2][2][2] == "nan"
    best = {(i, j) for i, r in enumerate(by_row) for j, c in enumerate(r) if "best" in c[1]}
    assert best == {(1, 1), (2, 1), (1, 2)}  # tied minimum both bold; nan never best
    assert out.read_text().count('<tr class="marked">') == 1
    assert format_cell(np.float32(3.14159265)) == "3.142" and format_cell(np.int64(5)) == "5"


@pytest.mark.parametrize("sections, match", [
    ([{"heading": "h", "table": {"columns": ["a", "b"], "rows": [[1, 2], [3]]}}],
     r"section 0 \('h'\): table row 1 has 1 cells for 2 columns"),
    ([{"heading": "h", "table": {"columns": ["a"], "rows": [[1]], "highlight": {"z": "min"}}}],
     "unknown column 'z'"),
    ([{"heading": "h", "table": {"columns": ["a"], "rows": [[1]], "highlight": {"a": "best"}}}],
     "must be 'min' or 'max'"),
    ([{"heading": "h", "table": {"columns": ["a"], "rows": [[1]], "mark_rows": [3]}}],
     "mark_rows entry 3"),
    ([{"text": "no heading"}], "section 0 lacks a 'heading'"),
    ([{"heading": "h", "picture": "x"}], "unknown key.* 'picture'"),
    ([{"heading": "h", "text": 5}], "text must be a string"),
])
def test_bad_report_sections(sections, match, tmp_path):
    with pytest.raises(MeshsmoothError, match=match):
        write_report(tmp_path / "r.html", title="t", sections=sections)
    assert not (tmp_path / "r.html").exists()


def test_report_rejects_a_non_png_image(tmp_path):
    fake = tmp_path / "fake.png"
    fake.write_bytes(b"GIF89a....")
    with pytest.raises(MeshsmoothError, match="fake.png: not a PNG file"):
        write_report(tmp_path / "r.html", title="t", sections=[{"heading": "h", "images": [fake]}])
    with pytest.raises(FileNotFoundError):
        write_report(tmp_path / "r.html", title="t",
                     sections=[{"heading": "h", "images": [tmp_path / "missing.png"]}])


def test_failed_report_write_leaves_no_partial_file(tmp_path, monkeypatch):
    from pathlib import Path

    real = Path.write_text

    def half_then_fail(self, text, *args, **kwargs):
        real(self, text[: len(text) // 2], *args, **kwargs)
        raise OSError("disk full")

    target, kept = tmp_path / "new.html", tmp_path / "kept.html"
    kept.write_text("old report")
    monkeypatch.setattr(Path, "write_text", half_then_fail)
    for path in (target, kept):
        with pytest.raises(OSError, match="disk full"):
            write_report(path, title="t", sections=[{"heading": "h", "text": "x" * 1000}])
    monkeypatch.undo()
    assert sorted(os.listdir(tmp_path)) == ["kept.html"]
    assert kept.read_text() == "old report"


def test_grid_title_says_when_the_run_stopped_before_5tau():
    from meshsmooth.viz.figures import _iterations_text

    assert _iterations_text(5, 81.0, 300) == "5\u03c4 = 405 (t = 300, the last)"
    assert _iterations_text(5, 81.0, 405) == "5\u03c4 = 405"
    assert _iterations_text(1, 2.5, 3) == "\u03c4 = 2.5 (t = 3)"
