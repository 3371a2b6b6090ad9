"""Optional pictures of what the planner sees and does (`pip install 'regrasp[viz]'`).

Nothing here is imported by the core: the planner runs without matplotlib. Importing
`regrasp.viz` is cheap too; matplotlib is imported only when a picture is drawn, and a
missing install raises `VizDependencyError` naming the extra to install.
"""

from __future__ import annotations

from .grasp_plot import FIGURE_SIZE_PX, VizDependencyError, plot_grasp_analysis
from .viewer import write_viewer

__all__ = ["FIGURE_SIZE_PX", "VizDependencyError", "plot_grasp_analysis", "write_viewer"]
