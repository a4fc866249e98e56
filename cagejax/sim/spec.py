"""The verification protocol's constants (``verify:`` in a config) and their validation.

Every number of the protocol lives in :class:`VerifySpec` (SI units: m, s, rad, kg/m³, N; the
protocol is described in docs/physics.md); :func:`parse_verify` turns a config's ``verify:`` mapping
into a spec and raises :class:`cagejax.spec.ParamError` with key ``verify.<name>`` for an unknown key
or a bad value. :func:`resolve_backend` turns ``backend: auto`` into the backend this machine runs.
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any

from ..spec import ParamError

TESTS = ("drop", "push", "shake", "transport", "move")
BACKENDS = ("auto", "mjx", "mujoco")


@dataclasses.dataclass(frozen=True)
class VerifySpec:
    """Protocol constants.

    Tests (``tests``; None = every test that applies to the hand family: drop, push, shake, plus
    transport for mobile robots):

    - *close*: the hand starts open (fingers / robots ``open_factor`` times as far from the centre)
      and its position actuators close it to the candidate's parameters in ``close_time`` (s, a
      minimum-jerk ramp), then it settles for ``settle_time`` (s). No external load acts meanwhile.
    - *drop*: gravity ``gravity`` (m/s²) along ``directions`` in-plane directions of the hand frame
      (angle ``2πk/directions``), ``drop_time`` s each. Gravity acts on the object only (the hand's
      weight is compensated: its actuators hold it).
    - *push*: a force of ``push_factor`` × the object's weight along the same directions,
      ``push_time`` s (no gravity besides; for mobile robots the floor friction still acts).
    - *shake*: the hand base oscillates in the plane, amplitude ``shake_amplitude`` (m), frequency
      ``shake_frequency`` (Hz), along ``shake_directions`` random directions (seed ``shake_seed``)
      for ``shake_time`` s, under gravity along ``shake_gravity_angle`` (rad, hand frame; default
      +y: the gripper holds the object fingers-down; mobile robots get no in-plane gravity).
    - *transport* (mobile robots): the formation moves ``transport_distance`` m along its +x axis
      and turns by ``transport_turn`` rad in ``transport_time`` s (minimum-jerk, open loop), then
      holds ``transport_hold`` s.

    3D scenes (:class:`cagejax.caging3d.Scene3D`) run the same protocol in three dimensions: drop and
    push along the six axes ±x, ±y, ±z of the hand frame (``directions`` is a 2D setting), the shake
    along ``shake_directions`` random 3D directions (seed ``shake_seed``), under the world's gravity
    (−z of the world, in the hand frame through the scene's ``hand_pose``). The hand's joints (finger
    angles, the U gripper's slides) are position servos closing from the open configuration. For the
    U gripper (the paper's random-motion test) *move*: ``move_paths`` random paths of the hand base,
    each through ``move_waypoints`` poses (a point uniform in the ball of radius ``move_distance`` m, a
    rotation about a random axis by up to ``move_angle`` rad), minimum-jerk segments of
    ``move_segment_time`` s, then ``move_hold`` s at rest, all under the world's gravity.

    Recovery: after every test's load phase the load stops (no gravity, no push, the shake's offset
    frozen, the formation at rest) for ``max(recovery_time, recovery_periods · τ)`` s, ``τ = c/k`` the
    time constant of the soft parts' spring–damper (see *Model*; 0.23 s for fig4's pads, about 5 s
    for the robots' foam under a 0.7 kg triangle: heavily damped foam creeps back slowly); then the
    outcome is decided.

    Outcomes (the object's pose is taken relative to the hand, whose frame is estimated from the
    actuated bodies; the reference is its pose when the test starts):

    - ``escaped``: its origin left the hand's region (the bounding box of the hand's parts) at some
      time of the test or the recovery: it is no longer caged.
    - ``held``: not escaped, and at the end of the recovery its pose is back within the hold
      tolerance of the reference: the soft parts held the pose once the load stopped.
    - ``squeezed``: not escaped, not back within the hold tolerance, but at the end of the recovery
      (no load) a soft part still presses it: the deepest contact between a soft geom and the
      object is at least ``squeeze_depth`` m deep (None = ``squeeze_fraction`` × the hand's soft
      thickness, :meth:`squeeze_threshold`). A geometric ``grasp`` certifies that the object is
      caged by the rigid parts and the soft parts are deformed at *every* pose of its cage, not that
      the object returns to where it started: a cage may have a neutral direction along which the
      foam is squeezed equally, and an object pushed along it stays where the push left it, still
      pressed. ``held`` or ``squeezed`` is the physical side of that claim. The contact model is
      linear (normal force ``k`` × penetration, ``k = pad_modulus · pad_area / t``), so the depth as
      a fraction of the thickness is the foam's strain: the default 10 % is a pressure of
      ``0.1 · pad_modulus`` (5 kPa, 0.6 N per face contact at the defaults), measured with
      classic MuJoCo's collision on the final positions for both backends
      (:func:`cagejax.sim.backends.soft_press_depth`; docs/physics.md gives the measured depths).
    - ``displaced``: none of these: it stayed in the cage but the soft parts neither brought it
      back nor press it.
    - ``unstable``: the simulation blew up before any escape (NaN, an object faster than
      ``unstable_speed`` m/s, or simulated time not increasing: classic MuJoCo resets the state to
      the model's default, and time to 0, when its accelerations blow up; MJX, which has no reset,
      gives NaN or huge speeds). An explosion after the origin left the region stays ``escaped``
      (an escaped object may fly off freely). Never a pass.

    Hold tolerance (``hold_distance`` m, ``hold_angle`` rad; None = from the scene): one absolute
    number cannot serve a 4 cm cross and a 40 cm triangle, so by default it follows the scene. The
    distance is the hand's soft thickness (pads, foam): a foam part compresses by at most its
    thickness, so an object that does not come back within it moved against the rigid parts, not
    into the foam; at least ``hold_size_fraction`` × the object's circumradius (hands without soft
    parts; the contact model's own softness). The angle is the rotation that moves the object's
    farthest point by that distance: ``hold_distance / circumradius`` (at most π). The geometric
    certificate says nothing finer: its pose tolerance is a tolerance of the final static pose the
    hand closes on, not a bound on the motion under a load.

    Model: 2D scenes are planar; parts are prisms ``thickness`` (m) thick along z (the hand's
    ``2·thickness``, so every contact is on side faces), object density ``density`` (kg/m³).
    Timestep ``dt`` (s). Rigid geoms: solref ``(rigid_timeconst, 1)``, friction ``rigid_friction``.
    3D: the hand base is a free body welded to the moved mocap target with solref
    ``(base_timeconst, 1)`` (s; at least ``2 dt``, MuJoCo's floor), a critically damped follower
    (40 Hz at the default 4 ms: 1 / (2π · 0.99 · base_timeconst)) that lags the path by about ``2 base_timeconst``
    (:mod:`cagejax.sim.model3d`).
    Soft geoms (pads, foam) are linear springs with a mass-independent stiffness (see
    :mod:`cagejax.sim.model`): a foam of effective compressive modulus ``pad_modulus`` (Pa) pressed
    over a contact patch ``pad_area`` (m²) of a pad ``t`` thick (the hand's pad / foam thickness, m)
    has the stiffness ``k = pad_modulus · pad_area / (softness · t)`` (N/m) per face contact
    (defaults: 50 kPa · 1.2 cm² / 6 mm = 1000 N/m, 3 N at 3 mm), damping ``pad_damping`` × critical
    (default 40: MuJoCo's soft friction is viscous, a pyramidal-cone contact slides at ``2F/(μ²c)``
    under a tangential load ``F``, ``c`` its normal damping; near-critical damping let a 10×-weight
    push slide the fig4 cross 21 mm along the pads, 40× holds it within 3 mm; foam is lossy anyway),
    MuJoCo impedance ``pad_impedance`` (constant over the penetration; closer to 1 = less friction
    creep), friction ``soft_friction``. Friction cone ``cone`` (``elliptic``, or ``pyramidal``) and
    MuJoCo's ``impratio`` (elliptic: the friction rows are ``impratio`` times harder than the normal
    row; elliptic with impratio 100 held the push but went unstable under shake at dt = 2 ms).
    Floor (mobile robots): dry friction ``floor_friction`` × weight on the object's planar joints.
    Solver: Newton, at most ``solver_iterations`` iterations of at most ``solver_ls_iterations``
    line-search steps, stopping early once the relative improvement is below ``solver_tolerance``
    (MuJoCo's ``opt.tolerance``; 1e-6 instead of MuJoCo's 1e-8, which MJX's float32 never reaches,
    so it always ran every iteration). 10 / 5 / 1e-6 instead of 20 / 10 / 1e-8 left classic
    MuJoCo's outcomes identical on the bench workload and the tests' cases (bench/README.md);
    4 / 4 did not (216 → 208 of 256 held).
    ``max_contact_points`` (MJX only, 0 = no limit; MJX's custom numeric of that name): the
    constraint solver gets only the that many deepest of the contact candidates MJX computes (every
    allowed geom pair emits 4 box–box points every step, touching or not: 56 for the fig4 cross);
    it changes nothing while at most that many points are within the contact margin.
    ``max_geom_pairs`` (MJX only, 0 = no limit, the default): each collision group (e.g. every
    box–box pair) is first culled to its that many closest pairs by bounding-sphere distance (MJX's
    broad phase). The spheres of long finger boxes are large, so the cull can drop pairs that touch:
    at 6 MJX ran 1.35x faster on the fig4 cross (14 hand–object pairs, 256/256 environments as classic
    MuJoCo), but on the H and U letters (21 pairs) and fig3b's rectangle among 4 robots it dropped
    touching pairs and let held objects escape: 61 of 66 environments held (H, U) and 38 of 72
    (fig3b), where classic MuJoCo and MJX without the cull held 66 and 42, environment for
    environment. Set it only where MJX has been checked against ``backend: mujoco`` on the scene.
    Backends: ``auto`` (the default: ``mjx`` where JAX has a GPU or TPU device, ``mujoco`` otherwise,
    see :func:`resolve_backend`), ``mjx`` (batched JAX, chunks of ``chunk_size`` ≤ 256 environments,
    ``block_steps`` steps per compiled call) or ``mujoco`` (classic ``mujoco.rollout`` on ``threads``
    threads; on a CPU-only machine the faster one, see bench/README.md).
    """
    tests: tuple[str, ...] | None = None
    directions: int = 8
    gravity: float = 9.81
    close_time: float = 0.3
    settle_time: float = 0.1
    open_factor: float = 1.2
    drop_time: float = 1.0
    push_factor: float = 10.0
    push_time: float = 1.0
    shake_amplitude: float = 0.02
    shake_frequency: float = 3.0
    shake_directions: int = 3
    shake_seed: int = 0
    shake_time: float = 2.0
    shake_gravity_angle: float = math.pi / 2
    transport_distance: float = 1.0
    transport_turn: float = math.pi / 2
    transport_time: float = 4.0
    transport_hold: float = 0.5
    move_paths: int = 3
    move_waypoints: int = 4
    move_segment_time: float = 0.5
    move_distance: float = 0.05
    move_angle: float = math.pi / 2
    move_hold: float = 0.5
    recovery_time: float = 0.5
    recovery_periods: float = 2.0
    hold_distance: float | None = None
    hold_angle: float | None = None
    hold_size_fraction: float = 0.05
    squeeze_depth: float | None = None
    squeeze_fraction: float = 0.1
    unstable_speed: float = 20.0
    dt: float = 0.002
    backend: str = "auto"
    chunk_size: int = 256
    block_steps: int = 50
    threads: int = 2
    softness: float = 1.0
    pad_modulus: float = 5.0e4
    pad_area: float = 1.2e-4
    pad_damping: float = 40.0
    pad_impedance: float = 0.99
    cone: str = "pyramidal"
    impratio: float = 1.0
    rigid_timeconst: float = 0.004
    base_timeconst: float = 0.004
    rigid_friction: float = 0.5
    soft_friction: float = 1.0
    floor_friction: float = 0.3
    thickness: float = 0.01
    density: float = 1000.0
    solver_iterations: int = 10
    solver_ls_iterations: int = 5
    solver_tolerance: float = 1e-6
    max_contact_points: int = 16
    max_geom_pairs: int = 0

    def replace(self, **kw) -> "VerifySpec":
        return dataclasses.replace(self, **kw)

    def hold_tolerance(self, soft_thickness: float, circumradius: float) -> tuple[float, float]:
        """``(distance m, angle rad)`` of the hold criterion for an object of ``circumradius`` (m) in a
        hand whose soft parts are ``soft_thickness`` (m) thick: ``hold_distance`` / ``hold_angle`` where
        given, else ``max(soft_thickness, hold_size_fraction · circumradius)`` and
        ``min(π, distance / circumradius)`` (see the class docstring)."""
        dist = self.hold_distance if self.hold_distance is not None else \
            max(float(soft_thickness), self.hold_size_fraction * float(circumradius))
        ang = self.hold_angle if self.hold_angle is not None else min(math.pi, dist / float(circumradius))
        return float(dist), float(ang)

    def squeeze_threshold(self, soft_thickness: float) -> float:
        """Penetration (m) of a soft contact after the recovery from which the object counts as still
        pressed (``squeezed``): ``squeeze_depth`` where given, else ``squeeze_fraction`` × the soft
        parts' thickness ``soft_thickness`` (m); infinite without soft parts (nothing can squeeze)."""
        if self.squeeze_depth is not None:
            return float(self.squeeze_depth)
        return self.squeeze_fraction * float(soft_thickness) if soft_thickness > 0 else math.inf

    def recovery(self, soft_time_constant: float) -> float:
        """Duration (s) of the recovery after a load, for soft parts of time constant
        ``soft_time_constant`` (s, c/k; 0 without soft parts)."""
        return max(self.recovery_time, self.recovery_periods * float(soft_time_constant))

    def pad_stiffness(self, pad_thickness: float) -> float:
        """Stiffness (N/m) of one face contact of a pad ``pad_thickness`` (m) thick:
        ``pad_modulus · pad_area / (softness · pad_thickness)``."""
        return self.pad_modulus * self.pad_area / (self.softness * max(pad_thickness, 1e-4))


_POSITIVE = {"gravity", "close_time", "drop_time", "push_factor", "push_time", "shake_amplitude",
             "shake_frequency", "shake_time", "transport_time", "move_segment_time", "hold_distance", "hold_angle", "hold_size_fraction",
             "squeeze_depth", "squeeze_fraction",
             "unstable_speed",
             "dt", "softness", "impratio", "solver_tolerance", "pad_modulus", "pad_area", "pad_damping", "rigid_timeconst", "base_timeconst", "thickness", "density"}
_NONNEG = {"settle_time", "recovery_time", "recovery_periods", "transport_distance", "transport_hold", "rigid_friction", "soft_friction",
           "move_distance", "move_hold",
           "floor_friction"}
_INTS = {"directions": 1, "shake_directions": 1, "move_paths": 1, "move_waypoints": 1, "shake_seed": 0, "chunk_size": 1, "block_steps": 1,
         "threads": 1, "solver_iterations": 1, "solver_ls_iterations": 1,
         "max_contact_points": 0, "max_geom_pairs": 0}
_ANGLES = {"shake_gravity_angle", "transport_turn", "move_angle"}


def accelerator_platforms(devices=None) -> list[str]:
    """Platforms (``gpu``, ``tpu``, ...) of JAX's devices other than the CPU; ``devices`` defaults to
    ``jax.devices()`` (an argument so tests can pass a mocked list)."""
    if devices is None:
        import jax
        devices = jax.devices()
    return [str(d.platform) for d in devices if str(d.platform) != "cpu"]


def resolve_backend(backend: str, devices=None) -> str:
    """The backend a spec's ``backend`` runs on this machine: ``auto`` is ``mjx`` where JAX has a GPU
    or TPU device (``devices``, default ``jax.devices()``) and MJX imports, classic ``mujoco``
    otherwise (MJX on a CPU ran 14× slower than classic MuJoCo, bench/README.md); ``mjx`` and
    ``mujoco`` are kept."""
    if backend != "auto":
        return backend
    if not accelerator_platforms(devices):
        return "mujoco"
    from .backends import mjx_import_error
    return "mujoco" if mjx_import_error() else "mjx"


def _number(v: Any) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)


def parse_verify(raw: dict | None) -> VerifySpec:
    """A :class:`VerifySpec` from a config's ``verify:`` mapping (None or {} = the defaults).

    ``hold_tolerance: [metres, degrees]`` is accepted as a shorthand for ``hold_distance`` and
    ``hold_angle`` (the angle in degrees there); ``hold_distance`` / ``hold_angle`` /
    ``squeeze_depth`` null = from the scene (the default). Errors are ParamError with key ``verify.<name>``.
    """
    if raw is None:
        return VerifySpec()
    if not isinstance(raw, dict):
        raise ParamError("verify", raw, "must be a mapping of protocol constants")
    fields = {f.name: f for f in dataclasses.fields(VerifySpec)}
    allowed = ", ".join([*fields, "hold_tolerance"])
    out: dict[str, Any] = {}
    for name, value in raw.items():
        key = f"verify.{name}"
        if name == "hold_tolerance":
            if not (isinstance(value, (list, tuple)) and len(value) == 2 and all(_number(v) and v > 0 for v in value)):
                raise ParamError(key, value, "must be [distance in m, angle in degrees], both > 0")
            out["hold_distance"], out["hold_angle"] = float(value[0]), math.radians(float(value[1]))
        elif name not in fields:
            raise ParamError(key, value, f"unknown key; allowed: {allowed}")
        elif name in ("hold_distance", "hold_angle", "squeeze_depth") and value is None:
            out[name] = None
        elif name == "tests":
            if value is None:
                out[name] = None
                continue
            items = [value] if isinstance(value, str) else value
            if not isinstance(items, (list, tuple)) or not items or \
                    any(not isinstance(t, str) or t not in TESTS for t in items) or len(set(items)) != len(items):
                raise ParamError(key, value, f"must be a non-empty list of distinct tests from {', '.join(TESTS)}")
            out[name] = tuple(items)
        elif name == "backend":
            if value not in BACKENDS:
                raise ParamError(key, value, f"must be one of {', '.join(BACKENDS)}")
            out[name] = value
        elif name in _INTS:
            if isinstance(value, bool) or not isinstance(value, int) or value < _INTS[name]:
                raise ParamError(key, value, f"must be an integer >= {_INTS[name]}")
            if name == "chunk_size" and value > 256:
                raise ParamError(key, value, "must be at most 256 (larger vmaps can hang jaxlib's CPU solver)")
            out[name] = value
        elif name == "open_factor":
            if not _number(value) or not value >= 1.0:
                raise ParamError(key, value, "must be a number >= 1 (1 = start closed)")
            out[name] = float(value)
        elif name == "cone":
            if value not in ("elliptic", "pyramidal"):
                raise ParamError(key, value, "must be elliptic or pyramidal (MuJoCo friction cone)")
            out[name] = value
        elif name == "pad_impedance":
            if not _number(value) or not 0.0 < value <= 0.9999:
                raise ParamError(key, value, "must be a number in (0, 0.9999] (MuJoCo impedance)")
            out[name] = float(value)
        elif name in _ANGLES:
            if not _number(value):
                raise ParamError(key, value, "must be an angle in radians")
            out[name] = float(value)
        elif name in _POSITIVE:
            if not _number(value) or not value > 0:
                raise ParamError(key, value, "must be a number > 0 (SI units)")
            out[name] = float(value)
        elif name in _NONNEG:
            if not _number(value) or not value >= 0:
                raise ParamError(key, value, "must be a number >= 0 (SI units)")
            out[name] = float(value)
        else:  # pragma: no cover - every field is classified above
            raise ParamError(key, value, "not configurable")
    spec = VerifySpec(**out)
    if spec.rigid_timeconst < 2 * spec.dt:
        raise ParamError("verify.rigid_timeconst", spec.rigid_timeconst,
                         f"must be at least 2·dt = {2 * spec.dt:g} s (MuJoCo clamps it otherwise)")
    return spec
