"""Calibration on the person: refine a rig on a run's 2D keypoints, or make one from a walking person.

Lives above :mod:`mvcap.detect` and :mod:`mvcap.geometry` (it triangulates keypoints),
at the level of ``fit``; the board-based calibration is in :mod:`mvcap.calib`.
"""
