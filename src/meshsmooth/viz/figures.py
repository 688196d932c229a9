"""The figures of the comparison study, after Belyaev and Ohtake's paper.

* :func:`plot_error_curves` — E_v and E_n against the iteration t, or against t/τ (Figs. 4, 7);
* :func:`render_comparison_grid` — every method's result after τ and 5τ iterations beside the
  reference and the noisy mesh (Figs. 8, 9);
* :func:`render_error_maps` — results coloured by their per-vertex distance or per-face normal
  deviation from the reference, on one colour scale (Fig. 2);
* :func:`render_model_overview` — a model, its wireframe and its noisy version (Fig. 5).

Each ``render_*``/``plot_*`` function writes one PNG atomically and returns its path; the
matching ``*_figure`` function returns the matplotlib figure instead (drawn on the Agg
canvas, without pyplot), for embedding or inspection.

References
----------
A. Belyaev and Y. Ohtake, "A Comparison of Mesh Smoothing Methods", Figs. 2, 4, 5, 7, 8, 9.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from ..atomic import atomic_path
from ..errors import MeshsmoothError
from ..mesh import as_mesh
from ..methods import registry
from ..methods.style import PlotStyle
from ..tau import curve_argmin, iteration_at
from .render import View, face_scalars, fit_view, render_mesh, render_panel

__all__ = [
    "MethodStyle",
    "plot_error_curves",
    "error_curves_figure",
    "render_comparison_grid",
    "comparison_grid_figure",
    "render_error_maps",
    "error_maps_figure",
    "render_model_overview",
    "model_overview_figure",
    "save_figure",
]

DPI = 120

#: PNG encoder options of :func:`save_figure`: zlib level 1 (PIL's default is 6) encodes the
#: report's figures several times faster, for files about a fifth larger.
PNG_OPTIONS = {"compress_level": 1}


#: How a method is drawn (marker, symbol, label, colour); each method states its own
#: (:attr:`meshsmooth.Smoother.style`), the paper's marks for its five: ○ Laplacian, × mean
#: curvature flow, □ Taubin, △ bilaplacian, + mean filtering on mesh normals.
MethodStyle = PlotStyle

_LINESTYLES = ["-", "--", "-.", ":"]
_FIELDS = {
    "E_v": ("distance to the reference surface", "vertices"),
    "E_n": ("normal deviation |n(T) \u2212 n(T\u2032)|", "faces"),
}


def save_figure(fig, path, *, dpi: int = DPI) -> Path:
    """Write ``fig`` as a PNG to ``path`` atomically (temporary file, then rename)."""
    path = Path(path)
    with atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=dpi, format="png", facecolor="white", pil_kwargs=PNG_OPTIONS)
    return path


def _new_figure(width: float, height: float, dpi: int = DPI):
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(width, height), dpi=dpi, facecolor="white")
    FigureCanvasAgg(fig)
    return fig


def _style(method) -> MethodStyle:
    """The style of a method name: its class's, or one derived from the name (never fails,
    so that results of a method that is not installed can still be drawn)."""
    return registry.style(method)


def _require(d, keys, where: str):
    if not isinstance(d, dict):
        raise MeshsmoothError(f"{where} must be a dict, got {type(d).__name__}")
    missing = [k for k in keys if k not in d]
    if missing:
        raise MeshsmoothError(f"{where} lacks {', '.join(map(repr, missing))}")


def _finite_curve(values, where: str) -> np.ndarray:
    try:
        v = np.asarray(values, dtype=float)
    except (TypeError, ValueError):
        raise MeshsmoothError(f"{where} is not a list of numbers") from None
    if v.ndim != 1 or len(v) == 0:
        raise MeshsmoothError(f"{where} must be a non-empty list of numbers, got shape {v.shape}")
    bad = ~np.isfinite(v)
    if bad.any():
        i = int(np.flatnonzero(bad)[0])
        raise MeshsmoothError(f"{where} is {v[i]} at t = {i}")
    return v


def _variant_styles(methods) -> list[tuple[str, str]]:
    """(colour, linestyle) per curve: repeated methods get other dashes and shades."""
    from matplotlib.colors import to_rgb

    seen: dict = {}
    out = []
    for m in methods:
        i = seen.get(m, 0)
        seen[m] = i + 1
        base = np.array(to_rgb(_style(m).color))
        shade = base * (1 - 0.3 * (i % 3)) if i % 2 == 0 else base + (1 - base) * 0.35
        out.append((tuple(np.clip(shade, 0, 1)), _LINESTYLES[i % len(_LINESTYLES)]))
    return out


def error_curves_figure(curves, *, x: str = "t", yscale: str = "linear", title: str | None = None,
                        dpi: int = DPI):
    """The figure of :func:`plot_error_curves` (see there)."""
    if x not in ("t", "tau"):
        raise MeshsmoothError(f"x must be 't' or 'tau', got {x!r}")
    if yscale not in ("linear", "log"):
        raise MeshsmoothError(f"yscale must be 'linear' or 'log', got {yscale!r}")
    if not curves:
        raise MeshsmoothError("no curves to plot")
    checked = []
    for i, c in enumerate(curves):
        where = f"curve {i}"
        _require(c, ("label", "method", "E_v", "E_n") + (("tau",) if x == "tau" else ()), where)
        where = f"curve {i} ({c['label']!r})"
        Ev = _finite_curve(c["E_v"], f"{where} E_v")
        En = _finite_curve(c["E_n"], f"{where} E_n")
        if len(Ev) != len(En):
            raise MeshsmoothError(f"{where}: E_v has {len(Ev)} values but E_n has {len(En)}")
        tau = c.get("tau")
        if x == "tau" and not (isinstance(tau, (int, float, np.number)) and math.isfinite(tau) and tau > 0):
            raise MeshsmoothError(f"{where}: tau = {tau!r}; plotting against t/\u03c4 needs tau > 0")
        checked.append((str(c["label"]), c["method"], Ev, En, tau, c.get("auto")))

    legend_rows = math.ceil((len(checked) + 1) / 4)
    height = 4.0 + 0.22 * legend_rows + (0.3 if title else 0.0)
    fig = _new_figure(11.0, height, dpi)
    axes = fig.subplots(1, 2)
    fig.subplots_adjust(left=0.07, right=0.985, top=1 - (0.65 if title else 0.35) / height,
                        wspace=0.22, bottom=(0.62 + 0.22 * legend_rows) / height)
    styles = _variant_styles([m for _, m, *_ in checked])
    for ax, which, tex, eq in ((axes[0], 0, "$E_v$", 4), (axes[1], 1, "$E_n$", 5)):
        for (label, method, Ev, En, tau, auto), (color, ls) in zip(checked, styles):
            _draw_curve(ax, (Ev, En)[which], tau if x == "tau" else None,
                        _style(method).marker, color, ls, label, auto=auto)
        ax.set_yscale(yscale)
        ax.set_xlabel("k = t / \u03c4" if x == "tau" else "iteration t")
        ax.set_ylabel(tex, rotation=0, labelpad=12)
        ax.set_title(f"{tex} (eq. {eq})", fontsize=11)
        ax.grid(True, color="0.9", linewidth=0.6)
        ax.set_xlim(left=0)
        if x == "tau":
            from matplotlib.ticker import MaxNLocator

            ax.xaxis.set_major_locator(MaxNLocator(integer=True))
    from matplotlib.lines import Line2D

    handles, labels = axes[0].get_legend_handles_labels()
    handles.append(Line2D([], [], linestyle="none", marker="*", markersize=11, color="0.5",
                          markeredgecolor="black"))
    labels.append("minimum of the curve")
    if any(c[5] is not None for c in checked):
        handles.append(Line2D([], [], linestyle="none", marker=AUTO_MARKER, markersize=11,
                              color="0.3"))
        labels.append("automatic stop (no reference)")
    fig.legend(handles, labels, loc="lower center", ncol=min(4, len(labels)), fontsize=9,
               frameon=False, borderaxespad=0.3)
    if title:
        fig.suptitle(title, fontsize=12)
    return fig


#: the mark of the automatic stop's iteration on a curve (meshsmooth.autostop)
AUTO_MARKER = "$a$"


def _draw_curve(ax, values, tau, marker, color, linestyle, label, *, auto=None):
    """One curve against t (tau None) or sampled at t = round(kτ) against k; ``auto``, the
    automatic stop's iteration, is marked on it."""
    open_marker = marker in "os^"
    mstyle = dict(marker=marker, markersize=6.5, markeredgewidth=1.3, color=color,
                  markerfacecolor="white" if open_marker else color, linestyle=linestyle,
                  linewidth=1.4, label=label)
    t_min = curve_argmin(values, rtol=0)
    if tau is None:
        ax.plot(np.arange(len(values)), values, markevery=max(1, len(values) // 12), **mstyle)
        x_min = t_min
    else:
        k = np.arange(int((len(values) - 1) / tau) + 2)
        t = np.array([iteration_at(kk, tau) for kk in k])
        k, t = k[t < len(values)], t[t < len(values)]
        ax.plot(k, values[t], **mstyle)
        x_min = t_min / tau
    ax.plot([x_min], [values[t_min]], linestyle="none", marker="*", markersize=12, color=color,
            markeredgecolor="black", markeredgewidth=0.8, zorder=5)
    if auto is not None and 0 <= auto < len(values):
        ax.plot([auto if tau is None else auto / tau], [values[auto]], linestyle="none",
                marker=AUTO_MARKER, markersize=11, color=color, zorder=6)


def plot_error_curves(curves, path, *, x: str = "t", yscale: str = "linear",
                      title: str | None = None, dpi: int = DPI) -> Path:
    """E_v and E_n of several smoothing runs, side by side, written as a PNG.

    Parameters
    ----------
    curves : list of dict
        Each with ``label`` (str), ``method`` (a method name: its marker and colour, see
        :func:`meshsmooth.methods.registry.style`), ``E_v`` and ``E_n`` (lists indexed
        by the iteration t, t = 0 first) and ``tau`` (eq. 6; needed for ``x="tau"``).
    path : str or Path
        The PNG to write.
    x : {"t", "tau"}
        "t": against the iteration number (Fig. 4). "tau": against k = t/τ, each curve in
        its own unit τ, marked at k = 0, 1, 2, ... with the values at t = round(kτ) (halves
        rounded up, as :func:`meshsmooth.study.protocol.iteration_at`), as in Fig. 7.
    yscale : {"linear", "log"}
    title : str, optional
    dpi : int

    Returns
    -------
    Path
        ``path``.

    Notes
    -----
    Methods keep the paper's marks (○ Laplacian, × mean curvature flow, □ Taubin,
    △ bilaplacian, + normal mean filter); several curves of one method (such as Taubin with
    different weights) get different dashes and shades. A star marks each curve's minimum.
    """
    fig = error_curves_figure(curves, x=x, yscale=yscale, title=title, dpi=dpi)
    return save_figure(fig, path, dpi=dpi)


def _vf(obj, where: str) -> tuple[np.ndarray, np.ndarray]:
    mesh = as_mesh(obj, where)
    return mesh.V, mesh.F


def _panel_layout(nrows: int, ncols: int, view: View, *, panel_width: float, title_lines: int,
                  colorbar: bool = False, dpi: int = DPI):
    """A figure of ``nrows x ncols`` equal panels shaped like the view, and the rectangle of
    each panel (``(left, bottom, width, height)`` in figure fractions, an (nrows, ncols)
    object array)."""
    xmin, xmax, ymin, ymax = view.extent
    aspect = float(np.clip((ymax - ymin) / (xmax - xmin), 0.4, 2.0))
    pw, ph = panel_width, panel_width * aspect
    th = 0.08 + 0.2 * title_lines  # title band above each panel, inches
    gap, cb = 0.08, (0.8 if colorbar else 0.0)  # colour bar band below the panels
    W = ncols * pw + (ncols + 1) * gap
    H = nrows * (ph + th) + gap + cb
    fig = _new_figure(W, H, dpi)
    boxes = np.empty((nrows, ncols), dtype=object)
    for r in range(nrows):
        for c in range(ncols):
            left = gap + c * (pw + gap)
            bottom = H - (r + 1) * (ph + th)
            boxes[r, c] = (left / W, bottom / H, pw / W, ph / H)
    return fig, boxes


def _panel_grid(nrows: int, ncols: int, view: View, *, panel_width: float, title_lines: int,
                colorbar: bool = False, dpi: int = DPI):
    """:func:`_panel_layout` with an axes in each panel."""
    fig, boxes = _panel_layout(nrows, ncols, view, panel_width=panel_width,
                               title_lines=title_lines, colorbar=colorbar, dpi=dpi)
    axes = np.empty(boxes.shape, dtype=object)
    for index, box in np.ndenumerate(boxes):
        axes[index] = fig.add_axes(box)
    return fig, axes


def _title(style: MethodStyle | None, label: str, *lines) -> str:
    head = f"({style.symbol}) {label}" if style else label
    return "\n".join([head, *lines])


def _iterations_text(multiple: int, tau, shown: int | None = None) -> str:
    """'τ = 12', '5τ = 60', or 'τ = 12.5 (t = 13)' when the multiple is not whole;
    '5τ = 405 (t = 300, the last)' when the run stopped before it (``shown`` given)."""
    name = "\u03c4" if multiple == 1 else f"{multiple}\u03c4"
    if tau is None:
        return f"{name} iterations"
    value = multiple * float(tau)
    t = iteration_at(multiple, float(tau))
    if shown is not None and shown != t:
        return f"{name} = {value:g} (t = {shown}, the last)"
    return f"{name} = {t}" if value == t else f"{name} = {value:g} (t = {t})"


def comparison_grid_figure(reference, noisy, results, *, elevation: float = 25.0,
                           azimuth: float = -60.0, up: str = "z", distance: float | None = None,
                           panel_width: float = 2.7, dpi: int = DPI):
    """The figure of :func:`render_comparison_grid` (see there)."""
    Vr, Fr = _vf(reference, "reference")
    Vn, Fn = _vf(noisy, "noisy")
    if not results:
        raise MeshsmoothError("no results to show")
    rows = []
    for i, r in enumerate(results):
        _require(r, ("label", "V_tau", "V_5tau", "F"), f"result {i}")
        style = _style(r["method"]) if "method" in r else None
        rows.append((str(r["label"]), style, np.asarray(r["V_tau"], float),
                     np.asarray(r["V_5tau"], float), np.asarray(r["F"]), r.get("tau"),
                     r.get("t_tau"), r.get("t_5tau")))
    view = fit_view([Vr, Vn] + [a for row in rows for a in row[2:4]], elevation=elevation,
                    azimuth=azimuth, up=up, distance=distance)
    fig, boxes = _panel_layout(2, len(rows) + 1, view, panel_width=panel_width,
                               title_lines=2, dpi=dpi)
    render_panel(fig, boxes[0, 0], Vr, Fr, view=view, title="reference\n")
    render_panel(fig, boxes[1, 0], Vn, Fn, view=view, title="noisy\n")
    for c, (label, style, V1, V5, F, tau, t1, t5) in enumerate(rows, start=1):
        render_panel(fig, boxes[0, c], V1, F, view=view,
                     title=_title(style, label, _iterations_text(1, tau, t1)))
        render_panel(fig, boxes[1, c], V5, F, view=view,
                     title=_title(style, label, _iterations_text(5, tau, t5)))
    return fig


def render_comparison_grid(reference, noisy, results, path, *, elevation: float = 25.0,
                           azimuth: float = -60.0, up: str = "z", distance: float | None = None,
                           panel_width: float = 2.7, dpi: int = DPI) -> Path:
    """Every method's result after τ and after 5τ iterations, in one picture (Figs. 8, 9).

    The first column shows the reference (top) and the noisy mesh (bottom); each further
    column one method, after τ iterations (top) and 5τ iterations (bottom). All panels share
    one view and frame.

    Parameters
    ----------
    reference, noisy : Mesh or (V, F) pair
    results : list of dict
        Each with ``label``, ``V_tau`` and ``V_5tau`` ((n, 3) positions after τ and 5τ
        iterations) and ``F``; optionally ``method`` (a method name, adds
        the paper's mark to the title), ``tau`` (shown as "τ = 12" / "5τ = 60") and
        ``t_tau`` / ``t_5tau``, the iterations actually shown when they differ from round(τ)
        and round(5τ) (a run stopped earlier).
    path : str or Path
    elevation, azimuth, up, distance
        The camera (see :class:`~meshsmooth.viz.render.View`).
    panel_width : float
        Width of one panel, inches.
    dpi : int

    Returns
    -------
    Path
    """
    fig = comparison_grid_figure(reference, noisy, results, elevation=elevation, azimuth=azimuth,
                                 up=up, distance=distance, panel_width=panel_width, dpi=dpi)
    return save_figure(fig, path, dpi=dpi)


def error_maps_figure(results, *, field: str = "E_v", cmap: str = "viridis", vmin: float = 0.0,
                      vmax: float | None = None, percentile: float = 99.0, shading: float = 0.55,
                      elevation: float = 25.0, azimuth: float = -60.0, up: str = "z",
                      distance: float | None = None, ncols: int = 4, panel_width: float = 3.0,
                      dpi: int = DPI):
    """The figure of :func:`render_error_maps` (see there)."""
    if field not in _FIELDS:
        raise MeshsmoothError(f"field must be 'E_v' or 'E_n', got {field!r}")
    if not results:
        raise MeshsmoothError("no results to show")
    if not 0 < percentile <= 100:
        raise MeshsmoothError(f"percentile must lie in (0, 100], got {percentile}")
    label_text, prefer = _FIELDS[field]
    panels = []
    for i, r in enumerate(results):
        _require(r, ("label", "V", "F", "values"), f"result {i}")
        where = f"result {i} ({r['label']!r})"
        style = _style(r["method"]) if "method" in r else None
        V, F = np.asarray(r["V"], float), np.asarray(r["F"])
        on = prefer if len(V) == len(F) else "auto"
        try:
            s = face_scalars(r["values"], len(V), len(F), F, on=on)
        except MeshsmoothError as exc:
            raise MeshsmoothError(f"{where}: {exc}") from None
        panels.append((str(r["label"]), style, V, F, s))
    pooled = np.concatenate([p[4] for p in panels])
    hi = float(np.percentile(pooled, percentile)) if vmax is None else float(vmax)
    if not hi > vmin:
        hi = vmin + max(abs(vmin), 1.0) * 1e-9 if pooled.max() <= vmin else float(pooled.max())
    view = fit_view([p[2] for p in panels], elevation=elevation, azimuth=azimuth, up=up,
                    distance=distance)
    ncols = max(1, min(ncols, len(panels)))
    nrows = math.ceil(len(panels) / ncols)
    fig, boxes = _panel_layout(nrows, ncols, view, panel_width=panel_width, title_lines=1,
                               colorbar=True, dpi=dpi)
    for box, (label, style, V, F, s) in zip(boxes.ravel(), panels):
        render_panel(fig, box, V, F, view=view, scalars=s, scalars_on="faces", cmap=cmap,
                     vmin=vmin, vmax=hi, shading=shading, title=_title(style, label))
    import matplotlib
    from matplotlib.cm import ScalarMappable
    from matplotlib.colors import Normalize

    W, H = fig.get_size_inches()
    width = min(0.6 * W, 4.5)
    cax = fig.add_axes(((W - width) / (2 * W), 0.42 / H, width / W, 0.13 / H))
    extend = "max" if pooled.max() > hi else "neither"
    if pooled.min() < vmin:
        extend = "both" if extend == "max" else "min"
    cb = fig.colorbar(ScalarMappable(Normalize(vmin, hi), matplotlib.colormaps[cmap]), cax=cax,
                      orientation="horizontal", extend=extend)
    cb.set_label(f"{label_text} ({field} field)", fontsize=9)
    cb.ax.tick_params(labelsize=8)
    return fig


def render_error_maps(results, path, *, field: str = "E_v", cmap: str = "viridis",
                      vmin: float = 0.0, vmax: float | None = None, percentile: float = 99.0,
                      shading: float = 0.55, elevation: float = 25.0, azimuth: float = -60.0,
                      up: str = "z", distance: float | None = None, ncols: int = 4,
                      panel_width: float = 3.0, dpi: int = DPI) -> Path:
    """Results coloured by their error against the reference, on one colour scale (Fig. 2).

    Parameters
    ----------
    results : list of dict
        Each with ``label``, ``V`` (n, 3), ``F`` (m, 3) and ``values``: per-vertex
        distances to the reference (length n, the field of E_v, eq. 4) or per-face normal
        deviations (length m, the field of E_n, eq. 5), detected by length (when n == m,
        ``field`` decides); optionally ``method`` for the paper's mark in the title.
        Per-vertex values are averaged over each face.
    path : str or Path
    field : {"E_v", "E_n"}
        Names the colour bar.
    cmap : str
    vmin, vmax : float
        The shared colour scale; ``vmax`` None takes the ``percentile`` of all values
        pooled, so that a few outliers do not wash out the picture (the colour bar then
        shows an arrow for the clipped values).
    shading : float
        Strength of the Lambert shading on the colours, in [0, 1].
    elevation, azimuth, up, distance
        The camera; all panels share one view and frame.
    ncols : int
        Panels per row.
    panel_width : float
        Inches.
    dpi : int

    Returns
    -------
    Path
    """
    fig = error_maps_figure(results, field=field, cmap=cmap, vmin=vmin, vmax=vmax,
                            percentile=percentile, shading=shading, elevation=elevation,
                            azimuth=azimuth, up=up, distance=distance, ncols=ncols,
                            panel_width=panel_width, dpi=dpi)
    return save_figure(fig, path, dpi=dpi)


def model_overview_figure(reference, noisy=None, *, elevation: float = 25.0,
                          azimuth: float = -60.0, up: str = "z", distance: float | None = None,
                          panel_width: float = 3.2, dpi: int = DPI):
    """The figure of :func:`render_model_overview` (see there)."""
    Vr, Fr = _vf(reference, "reference")
    shown = [(Vr, Fr, False, "model"), (Vr, Fr, True, "wireframe")]
    if noisy is not None:
        Vn, Fn = _vf(noisy, "noisy")
        shown.append((Vn, Fn, False, "noise added"))
    view = fit_view([s[0] for s in shown], elevation=elevation, azimuth=azimuth, up=up,
                    distance=distance)
    fig, axes = _panel_grid(1, len(shown), view, panel_width=panel_width, title_lines=1, dpi=dpi)
    for ax, (V, F, wire, title) in zip(axes.ravel(), shown):
        render_mesh(V, F, ax=ax, view=view, wireframe=wire, title=title)
    return fig


def render_model_overview(reference, path, noisy=None, *, elevation: float = 25.0,
                          azimuth: float = -60.0, up: str = "z", distance: float | None = None,
                          panel_width: float = 3.2, dpi: int = DPI) -> Path:
    """A model, its wireframe and (optionally) its noisy version side by side (Fig. 5).

    Parameters
    ----------
    reference : Mesh or (V, F) pair
    path : str or Path
    noisy : Mesh or (V, F) pair, optional
    elevation, azimuth, up, distance, panel_width, dpi
        As in :func:`render_comparison_grid`.

    Returns
    -------
    Path
    """
    fig = model_overview_figure(reference, noisy, elevation=elevation, azimuth=azimuth, up=up,
                                distance=distance, panel_width=panel_width, dpi=dpi)
    return save_figure(fig, path, dpi=dpi)
