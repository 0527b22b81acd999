"""GraspMF (Riemannian MeanFlow for grasp generation on SO(3) x R^3).

Modules: `flow` (average velocity, flow map, sampler loop), `time_sampling` and `loss`
(Algorithm 1), `model` (the endpoint network), `config`, `sampler` (the benchmark plugins, on
the shared `TorchSampler`) and `toy_seam` (Fig. 2). Frame, prior, interpolant, checkpoints and
training come from `grasp_bench.methods.common`. Submodules are imported on use, so importing
this package stays cheap.
"""
