"""A headless mesh renderer on matplotlib: projection, back-face culling, painter's algorithm.

The triangles are projected for a camera given by elevation and azimuth (orthographic, or a
mild perspective), faces turned away from the camera are dropped, the rest are sorted back to
front by the depth of their centroids and drawn as one ``PolyCollection``. Each face is
flat-shaded by its normal against a directional light (Lambert plus ambient) that sits
slightly above and to the left of the camera, so that facets and sharp edges read clearly.
A scalar field (per vertex or per face) can colour the faces through a colormap, the
shading modulating the colours.

Only matplotlib's Agg canvas is used: no display, OpenGL or VTK is needed. The painter's
algorithm sorts whole faces, which is exact for closed surfaces seen from outside and for
dense meshes; large faces that interpenetrate can be drawn in the wrong order.

Examples
--------
>>> from meshsmooth import models
>>> from meshsmooth.viz.render import fit_view, render_mesh
>>> m = models.get("cad-part")
>>> ax = render_mesh(m.V, m.F, view=fit_view([m.V], elevation=30, azimuth=-50))
>>> ax.figure.savefig("cad-part.png")  # doctest: +SKIP
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from ..errors import MeshsmoothError, MeshValidationError
from ..geometry import face_normals
from ..mesh import Mesh, validate_arrays

__all__ = [
    "View",
    "UP_AXES",
    "render_panel",
    "PANELS_LABEL",
    "TITLE_PAD",
    "fit_view",
    "project",
    "visible_faces",
    "lambert",
    "face_scalars",
    "face_colors",
    "render_mesh",
    "new_axes",
    "BASE_COLOR",
    "BACKGROUND",
]

#: Colour of an uncoloured surface (a light blue-grey) and of the background.
BASE_COLOR = (0.74, 0.79, 0.86)
BACKGROUND = (1.0, 1.0, 1.0)

#: For each up axis, the world axes (ground 1, ground 2, up) of a right-handed frame.
UP_AXES = {"z": (0, 1, 2), "y": (2, 0, 1), "x": (1, 2, 0)}


@dataclass(frozen=True)
class View:
    """A camera looking at ``center``.

    Parameters
    ----------
    elevation, azimuth : float
        Degrees. The camera sits at ``elevation`` above the ground plane (the plane
        orthogonal to the ``up`` axis) and is turned by ``azimuth`` about the up axis, as in
        matplotlib's 3-D axes: with ``up="z"`` the direction from the centre towards the
        camera is ``(cos e cos a, cos e sin a, sin e)``.
    up : {"z", "y", "x"}
        The world axis drawn vertically.
    center : (3,) tuple of float
        The point at the centre of the picture.
    radius : float
        Radius of the framed region around ``center``; the unit of ``distance``.
    distance : float or None
        Camera distance from ``center`` in units of ``radius`` for a perspective projection
        (must exceed 1; 4 to 6 gives a mild perspective). None: orthographic.
    extent : (xmin, xmax, ymin, ymax) or None
        Screen-space limits of the picture; None lets :func:`render_mesh` frame the mesh.
    light_offset : (float, float)
        Direction of the light in camera coordinates, relative to the viewing direction:
        the light comes from ``right * dx + up * dy + towards_camera``.
    """

    elevation: float = 25.0
    azimuth: float = -60.0
    up: str = "z"
    center: tuple = (0.0, 0.0, 0.0)
    radius: float = 1.0
    distance: float | None = None
    extent: tuple | None = None
    light_offset: tuple = (-0.3, 0.35)

    def __post_init__(self):
        if self.up not in UP_AXES:
            raise MeshsmoothError(f"up axis must be one of {', '.join(UP_AXES)}, got {self.up!r}")
        if not (np.isfinite(self.radius) and self.radius > 0):
            raise MeshsmoothError(f"view radius must be positive and finite, got {self.radius}")
        if self.distance is not None and not (np.isfinite(self.distance) and self.distance > 1):
            raise MeshsmoothError(
                f"view distance must exceed 1 (in units of the radius), got {self.distance}"
            )

    def basis(self) -> np.ndarray:
        """Rows ``right, up, toward``: the camera frame in world coordinates, shape (3, 3).

        ``toward`` points from the centre to the camera; the frame is orthonormal and
        right-handed (``right x up = toward``).
        """
        e, a = np.radians(self.elevation), np.radians(self.azimuth)
        g1, g2, vertical = (np.eye(3)[i] for i in UP_AXES[self.up])
        toward = np.cos(e) * np.cos(a) * g1 + np.cos(e) * np.sin(a) * g2 + np.sin(e) * vertical
        right = -np.sin(a) * g1 + np.cos(a) * g2
        return np.stack([right, np.cross(toward, right), toward])

    def camera_position(self) -> np.ndarray | None:
        """Position of the eye for a perspective view, None for an orthographic one."""
        if self.distance is None:
            return None
        return np.asarray(self.center, float) + self.distance * self.radius * self.basis()[2]

    def light_direction(self) -> np.ndarray:
        """Unit vector towards the light, in world coordinates, shape (3,)."""
        dx, dy = self.light_offset
        v = np.array([dx, dy, 1.0]) @ self.basis()
        return v / np.linalg.norm(v)


def _as_points(V) -> np.ndarray:
    if isinstance(V, Mesh):
        return V.V
    P = np.asarray(V, dtype=np.float64)
    if P.ndim != 2 or P.shape[1] != 3:
        raise MeshValidationError(f"vertices must have shape (n, 3), got {P.shape}")
    if not np.isfinite(P).all():
        i = int(np.flatnonzero(~np.isfinite(P).all(axis=1))[0])
        raise MeshValidationError(f"vertex {i} has a non-finite coordinate {P[i].tolist()}")
    return P


def project(V, view: View) -> tuple[np.ndarray, np.ndarray]:
    """Screen coordinates and depth of points.

    Parameters
    ----------
    V : (n, 3) array_like
    view : View

    Returns
    -------
    xy : (n, 2) float array
        Screen coordinates (in world units at the depth of ``view.center``).
    depth : (n,) float array
        Signed distance towards the camera from the plane through ``view.center``:
        larger is nearer.

    Raises
    ------
    MeshsmoothError
        If a point lies at or behind the eye of a perspective view.
    """
    P = _as_points(V) - np.asarray(view.center, float)
    cam = P @ view.basis().T
    xy, depth = cam[:, :2], cam[:, 2]
    if view.distance is not None:
        eye = view.distance * view.radius
        gap = eye - depth
        if (gap <= 1e-9 * eye).any():
            i = int(np.flatnonzero(gap <= 1e-9 * eye)[0])
            raise MeshsmoothError(f"point {i} lies behind the camera; increase the view distance")
        xy = xy * (eye / gap)[:, None]
    return xy, depth


def _fit_extent(points: np.ndarray, view: View, margin: float) -> tuple:
    xy, _ = project(points, view)
    lo, hi = xy.min(axis=0), xy.max(axis=0)
    pad = margin * max(float((hi - lo).max()), 1e-12 * view.radius, np.finfo(float).tiny)
    return (lo[0] - pad, hi[0] + pad, lo[1] - pad, hi[1] + pad)


def fit_view(V_list, *, elevation: float = 25.0, azimuth: float = -60.0, up: str = "z",
             distance: float | None = None, margin: float = 0.03,
             light_offset: tuple = (-0.3, 0.35)) -> View:
    """A view that frames all the given point sets in one picture.

    Several meshes rendered with the same view (reference, noisy, smoothed) appear at the
    same place and scale.

    Parameters
    ----------
    V_list : sequence of (n_i, 3) arrays or Mesh, or one (n, 3) array
    elevation, azimuth, up, distance, light_offset
        See :class:`View`.
    margin : float
        Free border around the points, as a fraction of the larger side of the picture.

    Returns
    -------
    View
        Centred on the bounding box of the union of the points, with ``radius`` the largest
        distance of a point from that centre and ``extent`` the projected bounding box plus
        the margin.
    """
    if isinstance(V_list, Mesh) or (isinstance(V_list, np.ndarray) and V_list.ndim == 2):
        V_list = [V_list]
    arrays = [_as_points(V) for V in V_list]
    if not arrays or all(len(a) == 0 for a in arrays):
        raise MeshsmoothError("fit_view needs at least one point")
    points = np.concatenate(arrays)
    center = 0.5 * (points.min(axis=0) + points.max(axis=0))
    radius = float(np.linalg.norm(points - center, axis=1).max())
    view = View(elevation=elevation, azimuth=azimuth, up=up, center=tuple(center.tolist()),
                radius=radius if radius > 0 else 1.0, distance=distance,
                light_offset=tuple(light_offset))
    return replace(view, extent=_fit_extent(points, view, margin))


def visible_faces(V, F, view: View, *, cull: bool = True,
                  xy: np.ndarray | None = None, depth: np.ndarray | None = None) -> np.ndarray:
    """Faces to draw, back to front.

    A face is visible when its projected corners run counter-clockwise on the screen, which
    for a consistently (counter-clockwise) oriented mesh means its normal points towards the
    camera (for a perspective view: towards the eye). Faces seen exactly edge-on are dropped.

    Parameters
    ----------
    V : (n, 3) array
    F : (m, 3) int array
    view : View
    cull : bool
        False keeps the back faces too (for open surfaces seen from both sides).
    xy, depth : arrays, optional
        The output of :func:`project` for ``V``, if already computed.

    Returns
    -------
    (k,) int64 array
        Face indices sorted by increasing centroid depth (farthest first), the drawing order
        of the painter's algorithm.
    """
    if xy is None or depth is None:
        xy, depth = project(V, view)
    F = np.asarray(F)
    if cull:
        a, b, c = xy[F[:, 0]], xy[F[:, 1]], xy[F[:, 2]]
        signed = (b[:, 0] - a[:, 0]) * (c[:, 1] - a[:, 1]) - (b[:, 1] - a[:, 1]) * (c[:, 0] - a[:, 0])
        keep = np.flatnonzero(signed > 0)
    else:
        keep = np.arange(len(F))
    face_depth = depth[F[keep]].sum(axis=1)
    return keep[np.argsort(face_depth, kind="stable")]


def lambert(normals, light, *, ambient: float = 0.3) -> np.ndarray:
    """Lambert shading plus ambient light.

    Parameters
    ----------
    normals : (m, 3) array
        Unit face normals.
    light : (3,) array
        Unit vector towards the light.
    ambient : float
        Intensity of a face turned away from the light, in [0, 1].

    Returns
    -------
    (m,) float array
        ``ambient + (1 - ambient) * max(0, n . l)``, in [ambient, 1].
    """
    if not 0.0 <= ambient <= 1.0:
        raise MeshsmoothError(f"ambient must lie in [0, 1], got {ambient}")
    cos = np.clip(np.asarray(normals, float) @ np.asarray(light, float), 0.0, 1.0)
    return ambient + (1.0 - ambient) * cos


def face_scalars(values, n_vertices: int, n_faces: int, F, *, on: str = "auto") -> np.ndarray:
    """A scalar field as one value per face.

    Parameters
    ----------
    values : (n,) or (m,) array_like
        Per-vertex values (averaged over the three corners of each face) or per-face values.
    n_vertices, n_faces : int
    F : (m, 3) int array
    on : {"auto", "vertices", "faces"}
        Where the values live; "auto" decides by length.

    Returns
    -------
    (m,) float array

    Raises
    ------
    MeshsmoothError
        On a length that matches neither count, an ambiguous length with ``on="auto"``
        (as many vertices as faces), or a non-finite value.
    """
    s = np.asarray(values, dtype=np.float64)
    if s.ndim != 1:
        raise MeshsmoothError(f"scalars must be one-dimensional, got shape {s.shape}")
    if on == "auto":
        if len(s) == n_vertices == n_faces:
            raise MeshsmoothError(
                f"scalars of length {len(s)} could be per vertex or per face; pass on='vertices' or 'faces'"
            )
        on = "vertices" if len(s) == n_vertices else "faces" if len(s) == n_faces else "neither"
    expected = {"vertices": n_vertices, "faces": n_faces}
    if on not in expected and on != "neither":
        raise MeshsmoothError(f"scalars_on must be 'auto', 'vertices' or 'faces', got {on!r}")
    if on == "neither" or len(s) != expected[on]:
        raise MeshsmoothError(
            f"scalars have length {len(s)}; expected {n_vertices} (per vertex) or {n_faces} (per face)"
        )
    bad = ~np.isfinite(s)
    if bad.any():
        i = int(np.flatnonzero(bad)[0])
        raise MeshsmoothError(f"scalar {i} (per {on[:-1] if on == 'faces' else 'vertex'}) is {s[i]}")
    return s[np.asarray(F)].mean(axis=1) if on == "vertices" else s.copy()


def face_colors(intensity, *, scalars=None, cmap="viridis", vmin=None, vmax=None,
                shading: float = 1.0, color=BASE_COLOR) -> np.ndarray:
    """RGBA colour of each face from its light intensity and an optional scalar value.

    Parameters
    ----------
    intensity : (m,) array
        Output of :func:`lambert`, in [0, 1].
    scalars : (m,) array, optional
        Per-face values mapped through ``cmap`` with limits ``vmin``/``vmax`` (default:
        the range of the values); values outside are clipped to the ends of the colormap.
    cmap : str or matplotlib Colormap
    shading : float
        Strength of the shading in [0, 1]: the colour is multiplied by
        ``1 - shading * (1 - intensity)``; 0 gives the unshaded colour.
    color : colour
        Surface colour when ``scalars`` is None.

    Returns
    -------
    (m, 4) float array
    """
    import matplotlib
    from matplotlib.colors import Normalize, to_rgba

    if not 0.0 <= shading <= 1.0:
        raise MeshsmoothError(f"shading must lie in [0, 1], got {shading}")
    k = 1.0 - shading * (1.0 - np.asarray(intensity, float))
    if scalars is None:
        rgba = np.tile(np.array(to_rgba(color)), (len(k), 1))
    else:
        s = np.asarray(scalars, float)
        lo = float(s.min()) if vmin is None and len(s) else vmin
        hi = float(s.max()) if vmax is None and len(s) else vmax
        if lo is not None and hi is not None and hi < lo:
            raise MeshsmoothError(f"vmax ({hi}) is smaller than vmin ({lo})")
        cm = matplotlib.colormaps[cmap] if isinstance(cmap, str) else cmap
        rgba = np.array(cm(Normalize(lo, hi, clip=True)(s)), dtype=float).reshape(-1, 4)
    rgba[:, :3] *= k[:, None]
    return rgba


def new_axes(*, figsize=(4.0, 4.0), dpi: int = 120, title_space: float = 0.0):
    """A figure with one empty axes on matplotlib's Agg canvas (no pyplot, no display).

    The axes fill the figure but for ``title_space`` inches left free at the top.
    """
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=figsize, dpi=dpi, facecolor=BACKGROUND)
    FigureCanvasAgg(fig)
    return fig.add_axes((0.0, 0.0, 1.0, 1.0 - title_space / figsize[1]))


def _auto_edge_width(ax, view: View, tri_xy: np.ndarray) -> float:
    """A wireframe line width (points) of about a tenth of the median drawn edge length."""
    if len(tri_xy) == 0:
        return 0.25
    box = ax.get_position()
    fig_w, fig_h = ax.figure.get_size_inches()
    xmin, xmax, ymin, ymax = view.extent
    # with an equal aspect, one world unit spans the smaller of the two scales
    points_per_unit = 72.0 * min(box.width * fig_w / (xmax - xmin), box.height * fig_h / (ymax - ymin))
    edge = np.linalg.norm(tri_xy[:, 1] - tri_xy[:, 0], axis=1)
    return float(np.clip(0.1 * np.median(edge) * points_per_unit, 0.05, 0.3))


#: Width (points) of the outline each filled face gets in its own colour, closing the
#: hairline gaps between neighbouring faces drawn without antialiasing.
FACE_EDGE_WIDTH = 0.3


def _raster_image(P: np.ndarray, colors: np.ndarray, shape: tuple, dpi: float) -> np.ndarray:
    """Faces (k, 3, 2) in image coordinates (columns, rows from the top), back to front,
    filled into an RGBA image of ``shape`` (rows, columns) as the collection of
    :func:`render_mesh` would draw them on Agg at ``dpi`` (pixel centres covered by the face
    or its outline)."""
    from ..kernels.raster import fill_triangles

    rgba = np.floor(np.clip(colors, 0.0, 1.0) * 255.0 + 0.5).astype(np.uint8)  # as Agg's rgba8
    image = np.zeros((max(shape[0], 1), max(shape[1], 1), 4), dtype=np.uint8)
    fill_triangles(P, rgba, image, grow=0.5 * FACE_EDGE_WIDTH * dpi / 72.0)
    return image


def _draw_raster(ax, tri_xy: np.ndarray, colors: np.ndarray) -> None:
    """Faces (k, 3, 2) in screen coordinates, back to front, filled into one image that
    covers the whole pixels under the axes (:func:`_raster_image`)."""
    ax.apply_aspect()
    box = ax.bbox  # display pixels, origin bottom left
    x0, y0 = int(np.floor(box.x0)), int(np.floor(box.y0))
    x1, y1 = int(np.ceil(box.x1)), int(np.ceil(box.y1))
    d = ax.transData.transform(tri_xy.reshape(-1, 2)).reshape(-1, 3, 2)
    P = np.stack([d[..., 0] - x0, y1 - d[..., 1]], axis=-1)  # columns, rows from the top
    image = _raster_image(P, colors, (y1 - y0, x1 - x0), ax.figure.dpi)
    (left, bottom), (right, top) = ax.transData.inverted().transform([[x0, y0], [x1, y1]])
    ax.imshow(image, extent=(left, right, bottom, top), origin="upper",
              interpolation="nearest", resample=False)


def _drawn_faces(V, F, view: View | None, *, scalars, scalars_on, cmap, vmin, vmax, shading,
                 ambient, color, cull: bool, wireframe: bool = False):
    """What :func:`render_mesh` draws: the view (framed), the visible faces' projected
    corners (k, 3, 2), back to front, and their colours (k, 4), those of the filled surface
    or, with ``wireframe``, the nearly white ones under the edges (the colour options are
    then not used)."""
    if isinstance(V, Mesh) and F is None:
        V, F = V.V, V.F
    V, F = validate_arrays(_as_points(V), F)
    s = None if scalars is None else face_scalars(scalars, len(V), len(F), F, on=scalars_on)
    if view is None:
        view = fit_view([V])
    elif view.extent is None:
        view = replace(view, extent=_fit_extent(V, view, 0.03))
    xy, depth = project(V, view)
    order = visible_faces(V, F, view, cull=cull, xy=xy, depth=depth)
    Fo = F[order]
    n = face_normals(V, Fo)
    if view.distance is not None or not cull:
        # normals of faces seen from behind are flipped so that both sides are lit alike
        to_eye = (view.camera_position() - V[Fo[:, 0]]) if view.distance is not None else view.basis()[2]
        n *= np.where(np.einsum("ij,ij->i", n, np.broadcast_to(to_eye, n.shape)) < 0, -1.0, 1.0)[:, None]
    intensity = lambert(n, view.light_direction(), ambient=ambient)
    if wireframe:
        return view, xy[Fo], face_colors(intensity, color=(1.0, 1.0, 1.0),
                                         shading=0.25 * shading)
    colors = face_colors(intensity, scalars=None if s is None else s[order], cmap=cmap,
                         vmin=vmin if vmin is not None or s is None else float(s.min()),
                         vmax=vmax if vmax is not None or s is None else float(s.max()),
                         shading=shading, color=color)
    return view, xy[Fo], colors


#: Gap (points) between a panel's top and its title's baseline, as matplotlib's axes titles.
TITLE_PAD = 6.0


#: The label of the axes that holds a figure's panels (:func:`render_panel`).
PANELS_LABEL = "meshsmooth panels"


def _panel_axes(fig):
    """The figure's one axes for panels, made on first use: it spans the figure, its data
    units are the figure's pixels at ``fig.dpi``, and it draws nothing but its images."""
    for ax in fig.axes:
        if ax.get_label() == PANELS_LABEL:
            return ax
    W, H = fig.get_size_inches() * fig.dpi
    ax = fig.add_axes((0.0, 0.0, 1.0, 1.0), label=PANELS_LABEL)
    ax.set_axis_off()
    ax.set_autoscale_on(False)
    ax.set_xlim(0.0, W)
    ax.set_ylim(0.0, H)
    return ax


