"""A template learned method: copy this folder to start method #6.

A complete, deliberately small method written against `grasp_bench.methods.api` alone: flow
matching on SO(3) x R^3 along the geodesic from the Haar x Gaussian prior, with Lie-Euler steps
at sampling time, conditioned on a three-number summary of the cloud. It trains, loads and
passes the sampler contract and the training contract (`tests/methods/test_template.py`), but
it is no grasp sampler worth benchmarking, so it is not registered: `grasp-bench methods` does
not list it until a copy declares an entry point. Files: `config` (every size), `model` (the
network), `loss` (the training objective), `sampler` (the benchmark plugin). The README's
"Adding a method" checklist says what to rename and register.
"""
