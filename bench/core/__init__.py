"""The harness's lowest floor: the Lie-group core, the sampler interface and the method
registry, the one errors module and the one atomic-write module, hashing, and the small
standard pieces (threads, limits, paths, devices, extensions, cloud files, success, numerics,
renamed options, observations) that every room above may import, `sim/` included.

Nothing here imports another room of the package.
"""
