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

from mvcap.errors import MvcapInputError


@dataclass(frozen=True)
class ExportFormat:
    """name: as given to ``--export``; output: the file or folder inside the run directory;
    writer: ``"module:function"``; posed: the writer takes the posing :class:`~mvcap.body.BodyModel`
    (else its data); options: the keyword options the writer takes besides (result, body, path);
    folder: the output is a folder of files, written whole by :func:`mvcap.export.folders.write_folder_export`;
    anatomical: for a marker format (trc, c3d), the same format holding the anatomical marker set
    (:mod:`mvcap.body.anatomical`) in a file of its own, which ``--markers`` picks (:func:`export_parts`)."""

    name: str
    output: str
    writer: str
    description: str
    posed: bool = False
    options: tuple[str, ...] = ()
    folder: bool = False
    anatomical: "ExportFormat | None" = None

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


def _marker_format(name: str, description: str) -> ExportFormat:
    """A marker format (trc, c3d): keypoints.NAME by ``export_NAME``, with its anatomical twin anatomical.NAME by
    ``export_anatomical_NAME`` (which poses the mesh)."""
    anatomical = ExportFormat(
        name, f"anatomical.{name}", f"{_FROM_RESULT}:export_anatomical_{name}", "anatomical markers", posed=True
    )
    return ExportFormat(
        name,
        f"keypoints.{name}",
        f"{_FROM_RESULT}:export_{name}",
        description,
        options=("source",),
        anatomical=anatomical,
    )


EXPORT_FORMATS: dict[str, ExportFormat] = {
    f.name: f
    for f in (
        ExportFormat("npz", "smpl.npz", f"{_FROM_RESULT}:export_npz", "the result (smpl.npz keys)"),
        ExportFormat("glb", "body.glb", f"{_FROM_RESULT}:export_glb", "animated skinned mesh, Y-up"),
        _marker_format("trc", "OpenSim markers, Y-up"),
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
        _marker_format("c3d", "markers, mm, Z-up"),
        ExportFormat(
            "amass", "amass.npz", f"{_FROM_RESULT}:export_amass", "AMASS's SMPL-H layout (poses (T, 156)), float32"
        ),
    )
}
EXPORTS: tuple[str, ...] = tuple(EXPORT_FORMATS)
DEFAULT_EXPORTS: tuple[str, ...] = ("npz", "glb", "trc", "bvh")
#: format name -> its output inside the run directory (a marker format's keypoint file; see :data:`EXPORT_OUTPUTS`)
EXPORT_FILES: dict[str, str] = {f.name: f.output for f in EXPORT_FORMATS.values()}
#: every file or folder an export may write inside the run directory (the marker formats' anatomical files too)
EXPORT_OUTPUTS: tuple[str, ...] = tuple(
    out for f in EXPORT_FORMATS.values() for out in (f.output, *([f.anatomical.output] if f.anatomical else []))
)

#: ``--markers``: the marker sets a TRC or C3D export holds: the anatomical set (anatomical.trc/.c3d, OpenSim's names
#: of Pose2Sim's LSTM markers on the body's surface), the keypoints (keypoints.trc/.c3d), or both, each in its own file
MARKER_SETS: tuple[str, ...] = ("anatomical", "keypoints", "both")
DEFAULT_MARKERS = "both"


def export_parts(name: str, markers: str = DEFAULT_MARKERS) -> tuple[ExportFormat, ...]:
    """The outputs format ``name`` writes for ``--markers`` ``markers`` (:data:`MARKER_SETS`): a marker format's
    keypoint file, its anatomical file or both (in that order); any other format's one output whatever ``markers``."""
    if markers not in MARKER_SETS:
        raise MvcapInputError(f"--markers {str(markers)[:40]}: expected one of {', '.join(MARKER_SETS)}")
    fmt = EXPORT_FORMATS[name]
    if fmt.anatomical is None or markers == "keypoints":
        return (fmt,)
    return (fmt.anatomical,) if markers == "anatomical" else (fmt, fmt.anatomical)
