"""mvcap.sync: estimating the cameras' time offsets from the person (``mvcap sync --auto``).

:mod:`~mvcap.sync.autosync` (:func:`~mvcap.sync.autosync.estimate_offsets`) reads detections and, for the
sub-frame refinement, the public triangulation API of :mod:`mvcap.geometry.triangulation`. The sync
*table* these offsets feed (per output frame, each camera's source frame) is :mod:`mvcap.io.timeline`.
"""
