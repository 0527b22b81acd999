"""Every simulator setting in one frozen dataclass, with a stable fingerprint for results."""

from __future__ import annotations

import dataclasses
import json
from dataclasses import dataclass

from grasp_bench.bench.core.hashing import sha256_json
from grasp_bench.sim.errors import SimConfigError


OBJECT_COLLISIONS = ("mesh", "decimated", "vhacd", "coacd")
FINGER_COLLISIONS = ("mesh", "pad", "spheres")

# Fields added after the v2 calibration (fingerprint 2a98340b...), with their neutral values.
# `to_dict` (and so the fingerprint) leaves a field out while it holds this value, so that adding
# an option does not change the fingerprint of configs that do not use it: the shipped labels,
# checkpoints and results made without it stay valid. Set to anything else, it is included.
# A new field's neutral value must reproduce the behaviour from before the field existed; its
# default may differ (`early_exit` is on by default since simulator v3).
NEUTRAL_DEFAULTS: dict[str, object] = {
    "early_exit": False,
    "contact_breaking_threshold": None,
    "coacd_threshold": 0.05,
    "decimation_faces": 1000,
    "decimation_max_distance": 0.001,
    "finger_collision": "mesh",
    "pad_contact": False,
    "pad_half_width": 0.009,
    "pad_length": 0.018,
    "pad_sphere_radius": 0.002,
    "rotation_shake_ramp_time": 0.0,
    "rotation_shake_lever_ref": None,
    "rotation_shake_lever_exponent": 0.5,
}


# Fields that change what a trial costs, never its verdict: `verdict_fingerprint` leaves them
# out, so data labelled before they were turned on stays valid (the early exit ends a trial only
# once its verdict is certain; it changed none of the 3000 calibration verdicts).
COST_ONLY_FIELDS = ("early_exit",)


