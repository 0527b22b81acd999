"""URDF of the fixed-base Panda hand used in trials, with two motorised shake joints.

Kinematic chain (all in the ACRONYM grasp frame at the start of a trial):

    base --approach (prismatic, +z)--> carriage --shake (revolute, x through z = pivot)-->
    wrist --fixed Rz(+90 deg)--> panda_hand --finger joints (prismatic, +-y of panda_hand)-->

A fixed base driven through joints avoids the floating-base pitfall: pybullet's
`resetBasePositionAndOrientation` places a body's *inertial* frame, not its link frame. The hand
stays at the world origin; trials place the object instead.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from grasp_bench.sim import gripper

# Joint indices in the loaded multibody, in URDF order.
APPROACH_JOINT = 0
SHAKE_JOINT = 1
PALM_LINK = 2  # panda_hand, on the fixed "mount" joint
LEFT_FINGER_JOINT = 3  # panda_finger_joint1, at grasp-frame -x
RIGHT_FINGER_JOINT = 4
FINGER_JOINTS = (LEFT_FINGER_JOINT, RIGHT_FINGER_JOINT)

_INERTIA = '<inertia ixx="{i}" ixy="0" ixz="0" iyy="{i}" iyz="0" izz="{i}"/>'
PAD_DEPTH = 0.014
"""Depth (m) of the pad box from the pad face outwards (the fingertip is 14 mm thick)."""


def pad_box(half_width: float, length: float) -> tuple[tuple[float, float, float],
                                                       tuple[float, float, float]]:
    """(size, centre) of the left finger's pad box in its link frame (m).

    The link frame has x across the finger, y out of the pad face (the face is at y = 0) and
    z along the finger from the joint; the fingertip is at z = `gripper.FINGER_LENGTH`.
    """
    size = (2.0 * half_width, PAD_DEPTH, length)
    centre = (0.0, 0.5 * PAD_DEPTH, gripper.FINGER_LENGTH - 0.5 * length)
    return size, centre


def _pad_collision(half_width: float, length: float, side: float) -> str:
    (sx, sy, sz), (_, cy, cz) = pad_box(half_width, length)
    return (f'<collision><origin rpy="0 0 0" xyz="0 {side * cy} {cz}"/>'
            f'<geometry><box size="{sx} {sy} {sz}"/></geometry></collision>')


def _pad_spheres(half_width: float, length: float, radius: float, side: float) -> str:
    """Spheres of `radius` tiling the pad face of `pad_box(half_width, length)`, touching it
    from the finger's side, at a pitch of one diameter: many small contacts over the pad,
    closer to an area contact than the hull's few points."""
    (sx, _, sz), (_, _, cz) = pad_box(half_width, length)
    xs = np.linspace(-0.5 * sx + radius, 0.5 * sx - radius, max(1, round(sx / (2 * radius))))
    zs = np.linspace(cz - 0.5 * sz + radius, cz + 0.5 * sz - radius, max(1, round(sz / (2 * radius))))
    return "\n".join(f'<collision><origin rpy="0 0 0" xyz="{x:.6f} {side * radius:.6f} {z:.6f}"/>'
                   f'<geometry><sphere radius="{radius}"/></geometry></collision>'
                   for x in xs for z in zs)


def _link(name: str, mass: float, com: str, inertia: float, meshes: tuple[str, ...] = (),
          rpy: str = "0 0 0", collision: str | None = None) -> str:
    collision = collision if collision is not None else "".join(
        f'<collision><origin rpy="{rpy}" xyz="0 0 0"/>'
        f'<geometry><mesh filename="{mesh}"/></geometry></collision>'
        for mesh in meshes
    )
    return (f'<link name="{name}"><inertial><origin rpy="0 0 0" xyz="{com}"/>'
            f'<mass value="{mass}"/>{_INERTIA.format(i=inertia)}</inertial>{collision}</link>')


