"""SE(3)-DiffusionFields (Urain et al., ICRA 2023), reimplemented on this project's backbone.

An energy network E_theta(H, t | cloud) over grasp poses, trained by denoising score matching
(`loss`), sampled by annealed Langevin dynamics on SO(3) x R^3 (`langevin`). Modules: `config`,
`noise` (the sigma(t) schedule), `model` (the energy network), `loss`, `langevin` and `sampler`
(the benchmark plugin on the shared `TorchSampler`). Submodules are imported on use.
"""
