"""EquiGraspFlow (Lim et al., CoRL 2024), reimplemented on this project's method layer.

SE(3)-equivariant flow matching on SO(3) x R^3: a Vector-Neuron DGCNN encoder (`encoder`), a VN-MLP
velocity field that outputs a spatial angular and a linear velocity (`model`), conditional flow
matching along the geodesic from Haar x N(0, I) with classifier-free guidance (`loss`), and the
4th-order Runge-Kutta-Munthe-Kaas integrator on the group (`rkmk`). `config` holds every size,
`sampler` the benchmark plugin on the shared `TorchSampler`. Submodules are imported on use.

Deviations from the public code (the repository `bdlim99/EquiGraspFlow`), all for the
project's CPU budget or its shared conventions:

* sizes: 512 cloud points instead of 1024, encoder channels (16, 16, 32, 32) with k = 16
  neighbours instead of (21, 21, 42, 85, 170) with k = 40, a 64-vector object code instead of
  341, and a velocity field of 4 x 64 vector channels instead of (256, 256, 128, 128, 128) (one
  training step of 2 objects x 128 grasps then costs about a GraspMF step); the shared recipe
  (Adam lr 1e-3, warm-up and cosine decay, 10 000 steps, 2 objects x 128 grasps) instead of
  lr 1e-4 over 40 000 epochs of 4 objects with all their grasps;
* the object code is scaled to unit RMS (`EGFNet.encode`): the mean over points of the edge
  features nearly cancels on a centred cloud (RMS ~1e-4), which left the field blind to the
  object (one-object overfit with the invariant head below: rotations 34.8 deg against the
  prior's 35.2 deg);
* the velocity field has an invariant head beside the public VN path (`model`): the VN inner
  products of the pose's rotation columns with the last VN features, the object code and p, and a
  Fourier time embedding, feed an MLP (2 x 128) whose outputs, mapped by R, are added to omega_s
  and v; it starts at zero and keeps the field exactly equivariant; without it the one-object
  overfit test does not move the rotations within 300 steps (38.1 deg against 35.2 deg);
* the integrator is the classical RKMK4 (Munthe-Kaas 1999) with dexp^-1 truncated after the
  double bracket, instead of the public variant's commutator-corrected update (I1, I2 terms,
  in `bdlim99/EquiGraspFlow`, whose order is not checked here); ours is checked to be 4th order in
  the tests, and exact on constant body or spatial velocities;
* the prior draw is expressed in the cloud's principal frame (R0 <- F R0, p0 <- F p0), a
  rotation that leaves Haar x isotropic Gaussian unchanged in distribution, so that the same seed
  gives exactly rotated grasps for a rotated cloud (sample-level equivariance, tested);
* the geodesic uses the project's quaternion-based SO(3) log (the public log has errors near pi,
  in `bdlim99/EquiGraspFlow`);
* the guidance dropout is drawn per object during training only (the public mask is also active
  in validation).
"""
