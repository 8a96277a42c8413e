"""Synthetic data with known ground truth, in one place, for the tests, the benchmarks, ``mvcap synth``
and the estimator's training.

- :mod:`~mvcap.synth.motions`: procedural everyday motions on named SMPL joints (phase -> pose, and
  whole sequences), and their placement in a world frame;
- :mod:`~mvcap.synth.rigs`: look-at cameras and rings of cameras;
- :mod:`~mvcap.synth.keypoints`: a walking keypoint figure and its projection into a rig;
- :mod:`~mvcap.synth.bodies`: a body-model motion seen by a rig as detector-like 2D (noise, misses, swaps);
- :mod:`~mvcap.synth.capture`: rendered video captures (``mvcap synth``);
- :mod:`~mvcap.synth.sampler`: the estimator's on-the-fly training samples.

A layer above render and the estimator (it renders, and it draws the estimator's canonical frames),
below training, pipeline and cli; nothing in the stages imports it.
"""
