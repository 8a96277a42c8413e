"""Gait analysis of a walking trial (issue 30): ``mvcap gait RUN``.

The data flow, one module each:

* :mod:`~mvcap.gait.floor`: the floor plane from the trial (the up axis and the lowest foot points);
* :mod:`~mvcap.gait.contacts`: per-frame contact of each heel and forefoot (height and speed, hysteresis), and the
  heel-strike / toe-off events;
* :mod:`~mvcap.gait.cycles`: gait cycles and their spatiotemporal parameters (overground or treadmill);
* :mod:`~mvcap.gait.curves`: joint angles normalised to 0-100 % of the cycle;
* :mod:`~mvcap.gait.analysis`: a run folder in, ``RUN/gait/`` out;
* :mod:`~mvcap.gait.score`: the figures against a synthetic walk's truth (``mvcap eval``).

Hand-written rather than a library's (the choice, written down): gaitkit 1.5.0 (MIT) detects events from marker
trajectories by kinematic rules (Zeni, O'Connor, ...) that stand in for a floor the markers do not see, and ships
as a 12 MB source package with C extensions to compile; gaitalytics 0.2.2 works on C3D files through pyomeca and
xarray with its own event mapping; kineticstoolkit 0.17.0 brings PyQt5, matplotlib and scikit-learn and has no gait
metrics. mvcap has the whole body and the floor in 3D, so contact is the foot's height and speed above that floor,
which is what those rules approximate, and the parameters are their textbook definitions (Perry & Burnfield;
Robinson's symmetry index), a few lines each, on numpy.
"""

#: the files a synthetic walk's truth is written to beside gt_smpl.npz (:mod:`mvcap.synth.walk`)
GT_GAIT, GT_EVENTS = "gt_gait.npz", "gt_events.csv"
