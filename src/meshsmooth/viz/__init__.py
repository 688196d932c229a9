"""Pictures of meshes and of the comparison study: a headless renderer on matplotlib (Agg)
and a self-contained HTML report.

matplotlib is imported only when a picture is drawn.
"""

from .render import View, fit_view, render_mesh
from .report import write_report

__all__ = ["View", "fit_view", "render_mesh", "write_report"]
