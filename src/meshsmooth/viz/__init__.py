"""Pictures of meshes and of the comparison study: a headless renderer on matplotlib (Agg).

matplotlib is imported only when a picture is drawn.
"""

from .render import View, fit_view, render_mesh

__all__ = ["View", "fit_view", "render_mesh"]
