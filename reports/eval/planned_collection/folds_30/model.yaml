# Volume models (kCMD and baselines): network sizes, input scaling and the
# training schedule of the paper (Model Training). `scoop train` reads this
# file; a checkpoint records the `model` section it was trained with and
# refuses to load into a different one.
model:
  # Shared CNN feature extractor over a 4-channel RGB-D patch (rows along
  # the drag direction). Each conv is 3x3, stride 2, ReLU: 32 -> 16 -> 8 -> 4.
  conv_channels: [16, 32, 32]
  feature_dim: 64             # FC after the convs
  mean_hidden: [64, 32]       # deep mean head, input = features + (depth, stiffness)
  kernel_hidden: [64]         # deep kernel head, same input
  kernel_dim: 16              # latent dimension the RBF kernel sees
  cnp_hidden: [64, 64]        # CNP context encoder and decoder widths
  cnp_latent: 32              # CNP task representation size
  # Input scaling (fixed, part of the checkpoint's contract).
  depth_scale: 0.05           # m: patch depth (relative to the start surface) / this
  action_depth_center: 0.055  # m: scooping depth enters as (d - center) / half_range
  action_depth_half_range: 0.025
  volume_scale: 50.0          # cm^3: targets are volume / this
  noise_floor: 1.0e-4         # GPyTorch's Gaussian likelihood lower bound (scaled units)
  drag_length_m: 0.06         # m: config/scoop.yaml's trajectory.drag_length (kcmd-path's swept ground)
training:
  batch_size: 64
  mean_lr: 5.0e-3             # paper
  kernel_lr: 1.0e-2           # paper
  validation_fraction: 0.1    # mean: held out for early stopping (paper)
  validation_patience: 5      # mean: epochs without validation improvement (paper)
  train_loss_patience: 5      # kernel, and every per-task meta-training: epochs without training-loss improvement (paper)
  max_mean_epochs: 40         # cap for mean training (validation early stopping)
  max_meta_epochs: 60         # cap for the kernel, DKMT, CNP and iMAML (per-task batches)
  folds: 30                   # kCMD's K: 3x the paper's 10 (this study)
  fold_l2: 1.0                # ||theta_f^k - theta_f||^2 coefficient (paper)
  hue_jitter_deg: 10.0        # mean only: uniform hue rotation in +-this
  depth_noise: 0.002          # m, mean only: Gaussian noise on the depth channel
  cnp_max_context: 20         # CNP: context size drawn from 0..=this per task batch
  imaml_inner_steps: 10
  imaml_inner_lr: 0.1
  imaml_inner_clip: 3.0        # inner steps: gradient norm clipped to this
  imaml_lambda: 0.5           # proximal regulariser strength
  imaml_meta_lr: 1.0e-3       # iMAML's outer (meta) Adam rate; absent: mean_lr. At mean_lr (5e-3) seed 0 diverged on the planned collection (README)
  imaml_cg_steps: 5           # conjugate-gradient steps for the implicit gradient
  imaml_max_support: 10
  imaml_query: 40
