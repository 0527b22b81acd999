"""The sizes of the shared keypoint backbone (VN encoder, object frame, keypoint trunk), one
definition for every method built on it (graspmf, se3dif, bridger): the same sizes for all, as
fairness asks, and one place to change them. A method's model config subclasses
`KeypointBackboneConfig` and adds its heads."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

from grasp_bench.methods.common.object_frame import FRAME_MODES, FrameMode
from grasp_bench.methods.common.point_encoder import VNEncoderConfig

__all__ = ["KeypointBackboneConfig", "BACKBONE_TEST_SIZES", "check_frame"]


def check_frame(frame: str) -> None:
    """Raise ValueError unless `frame` is one of `object_frame.FRAME_MODES`."""
    if frame not in FRAME_MODES:
        raise ValueError(f"frame must be one of {FRAME_MODES}, got {frame!r}")


@dataclass(frozen=True)
class KeypointBackboneConfig:
    """Backbone sizes (small CPU defaults; the papers use SE3Dif's larger ones).

    Attributes:
        num_points: points fed to the encoder (clouds are resampled to this size).
        scale: normalised frame = (x - cloud centroid) * scale; SE3Dif and EquiGraspFlow use 8,
            which makes the N(0, I) translation prior about 12.5 cm wide in metres.
        encoder: VN point-cloud encoder sizes.
        embed_dim: size of the keypoint and time embeddings (they are added).
        fourier_dim: random Fourier features per time argument.
        fourier_scale: standard deviation of the Fourier frequencies (SE3Dif: 30).
        trunk_dims: hidden sizes of the per-point MLP on [z, embedding, point] (SE3Dif: 8 x 512).
        feature_dim: per-point feature read by the method's heads (SE3Dif: 7).
        frame: backbone mode (`methods.common.object_frame`): "principal" runs the trunk in the
            cloud's principal frame (SO(3)-equivariant by construction); "none" is the papers'
            plain configuration, which learns SO(3) from augmentation alone.
    """

    num_points: int = 1024
    scale: float = 8.0
    encoder: VNEncoderConfig = field(default_factory=VNEncoderConfig)
    embed_dim: int = 64
    fourier_dim: int = 32
    fourier_scale: float = 30.0
    trunk_dims: tuple[int, ...] = (128, 128)
    feature_dim: int = 16
    frame: FrameMode = "principal"

    def __post_init__(self) -> None:
        check_frame(self.frame)


# The backbone sizes of the small untrained networks `for_tests` builds (fast on a CPU).
BACKBONE_TEST_SIZES: dict[str, Any] = dict(
    num_points=256,
    encoder=VNEncoderConfig(hidden_channels=8, out_channels=8, k=8, num_blocks=1),
    embed_dim=16,
    fourier_dim=8,
    trunk_dims=(32,),
    feature_dim=4,
)