def render_panel(fig, box, V, F, *, view: View, scalars=None, scalars_on: str = "auto",
                 cmap="viridis", vmin=None, vmax=None, shading: float = 1.0,
                 ambient: float = 0.3, color=BASE_COLOR, cull: bool = True,
                 title: str | None = None, title_size: float = 10.0) -> None:
    """Draw a filled mesh into the rectangle ``box`` of ``fig`` as one image, without an
    axes of its own.

    What :func:`render_mesh` with ``raster=True`` draws into axes of that rectangle (the
    view's extent fitted into it at an equal aspect, centred; the title above it): the
    image covers whole pixels of the figure at ``fig.dpi`` and is placed in one axes that
    spans the figure and holds every panel (:data:`PANELS_LABEL`); the title is figure
    text. A figure of many panels then needs one axes instead of one per panel, whose
    creation and drawing took most of its time. Saved at ``fig.dpi`` the pixels are those
    of the axes drawing; at another resolution (or with a tight box) the images are
    resampled like any axes image.

    Parameters
    ----------
    fig : matplotlib Figure
    box : (left, bottom, width, height)
        In figure fractions, as ``Figure.add_axes`` takes them.
    V, F, view, scalars, scalars_on, cmap, vmin, vmax, shading, ambient, color, cull, title,
    title_size
        As :func:`render_mesh`; ``view`` must have an extent.
    """
    view, tri_xy, colors = _drawn_faces(
        V, F, view, scalars=scalars, scalars_on=scalars_on, cmap=cmap, vmin=vmin, vmax=vmax,
        shading=shading, ambient=ambient, color=color, cull=cull)
    W, H = fig.get_size_inches() * fig.dpi
    left, bottom, width, height = box
    xmin, xmax, ymin, ymax = view.extent
    # the box an equal aspect leaves (anchored at its centre), in pixels
    bw, bh = width * W, height * H
    scale = min(bw / (xmax - xmin), bh / (ymax - ymin))
    w, h = scale * (xmax - xmin), scale * (ymax - ymin)
    bx0, by0 = left * W + 0.5 * (bw - w), bottom * H + 0.5 * (bh - h)
    x0, y0 = int(np.floor(bx0)), int(np.floor(by0))
    x1, y1 = int(np.ceil(bx0 + w)), int(np.ceil(by0 + h))
    dx = bx0 + (tri_xy[..., 0] - xmin) * scale
    dy = by0 + (tri_xy[..., 1] - ymin) * scale
    P = np.stack([dx - x0, y1 - dy], axis=-1)  # columns, rows from the top
    image = _raster_image(P, colors, (y1 - y0, x1 - x0), fig.dpi)
    _panel_axes(fig).imshow(image, extent=(x0, x0 + image.shape[1], y0, y0 + image.shape[0]),
                            origin="upper", interpolation="nearest", resample=False,
                            aspect="auto")
    if title:
        fig.text((bx0 + 0.5 * w) / W, (by0 + h + TITLE_PAD * fig.dpi / 72.0) / H, title,
                 fontsize=title_size, ha="center", va="baseline")


