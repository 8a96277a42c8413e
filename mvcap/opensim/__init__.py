"""The OpenSim lab workflow on an mvcap run: scale a full-body model to the fitted subject, inverse kinematics
over the trial (``mvcap opensim RUN``; needs ``pip install 'mvcap[opensim]'``).

Layer: beside :mod:`mvcap.eval` (it reads a finished run directory through io/export/body and writes
RUN/opensim/); the CLI and the pipeline may import it, nothing below them does.
"""

#: default ``--max-gap`` (seconds): the longest gap without markers interpolated before IK; longer ones are left
#: out. Pose2Sim's default of 10 frames is 0.17-0.33 s at 30-60 fps. (Here, not in workflow: the CLI reads it at start-up.)
MAX_GAP_S = 0.2
#: the true angles of a synthetic capture, beside its gt_smpl.npz (written by :mod:`mvcap.synth.truth`, compared by
#: ``mvcap eval``, drawn by the report)
GT_ANGLES = "gt_joint_angles.mot"
