"""Everything a method author imports from grasp-bench, from one module.

    from grasp_bench.methods.api import TorchSampler, ObjectObservation, SerialisableConfig, ...

A method imports grasp-bench through this module alone (its own package aside); every built-in
method and `methods/template/` do, and tests/test_import_direction.py holds them to it. It
gathers the sampler interface and its contract, the learned-method base (`TorchSampler`, with
the shared trainer, checkpoints and NFE counting), the config base, the shared backbone that
makes the comparison fair (the VN point encoder, gripper keypoints, time features, the object
frame, the keypoint energy, score matching and Langevin sampling), the SE(3) geometry and what
a method's own commands use (paths, files, manifests, metrics, threads, the registry).

Each name is imported from its home module on first use (PEP 562 `__getattr__`): importing this
module loads nothing, so a method's command extension costs the CLI no torch import, and the
module cannot close an import cycle. The names stay importable from their home modules too.
"""

from __future__ import annotations

import importlib
from typing import Any

# home module -> the names this module exports from it.
_EXPORTS: dict[str, tuple[str, ...]] = {
    # The sampler interface, its errors and the contract a method's tests run.
    "grasp_bench.bench.core.interface": ("GraspSampler", "ObjectObservation", "TrainOptions"),
    "grasp_bench.bench.core.errors": ("CheckpointMissingError", "GraspBenchError"),
    "grasp_bench.bench.testing.contract": ("CONTRACT_CHECKS", "contract_observation", "run_contract"),
    # Learned methods: the base class, its config base, checkpoints and the validation split.
    "grasp_bench.methods.common.torch_sampler": ("TorchSampler",),
    "grasp_bench.methods.common.config_io": ("SerialisableConfig",),
    "grasp_bench.methods.common.checkpoint": ("read_checkpoint",),
    "grasp_bench.methods.common.validation": ("validation_split",),
    # The shared backbone: encoder, keypoints, time features, MLP, object frame, trunk.
    "grasp_bench.methods.common.backbone_config": (
        "BACKBONE_TEST_SIZES", "KeypointBackboneConfig", "check_frame",
    ),
    "grasp_bench.methods.common.point_encoder": ("VNEncoderConfig", "VNPointEncoder", "knn_indices"),
    "grasp_bench.methods.common.vn_layers": (
        "VNLeakyReLU", "VNLinear", "VNLinearLeakyReLU", "VNResnetBlock", "vn_mean_pool", "vn_relu_ratio",
    ),
    "grasp_bench.methods.common.vn_reference": ("reference_encoder",),
    "grasp_bench.methods.common.gripper_keypoints": (
        "SE3DIF_KEYPOINTS", "KeypointEmbedding", "transform_keypoints",
    ),
    "grasp_bench.methods.common.time_embedding": ("GaussianFourierFeatures", "TimeEmbedding"),
    "grasp_bench.methods.common.mlp": ("MLP",),
    "grasp_bench.methods.common.keypoint_trunk": ("trunk_input",),
    "grasp_bench.methods.common.object_frame": (
        "FrameMode", "context_dim", "object_context", "pose_into_frame", "pose_out_of_frame",
        "principal_frame",
    ),
    # Energy-based methods: keypoint energy, denoising score matching, annealed Langevin.
    "grasp_bench.methods.common.keypoint_energy": ("KeypointEnergy",),
    "grasp_bench.methods.common.score_matching": ("PERTURBATIONS", "denoising_score_loss"),
    "grasp_bench.methods.common.langevin": ("PUBLIC_FIT_STEPS", "LangevinConfig"),
    "grasp_bench.methods.common.langevin_sampler": ("LangevinSampler",),
    # Geometry: the normalised frame, SE(3) prior, interpolant and steps, SO(3) maps.
    "grasp_bench.methods.common.frame": (
        "ObjectCode", "encode_object", "from_frame", "network_cloud", "normalise_batch",
        "poses_in_metres", "resample_cloud", "to_frame",
    ),
    "grasp_bench.methods.common.se3": ("interpolate", "lie_euler_step", "relative_log", "sample_prior"),
    "grasp_bench.bench.core.lie": (
        "gram_schmidt_6d", "pose_to_matrix", "project_to_so3", "random_so3", "so3_exp", "so3_log",
    ),
    # The hand and grasp candidates (geometric methods).
    "grasp_bench.sim.gripper": ("GRASP_CENTER_Z", "MAX_OPENING", "gripper_meshes"),
    "grasp_bench.sim.cloud_filter": ("CloudFilter", "collision_counts", "hand_hulls"),
    "grasp_bench.bench.data.antipodal": ("chord_grasps",),
    # A method's own commands (`grasp_bench.commands`): files, data, metrics, threads, registry.
    "grasp_bench.bench.core.extensions": ("CommandExtension",),
    "grasp_bench.bench.core.renamed_options": ("add_renamed",),
    "grasp_bench.bench.core.atomic": ("atomic_path", "check_out_file", "check_writable", "make_out_dir"),
    "grasp_bench.bench.core.paths": ("checkpoint_dir",),
    "grasp_bench.bench.data.manifest": ("load_manifest",),
    "grasp_bench.bench.runner.metrics": ("nearest_positive_errors",),
    "grasp_bench.bench.core.threads": ("pinned_threads",),
    "grasp_bench.bench.core": ("registry",),
}  # fmt: skip


def _homes(exports: dict[str, tuple[str, ...]]) -> dict[str, str]:
    """name -> home module; a name exported from two homes is a mistake in `_EXPORTS`."""
    homes: dict[str, str] = {}
    for module, names in exports.items():
        for name in names:
            if name in homes:
                raise ImportError(f"{name} is exported from both {homes[name]} and {module}")
            homes[name] = module
    return homes


_HOMES = _homes(_EXPORTS)
__all__ = sorted(_HOMES)


def __getattr__(name: str) -> Any:
    """Import `name` from its home module on first use and keep it here."""
    module = _HOMES.get(name)
    if module is None:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    home = importlib.import_module(module)
    # A sub-module (`registry`) is an attribute of its package only once it has been imported.
    value = getattr(home, name) if hasattr(home, name) else importlib.import_module(f"{module}.{name}")
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted({*globals(), *__all__})
