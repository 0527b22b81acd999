"""BRIDGER (Chen et al., RSS 2024): a stochastic interpolant from an informative source to the
grasp distribution, reimplemented on the project's shared backbone.

A grasp is a Euclidean 6-vector x = [p, log R] (translation in the normalised frame, then axis-angle),
as in the public grasp code; here both are expressed in the cloud's principal object frame, so
the sampler is SO(3)-equivariant. Modules: `config`, `interpolant` (the power-3 interpolant, gamma(t)
and the three SI losses), `source` (the heuristic and Gaussian sources), `cvae` (the learned
source), `model` (the VN encoder, the keypoint
trunk and the velocity, score and drift heads), `loss`, `integrator` (the public SDE samplers and an
ODE on the drift) and `sampler` (the benchmark plugin on the shared `TorchSampler`).

Deviations from the public code (the repository `clear-nus/bridger_grasp`):

* the backbone is the project's (the shared VN encoder, principal object frame, SE3Dif keypoints
  and per-point trunk, at the sizes of graspmf and se3dif) instead of the public VNN with a
  528-wide latent and 512-wide layers; the three heads are Linear -> LayerNorm -> ReLU -> Linear
  as in the public code, 256 wide instead of 512;
* the 6-D coordinates, the heuristic source and the integrator's noise are taken in the object
  frame (the public code takes them in the centred data frame), so that the same seed gives exactly
  rotated grasps for a rotated cloud;
* the shared training recipe (Adam lr 1e-3 with warm-up and cosine decay, 10 000 steps of 2 objects
  x 128 grasps) instead of 4000 epochs of 50 objects at lr 5e-4 / 1e-3;
* the learned CVAE source (the `bridger-cvae` variant, `cvae`) is trained in the same steps as the
  interpolant, reading the shared encoder's object code without gradient, instead of first and
  with an encoder of its own; its sizes are the project's CPU sizes (latent 16, width 256).
"""
