"""`antipodal`: grasps from the point cloud's geometry alone (no network, no training).

What learning buys over geometry: surface normals by PCA over each point's k nearest neighbours;
antipodal pairs, two points within the hand's opening whose normals both lie in a friction cone
around the pair axis; for each drawn pair, the closing axis (hand +x) along the pair, the
approach (hand +z) at a uniform angle around it, and the hand slid along the approach so the
pads' closing line passes through the pair midpoint, as deep as an open-hand check allows.

The open-hand check is the simulator's own hand (`sim.gripper.gripper_meshes` at full opening):
a cloud point inside the convex hull of the palm or of a finger, grown by `CLEARANCE_M`, is a
collision. The clearance stands for the surface between the cloud's points (1024 of them: about
5 mm apart on a 10 cm object). The pose construction is the dataset's (`bench.data.antipodal.
chord_grasps`, the ACRONYM-style sampler that labelled the embedded data on the meshes), so this
method is that generator run on the cloud instead of the mesh.

Modules: `geometry` (normals, antipodal pairs), `hand` (its clearance and depths for the open-hand
check it shares with the sweep's cloud filter, `sim.cloud_filter`), `sampler` (the registered `AntipodalSampler`).
"""
