"""VSIGD (Bukhari et al. 2025, arXiv 2508.17482): shape inference, then score-based grasp diffusion.

No model code is public; this is built from the paper's description
and every assumption is a switchable setting of `config`: a variational shape auto-encoder over
the training objects (a PointNet encoder and an SDF decoder, pretrained first, in the style of
Diffusion-SDF's first stage), whose latent conditions an SE3Dif-style energy over grasps
(`methods.common.keypoint_energy`), trained by denoising score matching and sampled by annealed
Langevin dynamics. Modules: `config`, `model`, `loss`, `sampler`.
"""
