"""The one table of export formats: each name's output in the run directory and its writer.

``mvcap run --export`` and ``mvcap export --export`` both read it. The writers are imported only when
one is used, so that the CLI can list the formats without loading the exporters (or torch).
Every writer is ``writer(result, body, path, **options)``: ``result`` a
:class:`mvcap.fit.result.SmplResult`, ``body`` the body model's data (:class:`mvcap.body.loading.BodyModelData`)
or, for ``obj``, the :class:`mvcap.body.BodyModel` that poses the mesh.
"""

from __future__ import annotations

import importlib
import os
from dataclasses import dataclass


@dataclass(frozen=True)
class ExportFormat:
    """name: as given to ``--export``; output: the file or folder inside the run directory;
    writer: ``"module:function"``; posed: the writer takes the posing :class:`~mvcap.body.BodyModel`
    (else its data); options: the keyword options the writer takes besides (result, body, path);
    folder: the output is a folder of files, written whole by :func:`mvcap.export.folders.write_folder_export`."""

    name: str
    output: str
    writer: str
    description: str
    posed: bool = False
    options: tuple[str, ...] = ()
    folder: bool = False

    def write(
        self, result, model, path: str | os.PathLike, owner: dict | None = None, own_folder: bool = False, **options
    ):
        """Write ``result`` posed by ``model`` (a :class:`mvcap.body.BodyModel`) to ``path``.

        owner, own_folder: for a folder format, the run that writes it and whether the folder at
        ``path`` is known to be that run's own earlier export (:mod:`mvcap.export.folders`).
        """
        unknown = sorted(set(options) - set(self.options))
        if unknown:
            raise TypeError(f"export {self.name}: unknown option(s) {', '.join(unknown)}")
        module, function = self.writer.split(":")
        writer = getattr(importlib.import_module(module), function)
        body = model if self.posed else model.data
        if not self.folder:
            return writer(result, body, path, **options)
        from mvcap.export.folders import write_folder_export

        return write_folder_export(path, self.name, owner, lambda tmp: writer(result, body, tmp, **options), own_folder)


_FROM_RESULT = "mvcap.export.from_result"
EXPORT_FORMATS: dict[str, ExportFormat] = {
    f.name: f
    for f in (
        ExportFormat("npz", "smpl.npz", f"{_FROM_RESULT}:export_npz", "the result (smpl.npz keys)"),
        ExportFormat("glb", "body.glb", f"{_FROM_RESULT}:export_glb", "animated skinned mesh, Y-up"),
        ExportFormat(
            "trc", "keypoints.trc", f"{_FROM_RESULT}:export_trc", "OpenSim markers, Y-up", options=("source",)
        ),
        ExportFormat("bvh", "body.bvh", f"{_FROM_RESULT}:export_bvh", "skeleton animation, Y-up", options=("units",)),
        ExportFormat(
            "obj",
            "meshes",
            f"{_FROM_RESULT}:write_posed_obj",
            "one posed mesh per frame, Y-up",
            posed=True,
            folder=True,
        ),
        ExportFormat(
            "easymocap", "smpl", f"{_FROM_RESULT}:export_easymocap", "EasyMocap's output/smpl JSON", folder=True
        ),
        ExportFormat("c3d", "keypoints.c3d", f"{_FROM_RESULT}:export_c3d", "markers, mm, Z-up", options=("source",)),
        ExportFormat(
            "amass", "amass.npz", f"{_FROM_RESULT}:export_amass", "AMASS's SMPL-H layout (poses (T, 156)), float32"
        ),
    )
}
EXPORTS: tuple[str, ...] = tuple(EXPORT_FORMATS)
DEFAULT_EXPORTS: tuple[str, ...] = ("npz", "glb", "trc", "bvh")
#: format name -> its output inside the run directory
EXPORT_FILES: dict[str, str] = {f.name: f.output for f in EXPORT_FORMATS.values()}
