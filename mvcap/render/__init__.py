"""mvcap.render: a CPU rasteriser (numba, no OpenGL) and overlay videos of a finished run.

- :mod:`mvcap.render.raster`: z-buffered triangle rasterisation in (distorted) pixel space.
- :mod:`mvcap.render.shading`: vertex normals, headlight Lambert shading, body-part colours.
- :mod:`mvcap.render.overlay`: one frame: mesh over the image, keypoint skeleton, mosaic grid.
- :mod:`mvcap.render.sink`: background-thread video encoders (PyAV h264 via write_video).
- :mod:`mvcap.render.overlays`: a run's videos: :func:`prepare_render`, :func:`render_job`, :func:`render_run`.
"""

from mvcap.render.overlay import draw_keypoints, field_of_view, mosaic, render_mesh
from mvcap.render.overlays import RenderJob, RenderSettings, RenderSummary, prepare_render, render_job, render_run
from mvcap.render.raster import Fragments, rasterize

__all__ = [
    "Fragments",
    "RenderJob",
    "RenderSettings",
    "RenderSummary",
    "draw_keypoints",
    "field_of_view",
    "mosaic",
    "prepare_render",
    "rasterize",
    "render_job",
    "render_mesh",
    "render_run",
]
