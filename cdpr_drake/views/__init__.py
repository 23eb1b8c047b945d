"""Pictures: matplotlib figures and the Meshcat scene's helpers (no System).

* :mod:`~cdpr_drake.views.plots`: tracking, tensions, workspace slices, build layers;
* :mod:`~cdpr_drake.views.meshcat_scene`: the Meshcat server, camera, colours, boxes, point clouds.
"""