@dataclass(frozen=True)
class SimConfig:
    """Parameters of the grasp-trial protocol (SI units: m, s, kg, N, rad).

    Protocol per grasp: python-fcl pre-check -> pre-grasp (backed off along -z) -> approach ->
    close -> lift (retreat along -approach) -> linear shake along the approach axis ->
    rotational shake about the finger (closing) axis -> success test. Defaults are the values
    calibrated against the ACRONYM FleX labels (see docs/simulator.md).
    """

    # --- world ---------------------------------------------------------------------------
    time_step: float = 1.0 / 240.0
    """Physics step (s)."""
    solver_iterations: int = 50
    """Bullet constraint-solver iterations per step."""
    contact_breaking_threshold: float | None = None
    """Bullet's contact breaking threshold (m): how far apart two shapes may be for Bullet to
    keep or look for contact points between them; every collision object's bounding box is
    grown by it, so a concave mesh's triangles within it of a finger are tested each step.
    None: Bullet's default (0.02 m)."""
    gravity: tuple[float, float, float] = (0.0, 0.0, 0.0)
    """Gravity in the object (mesh) frame, m/s^2. ACRONYM/FleX simulates without gravity."""

    # --- object --------------------------------------------------------------------------
    spinning_friction: float = 0.01
    """Torsional friction about each contact normal (m), set on the fingers and the object.
    Bullet combines it per contact as s_finger * mu_object + s_object * mu_finger, so the
    defaults give 0.013 m (torsional torque limit = 0.013 m x normal force). Bullet's point
    contacts otherwise resist no twist about the normal, so rim and handle pinches spun out of
    the rotational shake; FleX's thick, area-like contacts hold them. This is an effective,
    calibrated value (0.77 -> 0.82 balanced on the tuning subset), not a measured property."""
    rolling_friction: float = 0.0
    restitution: float = 0.0

    object_collision: str = "mesh"
    """Collision shape of the moving object: "mesh", its exact triangle mesh (calibrated, the
    default), "decimated", that mesh simplified to `decimation_faces` triangles within
    `decimation_max_distance` (cached on disk), "vhacd", a V-HACD convex decomposition cached on
    disk (faster, less faithful; see docs/simulator.md), or "coacd", a CoACD decomposition cached
    likewise. The object's mass properties and the fcl pre-check always use the exact mesh."""
    vhacd_resolution: int = 100_000
    """V-HACD voxel resolution for `object_collision="vhacd"`."""
    coacd_threshold: float = 0.05
    """CoACD concavity threshold for `object_collision="coacd"` (a CoACD decomposition cached on
    disk, `sim/decomposition.py`; needs the `coacd` extra)."""
    decimation_faces: int = 1000
    """Face budget of `object_collision="decimated"`: the exact mesh is simplified by quadric
    edge collapse to this many triangles (a mesh with fewer is used as it is). Bullet's narrow
    phase tests every triangle near a finger, so fewer triangles make each contact step cheaper
    while the mesh keeps its concavities and thin walls, which a convex decomposition does not."""
    decimation_max_distance: float = 0.001
    """Bound (m) on the symmetric Hausdorff distance between the decimated and the exact surface
    (estimated on seeded surface samples). A simplification over the bound is redone with twice
    the faces until it holds, up to the exact mesh itself."""

    palm_collision: bool = False
    """Whether the palm collides with the object during the trial. The fcl pre-check always
    rejects a hand that touches the object at the start; during the trial the object is held
    between the fingers, and turning palm contacts off halves the cost of a step against an
    exact mesh (Bullet tests the palm's pieces against every nearby triangle)."""

    collision_margin: float = 0.001
    """Bullet collision margin of the object and the hand pieces (m). Bullet keeps shapes this
    far apart. 1 mm (Bullet's default) agreed best with FleX: 0.5 mm scored 0.845 against 0.88
    on the tuning subset (docs/simulator.md)."""

    simulated_mass: float | None = 0.05
    """When set (kg), every object is simulated at this mass, its inertia scaled by the same
    factor, and the grip follows `finger_force_per_kg` x this mass. Without gravity the trial is
    a prescribed hand motion, so with a grip proportional to mass the ideal dynamics do not
    depend on the mass at all; fixing it makes verdicts exactly mass-invariant and keeps Bullet's
    solver away from gram-scale objects against 20 g fingers. None: the object's own mass."""

    # --- hand ----------------------------------------------------------------------------
    finger_friction: float = 0.3
    """Finger-pad friction; Bullet multiplies it with the object's, so the effective
    coefficient of an ACRONYM object (1.0) is this value."""
    finger_force_per_kg: float = 150.0
    """Finger force limit per kilogram of object (N/kg). Scaling the grip with mass keeps the
    friction-to-inertia ratio of the shake independent of the object's mass: the shake is a
    prescribed motion, so its inertial loads grow with mass and a fixed force would not transfer
    between objects."""
    grip_gyration_radius: float | None = None
    """Reference radius r0 (m) of the inertia-scaled grip. When set, the grip of a grasp is
    `finger_force_per_kg x m x max(1, (r / r0)^2)`, where r is the object's radius of gyration
    about the finger (closing) axis through the grasp centre. Both shakes turn the object about
    that axis, and a pinch resists it only by friction proportional to the grip, so a grip
    proportional to m r^2 holds every grasp against the same angular acceleration, whatever
    the object's size and where it is held. None: the grip is proportional to mass alone."""
    finger_force_min: float = 0.5
    """Lower clamp of the finger force (N)."""
    finger_force_max: float = 70.0
    """Upper clamp of the finger force (N); 70 N is the Franka hand's continuous force."""
    finger_speed: float = 0.1
    """Closing speed of each finger (m/s)."""
    finger_mass: float = 0.02
    """Mass of each finger link (kg). Heavy fingers push into light objects (bullet3#2814)."""
    gear_max_force: float = 50.0
    """Force of the gear constraint that keeps the two fingers symmetric (N)."""
    arm_force: float = 2000.0
    """Force/torque limit of the motorised approach and shake joints (N, N m): the hand follows
    its trajectory whatever the object does."""
    tracking_gain: float = 40.0
    """Position feedback (1/s) added to the feed-forward velocity of the hand trajectory."""

    # --- phases --------------------------------------------------------------------------
    pregrasp_offset: float = 0.0025
    """Back-off along -approach before the approach (m); FleX used 2.5 mm."""
    approach_speed: float = 0.05
    close_time: float = 0.5
    """Longest closing phase (s); fingers stop when blocked (force limit) or closed."""
    close_settle_speed: float | None = 0.002
    """When set (m/s), the closing phase ends early once both fingers have moved slower than
    this for `close_settle_time`: the grip has settled and further closing steps change
    nothing but the cost. None: always close for `close_time`."""
    close_settle_time: float = 0.02
    """How long (s) the fingers must have been still for the closing phase to end early."""
    lift_distance: float = 0.05
    lift_time: float = 0.15
    linear_shake_amplitude: float = 0.0125
    linear_shake_frequency: float = 4.0
    linear_shake_cycles: float = 1.0
    rotation_shake_amplitude: float = 0.65
    """Peak angle of the rotational shake (rad). With torsional friction on, 0.6 / 0.65 / 0.7
    scored 0.844 / 0.859 / 0.858 balanced on all 2000 Mug grasps."""
    rotation_shake_frequency: float = 2.0
    rotation_shake_cycles: float = 1.0
    rotation_shake_pivot_z: float = 0.0
    """Height of the rotational-shake axis above the hand base (m); the axis is parallel to the
    finger axis (grasp-frame x)."""
    shake_ramp: bool = False
    """False: sines start and stop abruptly (an impulsive shake, which matched FleX); True:
    a smooth (Hann-windowed) sine."""
    hold_time: float = 0.05
    """Rest after the shakes before the success test (s)."""

    rotation_shake_ramp_time: float = 0.0
    """Duration (s) of a linear fade-in of the rotational shake's sine (position x min(1, t/T)),
    so that its angular velocity rises from 0 instead of jumping to its peak. 0: abrupt."""
    rotation_shake_lever_ref: float | None = None
    """When set (m), the rotational shake's amplitude of a grasp is scaled by
    (lever_ref / L)^`rotation_shake_lever_exponent`, L the distance from the object's centre of
    mass to the finger axis through the grasp centre, clipped to [lever_ref / 2, 2 lever_ref]:
    gentler for long levers, harsher near the centre of mass (docs/simulator.md, lever table).
    None: the same amplitude for every grasp."""
    rotation_shake_lever_exponent: float = 0.5
    """Exponent of the lever scaling of `rotation_shake_lever_ref`."""

    # --- speed ---------------------------------------------------------------------------
    early_exit: bool = True
    """End a trial as soon as its verdict is certain, with the failure its phase's held test
    would give: the fingers have closed fully with no part of the object within 1 cm of them
    (nothing can be held again), or, with zero gravity, the object has moved beyond the reach of
    every colliding hand piece for the rest of the trial and is moving away. Verdicts are those
    of the full trial (all 2000 holdout trials of docs/simulator.md; tests/sim/
    test_v2_options.py); only the number of physics steps changes."""

    # --- finger pads ---------------------------------------------------------------------
    finger_collision: str = "mesh"
    """Finger collision shape: "mesh", the Franka finger's convex collision mesh; "pad", a
    box over the pad only (`pad_half_width` x `pad_length` at the fingertip, 14 mm deep), so
    that nothing touches the rest of the finger; or "spheres", a grid of spheres of
    `pad_sphere_radius` on that pad's face (many small contacts, closer to an area contact)."""
    pad_contact: bool = False
    """Success (and every held test) also requires each finger to touch the object within its
    pad: |x| <= `pad_half_width` across the finger and within `pad_length` of the fingertip."""
    pad_half_width: float = 0.009
    """Half-width (m) of the finger pad across the finger (the finger is 21 mm wide)."""
    pad_length: float = 0.018
    """Length (m) of the finger pad along the finger, from the fingertip (grasp-frame z 0.1122)."""
    pad_sphere_radius: float = 0.002
    """Radius (m) of the spheres of `finger_collision="spheres"` (pitch: one diameter)."""

    # --- tests ---------------------------------------------------------------------------
    precheck: bool = True
    """Run the python-fcl pre-checks (collision at start, nothing between the fingers)."""
    contact_distance: float = 0.001
    """A finger touches the object when they are closer than this (m)."""
    min_opening: float = 0.0005
    """Fingers closer than this (m) count as fully closed: nothing held."""
    max_object_speed: float = 20.0
    """Object speed (m/s) above which the trial is `unstable`."""

    def __post_init__(self) -> None:
        positive = ("time_step", "finger_speed", "finger_mass", "arm_force", "close_time",
                    "collision_margin", "pad_sphere_radius")
        for name in positive:
            if not getattr(self, name) > 0:
                raise SimConfigError(f"SimConfig.{name} must be > 0, got {getattr(self, name)}")
        if self.object_collision not in OBJECT_COLLISIONS:
            raise SimConfigError(f"SimConfig.object_collision must be one of {OBJECT_COLLISIONS}, "
                             f"got {self.object_collision!r}")
        if self.vhacd_resolution < 10_000:
            raise SimConfigError("SimConfig.vhacd_resolution must be >= 10000")
        if self.contact_breaking_threshold is not None and not self.contact_breaking_threshold > 0:
            raise SimConfigError("SimConfig.contact_breaking_threshold must be > 0 or None")
        if self.decimation_faces < 4:
            raise SimConfigError("SimConfig.decimation_faces must be >= 4")
        if not self.decimation_max_distance > 0:
            raise SimConfigError("SimConfig.decimation_max_distance must be > 0")
        if not 0 < self.coacd_threshold <= 1:
            raise SimConfigError("SimConfig.coacd_threshold must lie in (0, 1]")
        if self.solver_iterations < 1:
            raise SimConfigError("SimConfig.solver_iterations must be >= 1")
        if self.simulated_mass is not None and not self.simulated_mass > 0:
            raise SimConfigError(f"SimConfig.simulated_mass must be > 0 or None, "
                                 f"got {self.simulated_mass}")
        if self.close_settle_speed is not None and not self.close_settle_speed > 0:
            raise SimConfigError(f"SimConfig.close_settle_speed must be > 0 or None, "
                                 f"got {self.close_settle_speed}")
        if self.grip_gyration_radius is not None and not self.grip_gyration_radius > 0:
            raise SimConfigError(f"SimConfig.grip_gyration_radius must be > 0 or None, "
                                 f"got {self.grip_gyration_radius}")
        if self.finger_collision not in FINGER_COLLISIONS:
            raise SimConfigError(f"SimConfig.finger_collision must be one of {FINGER_COLLISIONS}, "
                                 f"got {self.finger_collision!r}")
        # The pad lies on the finger (21 mm wide, 53.8 mm long): the early exit's reach bound
        # relies on it.
        for name, top in (("pad_half_width", 0.0105), ("pad_length", 0.0538)):
            if not 0 < getattr(self, name) <= top:
                raise SimConfigError(f"SimConfig.{name} must lie in (0, {top}] m")
        if self.rotation_shake_ramp_time < 0:
            raise SimConfigError("SimConfig.rotation_shake_ramp_time must be >= 0")
        if self.rotation_shake_lever_ref is not None and not self.rotation_shake_lever_ref > 0:
            raise SimConfigError("SimConfig.rotation_shake_lever_ref must be > 0 or None")
        if self.finger_force_min > self.finger_force_max:
            raise SimConfigError("SimConfig.finger_force_min must not exceed finger_force_max")
        object.__setattr__(self, "gravity", tuple(float(g) for g in self.gravity))

    def simulation_mass(self, mass: float) -> float:
        """The mass (kg) an object of `mass` kg is simulated with."""
        return mass if self.simulated_mass is None else self.simulated_mass

    def finger_force(self, mass: float, gyration_radius: float = 0.0) -> float:
        """Finger force limit (N) for an object of `mass` kg held with radius of gyration
        `gyration_radius` (m) about the finger axis (used with `grip_gyration_radius`)."""
        grip = self.simulation_mass(mass) * self.finger_force_per_kg
        if self.grip_gyration_radius is not None:
            grip *= max(1.0, (gyration_radius / self.grip_gyration_radius) ** 2)
        return min(max(grip, self.finger_force_min), self.finger_force_max)

    def to_dict(self) -> dict[str, object]:
        """Plain JSON-able dict of every field, less the `NEUTRAL_DEFAULTS` fields at their
        neutral value (so that configs made before those fields existed keep their fingerprint)."""
        out = dataclasses.asdict(self)
        out["gravity"] = list(self.gravity)
        for name, neutral in NEUTRAL_DEFAULTS.items():
            if out[name] == neutral:
                del out[name]
        return out

    @classmethod
    def from_dict(cls, data: dict[str, object]) -> SimConfig:
        """Inverse of `to_dict` (unknown keys are an error; missing new fields are neutral, not
        default: `to_dict` leaves a field out exactly when it holds its neutral value)."""
        data = {**NEUTRAL_DEFAULTS, **data}
        if "gravity" in data:
            data["gravity"] = tuple(data["gravity"])  # type: ignore[arg-type]
        return cls(**data)  # type: ignore[arg-type]

    def replace(self, **changes: object) -> SimConfig:
        """A copy with some fields changed."""
        return dataclasses.replace(self, **changes)  # type: ignore[arg-type]

    def rotation_amplitude(self, lever: float) -> float:
        """Rotational-shake amplitude (rad) of a grasp whose lever (m) is `lever`."""
        ref = self.rotation_shake_lever_ref
        if ref is None:
            return self.rotation_shake_amplitude
        clipped = min(max(lever, 0.5 * ref), 2.0 * ref)
        return self.rotation_shake_amplitude * (ref / clipped) ** self.rotation_shake_lever_exponent

    def fingerprint(self) -> str:
        """sha256 hex digest of the canonical JSON of `to_dict()` (sorted keys, no spaces)."""
        return sha256_json(self.to_dict())

    def verdict_fingerprint(self) -> str:
        """The fingerprint of this config with the `COST_ONLY_FIELDS` at their neutral values:
        equal for two configs whose trials give the same verdicts at different cost (what a
        dataset's labels depend on)."""
        return self.replace(**{name: NEUTRAL_DEFAULTS[name] for name in COST_ONLY_FIELDS}).fingerprint()



def parse_options(pairs: list[str]) -> dict[str, object]:
    """`FIELD=VALUE` strings (CLI `--sim`) -> SimConfig changes; VALUE is JSON (true, 0.02,
    null, "pad") or else a bare string (pad).

    Raises:
        SimConfigError: a pair without "=" or a name that is not a SimConfig field.
    """
    names = {f.name for f in dataclasses.fields(SimConfig)}
    changes: dict[str, object] = {}
    for pair in pairs:
        name, sep, text = pair.partition("=")
        if not sep or name not in names:
            raise SimConfigError(f"--sim {pair!r}: expected FIELD=VALUE with a SimConfig field")
        try:
            changes[name] = json.loads(text)
        except json.JSONDecodeError:
            changes[name] = text
    return changes
