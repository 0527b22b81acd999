"""Grasp samplers, one module or folder per method, each registered as an entry point in the
`grasp_bench.methods` group. A method never imports another method, and imports grasp-bench only
through `grasp_bench.methods.api` (its own package aside), which gathers the shared pieces of
`grasp_bench.methods.common` with the interface."""
