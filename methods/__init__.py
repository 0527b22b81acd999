"""Grasp samplers, one module or folder per method, each registered as an entry point in the
`grasp_bench.methods` group. A method never imports another method; shared network pieces live
in `grasp_bench.methods.common`."""
