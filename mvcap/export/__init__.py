"""mvcap.export: writers (and readers where tests need them) for every output format.

Writers of plain arrays, one module per format; the skeleton formats take one
:class:`~mvcap.export.motion.SkeletonMotion` (the shaped rest skeleton and its motion):

* :mod:`~mvcap.export.smpl_npz`: ``save_smpl_npz``, ``load_smpl_npz`` (OUT/smpl.npz; the result type is
  :class:`mvcap.fit.result.SmplResult`)
* :mod:`~mvcap.export.obj`: ``write_obj``, ``write_obj_sequence`` (OUT/meshes/NNNNNN.obj)
* :mod:`~mvcap.export.gltf`: ``write_glb(path, motion, rest_vertices, faces, skin_weights)`` (OUT/body.glb,
  animated skinned mesh, Y-up)
* :mod:`~mvcap.export.trc`: ``write_trc``, ``read_trc`` (OUT/keypoints.trc, OpenSim markers, Y-up)
* :mod:`~mvcap.export.bvh`: ``write_bvh(path, motion)`` (OUT/body.bvh, metres, Y-up, upright at rest)
* :mod:`~mvcap.export.easymocap`: ``write_easymocap(folder, motion)``, ``read_easymocap`` (EasyMocap's
  output/smpl/NNNNNN.json)

:mod:`~mvcap.export.from_result` joins them to a fit's ``SmplResult`` and a body model:
``export_<fmt>(result, body, out_path)``, building the ``SkeletonMotion`` once per format with
``skeleton_motion(result, body)``; :mod:`~mvcap.export.registry` is the one table of formats
(name, output in the run directory, writer) that ``mvcap run --export`` and ``mvcap export`` read. The
up-axis rotation that the Y-up formats share is in :mod:`~mvcap.export.axes`. Import the modules
themselves: this package imports none of them, so that naming a format loads no writer.
"""
