"""GraspMF (Riemannian MeanFlow for grasp generation on SO(3) x R^3).

Modules: `flow` (closed-form interpolant, average velocity, flow map, sampler loop),
`time_sampling` and `loss` (Algorithm 1), `model` (the endpoint network), `config`, `frame`
(normalised frame), `checkpoint`, `sampler` (the benchmark plugins) and `toy_seam` (Fig. 2).
Submodules are imported on use, so importing this package stays cheap.
"""
