"""The fit on real captures: CMU Panoptic real 3D and Pose2Sim's real demo clip (issue 11).

Both skip, saying why, when their data are absent (Panoptic: ../shared/data/panoptic beside the checkout;
Pose2Sim: ``python scripts/fetch_pose2sim_demo.py``, which CI runs). The figures they guard are measured in
full by ``bench/bench_real_fit.py`` (bench/RESULTS.md).
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from realdata import panoptic, pose2sim_demo

sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "bench"))


@pytest.mark.slow
def test_panoptic_body_fitted_within_8_mm_and_no_frame_lost(tmp_path):
    panoptic()  # skips when the data are absent
    from bench_real_fit import PANOPTIC_TO_BODY25B, limb_indices, mvcap, panoptic_capture

    from mvcap.skeletons import BODY25B
    from mvcap.export.smpl_npz import load_smpl_npz

    rig_path, kp_dir, gt, conf, fps = panoptic_capture(tmp_path, seed=0)
    mvcap("run", "--keypoints", str(kp_dir), "--keypoint-set", "body25b", "--fps", str(fps), "--calib", str(rig_path),
          "-o", str(tmp_path / "run"), "--export", "npz")
    res = load_smpl_npz(tmp_path / "run" / "smpl.npz")
    names = list(PANOPTIC_TO_BODY25B.values())
    limbs = limb_indices(names)
    err = np.linalg.norm(res.model_keypoints[:, [BODY25B.index(n) for n in names]] - gt, axis=-1)[:, limbs]
    assert res.valid.all()  # 3 frames have a hip unseen in every view; 5 cameras see the rest of the body
    assert np.mean(err[conf[:, limbs] > 0.1]) < 0.008
    assert res.segment_scales is not None and not np.allclose(res.keypoint_offsets, 0)  # the calibration was applied


@pytest.mark.slow
def test_pose2sim_demo_upright_smooth_and_steady(tmp_path):
    demo = pose2sim_demo("Demo_SinglePerson")
    from bench_real_fit import bone_length_std_mm, jitter, limb_indices

    from mvcap.export.smpl_npz import load_smpl_npz

    videos = sorted(str(p) for p in (demo / "videos").glob("*.mp4"))
    out = subprocess.run([sys.executable, "-m", "mvcap.cli.main", "run", *videos, "--calib", str(demo / "calibration" / "Calib.qca.txt"),
                          "-o", str(tmp_path / "run"), "--export", "npz", "--json"], capture_output=True, text=True)
    assert out.returncode == 0, out.stderr[-2000:]
    assert "ends early" not in out.stderr  # cam02's audio track is longer than its video: not a fault
    res = load_smpl_npz(tmp_path / "run" / "smpl.npz")
    assert res.up_axis == "+z" and res.valid.all()
    limbs = limb_indices(res.keypoint_names)
    assert jitter(res.model_keypoints[:, limbs], res.mocap_framerate) < 10.0
    assert bone_length_std_mm(res.model_keypoints, res.keypoint_names) < 5.0
    manifest = json.loads((tmp_path / "run" / "run.json").read_text())
    assert manifest["stages"]["fit"]["up"]["up_axis"] == "+z" and "cues" in manifest["stages"]["fit"]["up"]
    assert np.nanmedian(res.reproj_error_px[:, 1]) < 20.0  # cam02's swapped frames are fitted with their labels repaired
