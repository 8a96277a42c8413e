"""mvcap.body: the SMPL-format body model M(theta, beta) -> vertices, joints, keypoints.

- :func:`load_body_model` (mvcap.body.loading): --body-model PATH, $MVCAP_BODY_MODEL,
  or the embedded default built from Anny (see assets/README.md).
- :class:`BodyModel` (mvcap.body.model): the torch module; :class:`BodyModelData` its arrays.
- mvcap.body.lbs: the batched skinning math; mvcap.body.regressors: keypoint regressors;
  mvcap.body.priors: pose and shape priors; mvcap.body.safe_pickle: the restricted unpickler.
"""

from mvcap.body.loading import load_body_model
from mvcap.body.data import BodyModelData
from mvcap.body.model import BodyModel, BodyOutput

#: (min, max) metres: the human statures mvcap accepts (``calib from-person --height``, the body ``mvcap opensim``
#: scales a model to); outside it the scale of the rig or the fit is wrong, not the person.
STATURE_RANGE_M = (0.5, 2.6)

__all__ = ["STATURE_RANGE_M", "BodyModel", "BodyModelData", "BodyOutput", "load_body_model"]
