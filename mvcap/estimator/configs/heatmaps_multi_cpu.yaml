# The recipe of mvcap's shipped estimator weights: one network for every keypoint source
# (BlazePose-33, OpenPose BODY_25 / BODY_25B / COCO-18, COCO-17, HALPE-26), read through the
# canonical joints (mvcap.skeletons.CANONICAL25) with a mask for the joints a source lacks.
# Two stages on the CPU, both resumable (rerun the same command after a stop):
#
#   mvcap train mvcap/estimator/configs/heatmaps_cpu.yaml -o runs/heatmaps_cpu        # stage 1: BlazePose only
#   mvcap train mvcap/estimator/configs/heatmaps_multi_cpu.yaml -o runs/heatmaps_multi \
#       train.init_weights=runs/heatmaps_cpu/last.pt                                   # stage 2: every source
#
# (stage 1's weights are in the git history as mvcap/estimator/data/heatmaps_cpu.pt.) The shipped weights,
# mvcap/estimator/data/heatmaps_multi.pt, are stage 2's last.pt after 12000 steps (0.48 s per step on 2 cores,
# 96 min; the run was started with 10000 and lengthened to 12000 when resumed at step 6000).
# 10000 more steps from them (lr 5e-5, seed 3; 79 min) took 1.1 mm off the synthetic MPJPE but made the
# Panoptic 5-camera fit worse, so they were not shipped (bench/RESULTS.md, "More training: a stage 3").
#
# Stage 2 starts from stage 1's network (its first convolution carried over to the canonical
# joints of the same name), draws each sample's source at random with that source's own
# landmark placement, and corrupts a quarter of the samples as the hard cases are (30 % of the
# joints missed, a hip hidden), with cuboid-centre errors of the size a rebuilt pelvis has.
# See bench/RESULTS.md for how the run went. The paper's softmax-vs-mean comparison trains stage 2 again
# with estimator.aggregation=mean (the aggregation has no parameters, so it starts from the same network).
estimator:
  mode: heatmaps
  keypoint_set: canonical25
  sources: [blazepose33, body25, body25b, openpose_coco18, coco17, halpe26]
  heatmap_size: 64
  heatmap_sigma_px: 2.0
  encoder2d_widths: [16, 32]
  feature_channels: 16
  volume_size: 16
  cuboid_side_m: 2.5
  aggregation: softmax
  align_yaw: true
  encoder3d_widths: [16, 32, 64, 128]
  regressor_hidden: 512
  regressor_iterations: 3
  regressor_dropout: 0.1
  num_betas: 10
synthetic:
  min_views: 2
  max_views: 8
  centre_outlier_rate: 0.15
  centre_outlier_m: 0.08
  hard_rate: 0.25
  hard_miss_rate: 0.3
  drop_view_rate: 0.08
train:
  out: runs/heatmaps_multi
  steps: 12000
  batch_size: 16
  lr: 1.0e-4
  warmup_steps: 300
  lr_final_factor: 0.05
  log_every: 20
  checkpoint_every: 250
  val_size: 32
  threads: 2
  seed: 1
  device: cpu