def hand_urdf(pivot_z: float, finger_mass: float, palm_meshes: tuple[str, ...],
              finger_pad: tuple[float, float] | None = None, pad_sphere_radius: float | None = None) -> str:
    """URDF text of the trial hand.

    Args:
        pivot_z: height of the rotational-shake axis above the hand base (m).
        finger_mass: mass of each finger (kg).
        palm_meshes: convex mesh files whose union is the palm (panda_hand link frame).
        finger_pad: (half_width, length) in m: each finger collides as its pad box only
            (`pad_box`); None: as the Franka finger's collision mesh.
        pad_sphere_radius: with `finger_pad`, the pad is a grid of spheres of this radius (m)
            on its face (`_pad_spheres`) instead of a box.
    """
    if finger_pad is None:
        pads = (None, None)
    elif pad_sphere_radius is None:
        pads = (_pad_collision(*finger_pad, 1.0), _pad_collision(*finger_pad, -1.0))
    else:
        pads = (_pad_spheres(*finger_pad, pad_sphere_radius, 1.0),
                _pad_spheres(*finger_pad, pad_sphere_radius, -1.0))
    finger = (str(gripper.mesh_dir() / "finger.obj"),)
    z = gripper.FINGER_JOINT_Z
    finger_inertia = finger_mass * 1e-4
    return f"""<?xml version="1.0"?>
<robot name="grasp_bench_panda_hand">
  {_link("base", 0.0, "0 0 0", 0.0)}
  <joint name="approach" type="prismatic">
    <parent link="base"/><child link="carriage"/><origin rpy="0 0 0" xyz="0 0 0"/>
    <axis xyz="0 0 1"/><limit effort="1e6" lower="-2" upper="2" velocity="100"/>
  </joint>
  {_link("carriage", 0.5, "0 0 0", 1e-3)}
  <joint name="shake" type="revolute">
    <parent link="carriage"/><child link="wrist"/><origin rpy="0 0 0" xyz="0 0 {pivot_z}"/>
    <axis xyz="1 0 0"/><limit effort="1e6" lower="-3.2" upper="3.2" velocity="100"/>
  </joint>
  {_link("wrist", 0.5, "0 0 0", 1e-3)}
  <joint name="mount" type="fixed">
    <parent link="wrist"/><child link="panda_hand"/>
    <origin rpy="0 0 1.5707963267948966" xyz="0 0 {-pivot_z}"/>
  </joint>
  {_link("panda_hand", 0.81, "0 0 0.04", 1e-3, palm_meshes)}
  <joint name="panda_finger_joint1" type="prismatic">
    <parent link="panda_hand"/><child link="panda_leftfinger"/>
    <origin rpy="0 0 0" xyz="0 0 {z}"/><axis xyz="0 1 0"/>
    <limit effort="1e3" lower="0.0" upper="{gripper.MAX_OPENING / 2}" velocity="1"/>
  </joint>
  {_link("panda_leftfinger", finger_mass, "0 0.01 0.02", finger_inertia, finger,
         collision=pads[0])}
  <joint name="panda_finger_joint2" type="prismatic">
    <parent link="panda_hand"/><child link="panda_rightfinger"/>
    <origin rpy="0 0 0" xyz="0 0 {z}"/><axis xyz="0 -1 0"/>
    <limit effort="1e3" lower="0.0" upper="{gripper.MAX_OPENING / 2}" velocity="1"/>
  </joint>
  {_link("panda_rightfinger", finger_mass, "0 -0.01 0.02", finger_inertia, finger,
         rpy="0 0 3.141592653589793", collision=pads[1])}
</robot>
"""


def write_hand_urdf(folder: Path, pivot_z: float, finger_mass: float,
                    finger_pad: tuple[float, float] | None = None,
                    pad_sphere_radius: float | None = None) -> Path:
    """Write the URDF and its palm slabs (`gripper.palm_pieces`) into `folder`.

    Returns the URDF path; the files are only needed until pybullet has loaded them.
    """
    folder = Path(folder)
    palm = []
    for i, piece in enumerate(gripper.palm_pieces()):
        mesh_path = folder / f"palm_{i}.obj"
        piece.export(mesh_path)
        palm.append(str(mesh_path))
    path = folder / "hand.urdf"
    path.write_text(hand_urdf(pivot_z, finger_mass, tuple(palm), finger_pad, pad_sphere_radius))
    return path