def render_mesh(V, F, *, ax=None, view: View | None = None, scalars=None, scalars_on: str = "auto",
                cmap="viridis", vmin=None, vmax=None, shading: float = 1.0, ambient: float = 0.3,
                color=BASE_COLOR, wireframe: bool = False, edge_color=(0.12, 0.12, 0.16),
                edge_width: float | None = None, cull: bool = True, title: str | None = None,
                title_size: float = 10.0, raster: bool = False):
    """Draw a triangle mesh into matplotlib axes.

    Parameters
    ----------
    V : (n, 3) array_like or Mesh
        Vertex positions (a Mesh gives its own faces when ``F`` is None).
    F : (m, 3) int array_like or None
        Consistently oriented triangles (counter-clockwise seen from outside).
    ax : matplotlib Axes, optional
        Target axes (its limits, aspect and frame are set); a new Agg figure otherwise.
    view : View, optional
        Default: :func:`fit_view` of ``V``. With ``extent`` None the mesh is framed.
    scalars : (n,) or (m,) array_like, optional
        A field coloured through ``cmap`` (see :func:`face_scalars`, :func:`face_colors`);
        ``vmin``/``vmax`` fix the colour scale, so that several panels share one.
    shading, ambient, color
        See :func:`face_colors` and :func:`lambert`.
    wireframe : bool
        Draw the edges of the visible faces (hidden lines removed) over nearly white faces.
    edge_color, edge_width
        Colour and width (points) of the wireframe edges; the default width follows the
        drawn size of the edges (between 0.05 and 0.3 points), so that dense meshes do not
        turn black.
    cull : bool
        Drop the faces turned away from the camera (see :func:`visible_faces`).
    title : str, optional
    raster : bool
        Fill the faces into one image of the axes' pixels (:mod:`meshsmooth.kernels.raster`)
        instead of drawing a ``PolyCollection``: the same pixels, to a pixel along the
        outline of the mesh, for a small part of the drawing time of a large mesh. Takes
        effect for the filled surface; a wireframe is always drawn as a collection. The
        image is made for the figure's resolution (``figure.dpi``): save the figure at it.

    Returns
    -------
    matplotlib Axes
        The axes; its last collection is the drawn ``PolyCollection`` (its last image the
        drawn ``AxesImage`` with ``raster``).
    """
    from matplotlib.collections import PolyCollection

    view, tri_xy, colors = _drawn_faces(
        V, F, view, scalars=scalars, scalars_on=scalars_on, cmap=cmap, vmin=vmin, vmax=vmax,
        shading=shading, ambient=ambient, color=color, cull=cull, wireframe=wireframe)
    if ax is None:
        ax = new_axes(title_space=0.3 if title else 0.0)
    if wireframe:
        if edge_width is None:
            edge_width = _auto_edge_width(ax, view, tri_xy)
        coll = PolyCollection(tri_xy, facecolors=colors, edgecolors=[edge_color],
                              linewidths=edge_width, antialiaseds=True)
    else:
        coll = None if raster else PolyCollection(tri_xy, facecolors=colors, edgecolors="face",
                                                  linewidths=FACE_EDGE_WIDTH,
                                                  antialiaseds=False)
    xmin, xmax, ymin, ymax = view.extent
    ax.set_xlim(xmin, xmax)
    ax.set_ylim(ymin, ymax)
    ax.set_aspect("equal")
    if coll is None:
        _draw_raster(ax, tri_xy, colors)
        ax.set_xlim(xmin, xmax)  # the image's extent is a whole number of pixels
        ax.set_ylim(ymin, ymax)
    else:
        ax.add_collection(coll)
    ax.set_axis_off()
    if title:
        # y given: the title sits on the axes (nothing of an axis-less panel is above it),
        # without matplotlib measuring the hidden axes to place it
        ax.set_title(title, fontsize=title_size, y=1.0)
    return ax
