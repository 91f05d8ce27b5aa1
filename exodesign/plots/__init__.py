"""Every figure of exodesign: matplotlib is imported in this subpackage only.

One module per concern (``design``: a design's profile, tissue, force map and report; ``control``: a closed-loop run like Fig. 10;
``canvas``: the Agg canvas they draw on). Each function computes nothing it could be
given: call the library first, then plot (python-control's ``*_response`` / ``*_plot``).
"""

from .design import (
    chain_preview,
    plot_capacity,
    plot_force_map,
    plot_moment_arm,
    plot_pareto,
    plot_posture,
    plot_tissue,
    report_png,
)
from .control import cycles_png, plot_cycles, plot_run, run_png
from .device import device_pose, plot_device, plot_device_poses, plot_testbed
from .population import plot_robustness, robustness_png, size_chart_png, sweep_png
from .fabrication import KIT_FIGURES, exploded_view, kit_preview, section_view

__all__ = [
    "chain_preview",
    "plot_tissue",
    "plot_posture",
    "plot_moment_arm",
    "plot_force_map",
    "plot_capacity",
    "plot_pareto",
    "report_png",
    "plot_run",
    "run_png",
    "plot_cycles",
    "cycles_png",
    "device_pose",
    "plot_device",
    "plot_device_poses",
    "plot_testbed",
    "robustness_png",
    "plot_robustness",
    "sweep_png",
    "size_chart_png",
    "kit_preview",
    "exploded_view",
    "section_view",
    "KIT_FIGURES",
]
