"""mvcap.export: writers (and readers where tests need them) for every output format.

Plain-array writers, one module per format:

* :mod:`~mvcap.export.smpl_npz`: ``SmplResult``, ``save_smpl_npz``, ``load_smpl_npz`` (OUT/smpl.npz)
* :mod:`~mvcap.export.obj`: ``write_obj``, ``write_obj_sequence`` (OUT/meshes/NNNNNN.obj)
* :mod:`~mvcap.export.gltf`: ``write_glb`` (OUT/body.glb, animated skinned mesh, Y-up)
* :mod:`~mvcap.export.trc`: ``write_trc``, ``read_trc`` (OUT/keypoints.trc, OpenSim markers, Y-up)
* :mod:`~mvcap.export.bvh`: ``write_bvh`` (OUT/body.bvh, centimetres, Y-up)
* :mod:`~mvcap.export.easymocap`: ``write_easymocap``, ``read_easymocap`` (EasyMocap's output/smpl/NNNNNN.json)

:mod:`~mvcap.export.from_result` joins them to a ``SmplResult`` and a body
model: ``export_<fmt>(result, body, out_path)``. The up-axis rotation that the
Y-up formats share is in :mod:`~mvcap.export.axes`.
"""

from mvcap.export.axes import UP_AXES, up_to_y_matrix
from mvcap.export.bvh import write_bvh
from mvcap.export.easymocap import read_easymocap, write_easymocap
from mvcap.export.gltf import write_glb
from mvcap.export.obj import write_obj, write_obj_sequence
from mvcap.export.smpl_npz import SMPL_NPZ_KEYS, SmplResult, load_smpl_npz, save_smpl_npz
from mvcap.export.trc import TrcData, read_trc, write_trc

__all__ = [
    "SMPL_NPZ_KEYS", "SmplResult", "TrcData", "UP_AXES", "load_smpl_npz", "read_easymocap", "read_trc", "save_smpl_npz",
    "up_to_y_matrix", "write_bvh", "write_easymocap", "write_glb", "write_obj", "write_obj_sequence", "write_trc",
]
