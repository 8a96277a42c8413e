# The recipe of mvcap's shipped heatmap-mode estimator weights: a CPU-sized
# network trained on synthetic multi-view BlazePose-33 detections (about 110 min
# on one CPU thread; 42.2 mm MPJPE / 33.1 mm PA-MPJPE on 512 held-out 4-view
# samples, `mvcap validate`; see bench/RESULTS.md for how the run went).
#
#   mvcap train mvcap/estimator/configs/heatmaps_cpu.yaml -o runs/heatmaps_cpu
#   torchrun --nproc_per_node 4 -m mvcap.cli.main train mvcap/estimator/configs/heatmaps_cpu.yaml
#
# Sections map onto EstimatorConfig, SyntheticConfig, LossWeights and TrainConfig;
# any key can be overridden on the command line (train.lr=3e-4).
estimator:
  mode: heatmaps
  keypoint_set: blazepose33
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
  keypoint_set: blazepose33
train:
  out: runs/heatmaps_cpu
  steps: 9000
  batch_size: 16
  lr: 3.0e-4
  lr_final_factor: 0.05
  log_every: 20
  checkpoint_every: 250
  val_size: 64
  threads: 1
  seed: 0
  device: cpu
