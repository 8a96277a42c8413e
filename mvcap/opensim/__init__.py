"""The OpenSim lab workflow on an mvcap run: scale a full-body model to the fitted subject, inverse kinematics
over the trial (``mvcap opensim RUN``; needs ``pip install 'mvcap[opensim]'``).

Layer: beside :mod:`mvcap.eval` (it reads a finished run directory through io/export/body and writes
RUN/opensim/); the CLI and the pipeline may import it, nothing below them does.
"""
