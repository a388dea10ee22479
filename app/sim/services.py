"""The simulated services: camera, robot and devices, acting on one :class:`World`.

Each service is a class whose protocol methods are marked with :func:`method`,
naming the pydantic model their ``params`` are validated with. A method returns
its result (a dict) or raises :class:`Refused`; it may send progress notifications
through the ``progress`` callable it is given.
"""

from __future__ import annotations

import asyncio
import math
import time
import zlib
from collections.abc import Awaitable, Callable
from dataclasses import dataclass
from typing import Any, Literal

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, field_validator

from app.sim.world import SpawnError, World
from interpreter.protocol import Event, PerceivedObject, PerceptionResult, Trajectory
from planner.cell import Device

Progress = Callable[[dict[str, Any]], Awaitable[None]]

START_TOLERANCE = 0.01
"""Largest distance (rad, per joint) of a trajectory's first point from the current joints."""

LIMIT_TOLERANCE = 0.02
"""Relative slack on velocity and acceleration limits (given values and finite differences)."""

PROGRESS_PERIOD_S = 0.05
"""Wall-clock period of `execute_trajectory` progress notifications, seconds."""


class Refused(Exception):
    """The service will not do what was asked (answered with error code ``refused``)."""


@dataclass
class MethodSpec:
    """One protocol method of a service."""

    name: str
    params: type[BaseModel]
    doc: str
    handler: Callable


def method(params: type[BaseModel]):
    """Mark a service method as a protocol method whose params are validated by ``params``."""

    def deco(fn):
        fn._rpc_params = params
        return fn

    return deco


class NoParams(BaseModel):
    """No parameters."""

    model_config = ConfigDict(extra="forbid")


class Service:
    """Base of the simulated services."""

    kind = "service"

    def __init__(self, srv_id: str, world: World, time_scale: float):
        self.id = srv_id
        self.world = world
        self.time_scale = time_scale
        #: Sends an :class:`~interpreter.protocol.Event` to every client (set by the host).
        self.announce: Callable[[Event], Awaitable[None]] | None = None

    def methods(self) -> dict[str, MethodSpec]:
        """The protocol methods of this service by name (with the scene's simulated faults
        of this service, :attr:`app.sim.scene.Scene.faults`, wrapped around them)."""
        cached = self.__dict__.get("_methods")
        if cached is not None:
            return cached
        out = {}
        for name in dir(type(self)):
            fn = getattr(type(self), name)
            params = getattr(fn, "_rpc_params", None)
            if params is not None:
                out[name] = MethodSpec(name, params, (fn.__doc__ or "").strip(), getattr(self, name))
        scene = self.world.scene
        faults = [f for f in (scene.faults if scene is not None else []) if f.service == self.id]
        if faults:
            # one generator per service, drawn once per call of a faulted method, in call order
            rng = np.random.default_rng([self.world.seed, 11, zlib.crc32(self.id.encode())])
            for spec in out.values():
                mine = [f for f in faults if f.method in (None, spec.name)]
                if mine:
                    spec.handler = _faulty(self.id, spec.name, spec.handler, mine, rng)
        self._methods = out
        return out

    async def sleep(self, seconds: float) -> None:
        """Sleep ``seconds`` of simulated time (× time_scale of wall time)."""
        if self.time_scale > 0 and seconds > 0:
            await asyncio.sleep(seconds * self.time_scale)

    async def shutdown(self) -> None:
        """Bring the device to its safe state (called when the simulation stops)."""


def _faulty(srv_id: str, name: str, handler: Callable, faults: list, rng: np.random.Generator):
    """``handler`` failing as ``faults`` say: an error (:class:`Refused`) or no answer."""
    p_error = min(1.0, sum(f.error_probability for f in faults))
    p_timeout = min(1.0 - p_error, sum(f.timeout_probability for f in faults))

    async def call(params: Any, progress: Progress) -> dict:
        u = float(rng.random())
        if u < p_error:
            raise Refused(f"simulated fault: the call failed (error_probability {p_error:g})")
        if u < p_error + p_timeout:
            await asyncio.Event().wait()  # never answered: the caller's timeout decides
        return await handler(params, progress)

    return call


# --------------------------------------------------------------------------- camera


class CameraService(Service):
    """Perception: reports the objects the cell's camera sees."""

    kind = "camera"

    @method(NoParams)
    async def capture(self, params: NoParams, progress: Progress) -> dict:
        """Take an image; the result is the perception result (objects in view, sorted by id)."""
        seen = self.world.capture()
        scene = self.world.scene
        if scene is not None and (scene.miss_probability > 0 or scene.false_detection_rate > 0):
            seen = self._imperfect(seen, scene)
        return seen.model_dump(mode="json")

    def _imperfect(self, seen: PerceptionResult, scene: Any) -> PerceptionResult:
        """``seen`` with the scene's missed and false detections (seeded per image)."""
        from app.sim.scene import BinSpawn
        from app.sim.world import CLEARANCE, half_extents_world
        from planner.geometry import Pose, rot_z, translation

        w = self.world
        rng = np.random.default_rng([w.seed, w.captures, 7])
        kept = [o for o in seen.objects if not rng.random() < scene.miss_probability]
        bins = [s for s in scene.spawns if isinstance(s, BinSpawn)]
        ghosts: list[PerceivedObject] = []
        for _ in range(int(rng.poisson(scene.false_detection_rate)) if bins else 0):
            spawn = bins[int(rng.integers(len(bins)))]
            c = spawn.objects[int(rng.integers(len(spawn.objects)))]
            t = scene.object_type(c.type)
            b = next(b for b in w.cell.bins if b.name == spawn.bin)
            lx, ly, _ = b.inner_size
            yaw = float(rng.uniform(-math.pi, math.pi))
            e = half_extents_world(t.shape, rot_z(yaw)[:3, :3])
            x = float(rng.uniform(-max(0.0, lx / 2 - e[0]), max(0.0, lx / 2 - e[0])))
            y = float(rng.uniform(-max(0.0, ly / 2 - e[1]), max(0.0, ly / 2 - e[1])))
            T = b.pose.matrix() @ translation(x, y, 0.0) @ rot_z(yaw)
            z = w._support_height(t.shape, T, below=math.inf, skip=set(), flat_only=True)
            T[2, 3] = z + half_extents_world(t.shape, T[:3, :3])[2] + CLEARANCE
            ghosts.append(PerceivedObject(
                id=f"ghost_{w.captures}_{len(ghosts)}", type=t.name, dimensions=t.dimensions(),
                shape=t.shape, pose=Pose.from_matrix(T), symmetry=t.symmetry, mass=t.mass,
                grasps=list(t.grasps), meta={"color": list(t.color)}))
        return PerceptionResult(timestamp=seen.timestamp,
                                objects=sorted(kept + ghosts, key=lambda o: o.id))


# --------------------------------------------------------------------------- robot


class PortParams(BaseModel):
    """A digital input or output port."""

    model_config = ConfigDict(extra="forbid")

    port: int = Field(..., ge=0, le=1023, description="Port number.")


class OutputParams(PortParams):
    """A digital output and the value to set."""

    value: bool = Field(..., description="New state: true = on.")


class TrajectoryParams(Trajectory):
    """The trajectory to execute (the trajectory wire format)."""


class SafetyStopParams(BaseModel):
    """A safety stop the simulated safety controller raises."""

    model_config = ConfigDict(extra="forbid")

    kind: Literal["protective_stop", "emergency_stop"] = Field(
        "protective_stop", description="Protective stop (a collision, a light curtain) or e-stop.")
    reason: str = Field("triggered", max_length=500, description="Why, as the controller tells it.")


def _interp(times: np.ndarray, Q: np.ndarray, t: float) -> np.ndarray:
    i = int(np.searchsorted(times, t, side="right"))
    if i <= 0:
        return Q[0].copy()
    if i >= len(times):
        return Q[-1].copy()
    a = (t - times[i - 1]) / (times[i] - times[i - 1])
    return Q[i - 1] + a * (Q[i] - Q[i - 1])


class RobotService(Service):
    """The arm: joints, trajectory execution and the tool's digital I/O."""

    kind = "robot"

    def __init__(self, srv_id: str, world: World, time_scale: float):
        super().__init__(srv_id, world, time_scale)
        self._motion: asyncio.Task | None = None
        self._trajectory_t = 0.0
        self._stop = asyncio.Event()
        self._stop_reason = ""
        #: ``normal``, or the latched safety stop (``protective_stop``/``emergency_stop``).
        self.safety = "normal"
        self.safety_reason = ""

    @property
    def moving(self) -> bool:
        """Whether a trajectory is being executed now."""
        return self._motion is not None and not self._motion.done()

    def _halt(self, reason: str) -> bool:
        """Stop the current motion where it is; its answer gives ``reason``. True if it moved."""
        moving = self.moving
        if moving:
            self._stop_reason = reason
        self._stop.set()
        return moving

    def check_trajectory(self, traj: Trajectory) -> None:
        """Raise :class:`Refused` naming the first reason ``traj`` cannot be executed."""
        r = self.world.robot
        n = r.dof
        if list(traj.joint_names) != list(r.joint_names):
            raise Refused(f"joint_names must be {list(r.joint_names)} (got {list(traj.joint_names)})")
        pts = traj.points
        for i, p in enumerate(pts):
            for what, vals in (("positions", p.positions), ("velocities", p.velocities),
                               ("accelerations", p.accelerations)):
                if vals is None:
                    continue
                if len(vals) != n:
                    raise Refused(f"points.{i}.{what}: {len(vals)} values for {n} joints")
                if not all(math.isfinite(v) for v in vals):
                    raise Refused(f"points.{i}.{what}: contains NaN or infinity")
            if not math.isfinite(p.t):
                raise Refused(f"points.{i}.t: not finite")
        if pts[0].t != 0:
            raise Refused(f"points.0.t must be 0 (got {pts[0].t})")
        for i in range(1, len(pts)):
            if not pts[i].t > pts[i - 1].t:
                raise Refused(f"points.{i}.t: time must increase ({pts[i - 1].t} then {pts[i].t})")
        Q = np.array([p.positions for p in pts])
        T = np.array([p.t for p in pts])
        dev = np.abs(Q[0] - self.world.joints)
        if dev.max() > START_TOLERANCE:
            j = int(dev.argmax())
            raise Refused(
                f"the first point is {dev.max():.4f} rad from the current joints at {r.joint_names[j]} "
                f"(current {self.world.joints[j]:.4f}, first point {Q[0, j]:.4f}; tolerance {START_TOLERANCE} rad)"
            )
        lo, hi = np.asarray(r.lower), np.asarray(r.upper)
        bad = np.argwhere((Q < lo - 1e-6) | (Q > hi + 1e-6))
        if len(bad):
            i, j = (int(v) for v in bad[0])
            raise Refused(f"points.{i}.positions: {r.joint_names[j]} = {Q[i, j]:.4f} outside [{lo[j]:.4f}, {hi[j]:.4f}]")
        vmax = np.asarray(r.vmax) * (1 + LIMIT_TOLERANCE) + 1e-6
        amax = np.asarray(r.amax) * (1 + LIMIT_TOLERANCE) + 1e-6

        def over(values: np.ndarray, limit: np.ndarray, what: str, index_of) -> None:
            bad = np.argwhere(np.abs(values) > limit)
            if len(bad):
                i, j = (int(v) for v in bad[0])
                raise Refused(
                    f"{what} of {r.joint_names[j]} is {abs(values[i, j]):.4f} at {index_of(i)}, "
                    f"over the limit {limit[j] / (1 + LIMIT_TOLERANCE):.4f}"
                )

        V = [p.velocities for p in pts]
        if all(v is not None for v in V):
            over(np.array(V), vmax, "velocity", lambda i: f"points.{i}")
        A = [p.accelerations for p in pts]
        if all(a is not None for a in A):
            over(np.array(A), amax, "acceleration", lambda i: f"points.{i}")
        if len(pts) >= 2:
            dt = np.diff(T)
            vfd = np.diff(Q, axis=0) / dt[:, None]
            over(vfd, vmax, "mean velocity", lambda i: f"points.{i}..{i + 1}")
            if len(pts) >= 3:
                afd = np.diff(vfd, axis=0) / ((dt[1:] + dt[:-1]) / 2)[:, None]
                over(afd, amax, "finite-difference acceleration", lambda i: f"points.{i}..{i + 2}")

    @method(NoParams)
    async def get_joints(self, params: NoParams, progress: Progress) -> dict:
        """The current joint positions."""
        return {"joint_names": list(self.world.robot.joint_names),
                "positions": [float(v) for v in self.world.joints]}

    @method(TrajectoryParams)
    async def execute_trajectory(self, params: TrajectoryParams, progress: Progress) -> dict:
        """Move along the trajectory in (scaled) real time; answers when the motion ends."""
        if self.safety != "normal":
            raise Refused(f"{self.safety.replace('_', ' ')} active ({self.safety_reason}): "
                          "call reset_protective_stop first")
        if self._motion is not None and not self._motion.done():
            raise Refused("a trajectory is already executing")
        self.check_trajectory(params)
        self._motion = asyncio.current_task()
        self._stop.clear()
        self._stop_reason = ""
        T = np.array([p.t for p in params.points])
        Q = np.array([p.positions for p in params.points])
        duration = float(T[-1])
        speed = self.world.scene.robot_speed if self.world.scene is not None else 1.0
        t0 = time.monotonic()
        completed = True
        slips = self.world.slips()  # parts that slip off at a fraction of this motion

        def slip_until(t: float) -> None:
            while slips and t >= slips[0][1] * duration:
                self.world.joints = _interp(T, Q, slips[0][1] * duration)
                self.world.slip(slips.pop(0)[0])
                self.world.joints = _interp(T, Q, t)

        try:
            if self.time_scale > 0 and duration > 0:
                wall = duration / speed * self.time_scale
                last_sent = -math.inf
                while True:
                    el = time.monotonic() - t0
                    if el >= wall:
                        break
                    t = el / self.time_scale * speed
                    self.world.joints = _interp(T, Q, t)
                    slip_until(t)
                    self._trajectory_t = t
                    if el - last_sent >= PROGRESS_PERIOD_S:
                        last_sent = el
                        await progress({"t": t, "fraction": t / duration,
                                        "positions": [float(v) for v in self.world.joints]})
                    try:
                        await asyncio.wait_for(self._stop.wait(), min(0.01, wall - el))
                        completed = False
                        break
                    except TimeoutError:
                        pass
            if completed:
                self.world.joints = Q[-1].copy()
                self._trajectory_t = duration
                slip_until(duration)
        finally:
            self._motion = None
            self.world.moved()
        positions = [float(v) for v in self.world.joints]
        await progress({"t": self._trajectory_t, "fraction": self._trajectory_t / duration if duration else 1.0,
                        "positions": positions})
        out = {"completed": completed, "joint_names": list(self.world.robot.joint_names),
               "positions": positions, "duration": duration, "t": self._trajectory_t,
               "elapsed": self._trajectory_t / speed, "wall_s": time.monotonic() - t0}
        if not completed:
            out["reason"] = self._stop_reason or "stopped"
        return out

    @method(NoParams)
    async def stop(self, params: NoParams, progress: Progress) -> dict:
        """Stop the current motion where it is (its `execute_trajectory` answers `completed: false`)."""
        return {"stopped": self._halt("stopped by a robot.stop call")}

    @method(SafetyStopParams)
    async def protective_stop(self, params: SafetyStopParams, progress: Progress) -> dict:
        """Simulate the safety controller: stop now, report the event to every client, latch.

        Motion is refused until `reset_protective_stop`."""
        self.safety, self.safety_reason = params.kind, params.reason
        if self.announce is not None:  # the event reaches clients before the motion's answer
            await self.announce(Event(event=params.kind, service=self.id, reason=params.reason))
        moving = self._halt(f"{params.kind.replace('_', ' ')}: {params.reason}")
        return {"safety": self.safety, "stopped": moving}

    @method(NoParams)
    async def reset_protective_stop(self, params: NoParams, progress: Progress) -> dict:
        """Clear a latched protective or emergency stop (the operator's explicit action)."""
        was = self.safety
        self.safety, self.safety_reason = "normal", ""
        if was != "normal" and self.announce is not None:
            await self.announce(Event(event="protective_stop_cleared", service=self.id,
                                      reason=f"{was} cleared"))
        return {"safety": "normal", "cleared": was != "normal"}

    @method(OutputParams)
    async def set_digital_output(self, params: OutputParams, progress: Progress) -> dict:
        """Switch a digital output; a tool's output grips (on) or releases (off) objects at its TCP."""
        return self.world.set_output(params.port, params.value)

    @method(PortParams)
    async def get_digital_input(self, params: PortParams, progress: Progress) -> dict:
        """Read a digital input: input n is the vacuum/grip sensor of the tool driven by output n."""
        return {"port": params.port, "value": self.world.holding(params.port)}

    @method(NoParams)
    async def get_state(self, params: NoParams, progress: Progress) -> dict:
        """Joints, motion, digital I/O and what each tool holds."""
        w = self.world
        ports = sorted({p for t in w.cell.tools for p in t.outputs}
                       | {z.output for t in w.cell.tools for z in getattr(t, "zones", [])})
        return {
            "joint_names": list(w.robot.joint_names),
            "positions": [float(v) for v in w.joints],
            "moving": self.moving,
            "safety": self.safety,
            "digital_outputs": {str(k): v for k, v in sorted(w.outputs.items())},
            "digital_inputs": {str(p): w.holding(p) for p in ports},
            "attached": {str(p): w.attached_to(p) for p in ports if w.attached_to(p)},
        }

    async def shutdown(self) -> None:
        self._halt("the robot service is shutting down")


# --------------------------------------------------------------------------- devices


class ShakeParams(BaseModel):
    """How long to shake."""

    model_config = ConfigDict(extra="forbid")

    seconds: float = Field(1.0, gt=0, le=60, description="Shaking time, seconds (scaled by time_scale).")


class VibratorService(Service):
    """A vibration generator under a bin: shaking reshuffles the objects in it."""

    kind = "vibrator"

    def __init__(self, srv_id: str, world: World, time_scale: float, target: str):
        super().__init__(srv_id, world, time_scale)
        self.target = target
        self.running = False
        self._stop = asyncio.Event()

    @method(ShakeParams)
    async def start(self, params: ShakeParams, progress: Progress) -> dict:
        """Shake the bin for `seconds`; answers when done, the bin's objects at new random poses."""
        if self.running:
            raise Refused("the vibrator is already running")
        self.running = True
        self._stop.clear()
        try:
            if self.time_scale > 0:
                try:
                    await asyncio.wait_for(self._stop.wait(), params.seconds * self.time_scale)
                except TimeoutError:
                    pass
            try:
                moved = self.world.reshuffle_bin(self.target)
            except SpawnError as e:
                raise Refused(str(e)) from None
        finally:
            self.running = False
        return {"bin": self.target, "shuffled": moved, "running": False}

    @method(NoParams)
    async def stop(self, params: NoParams, progress: Progress) -> dict:
        """Stop shaking now (a running `start` ends early)."""
        self._stop.set()
        return {"running": False}

    @method(NoParams)
    async def status(self, params: NoParams, progress: Progress) -> dict:
        """Whether the vibrator runs."""
        return {"bin": self.target, "running": self.running}

    async def shutdown(self) -> None:
        self._stop.set()
        self.running = False


class AdvanceParams(BaseModel):
    """How long the belt runs."""

    model_config = ConfigDict(extra="forbid")

    seconds: float = Field(1.0, ge=0, le=60, description="Belt travel time, seconds (scaled by time_scale).")


class ConveyorService(Service):
    """A belt conveyor: carries placed objects away and brings the next box to the pick spot."""

    kind = "conveyor"

    def __init__(self, srv_id: str, world: World, time_scale: float, target: str):
        super().__init__(srv_id, world, time_scale)
        self.target = target
        self.running = False
        self._stop = asyncio.Event()

    @method(AdvanceParams)
    async def advance(self, params: AdvanceParams, progress: Progress) -> dict:
        """Run the belt: objects placed on it leave, the next queued box arrives if the spot is free.

        A `stop` during the run ends it early: nothing is carried away, nothing arrives."""
        if self.running:
            raise Refused("the conveyor is already moving")
        self.running = True
        self._stop.clear()
        try:
            if self.time_scale > 0 and params.seconds > 0:
                try:
                    await asyncio.wait_for(self._stop.wait(), params.seconds * self.time_scale)
                    return {**self.world.conveyor_status(self.target), "carried_away": [],
                            "arrived": None, "running": False, "stopped": True}
                except TimeoutError:
                    pass
            return {**self.world.conveyor_advance(self.target), "running": False}
        finally:
            self.running = False

    @method(NoParams)
    async def stop(self, params: NoParams, progress: Progress) -> dict:
        """Stop the belt now (a running `advance` ends early, carrying nothing)."""
        self._stop.set()
        return {"running": False}

    @method(NoParams)
    async def status(self, params: NoParams, progress: Progress) -> dict:
        """What is on the belt, at the pick spot and still queued."""
        return {**self.world.conveyor_status(self.target), "running": self.running}

    async def shutdown(self) -> None:
        self._stop.set()
        self.running = False


class SlotParams(BaseModel):
    """The box to find slots for."""

    model_config = ConfigDict(extra="forbid")

    box_size: tuple[float, float, float] = Field(..., description="Box size along the pallet's x, y, z, metres.")
    gap: float = Field(0.005, ge=0, le=0.2, description="Gap between neighbouring boxes, metres.")
    max_slots: int = Field(0, ge=0, description="Return at most this many slots (0: all).")

    @field_validator("box_size")
    @classmethod
    def _positive(cls, v):
        if not all(math.isfinite(c) and c > 0 for c in v):
            raise ValueError("box_size must be three positive sizes")
        return v


class PalletPatternService(Service):
    """A palletisation pattern: free slot poses on a pallet for a box size."""

    kind = "pallet_pattern"

    def __init__(self, srv_id: str, world: World, time_scale: float, target: str):
        super().__init__(srv_id, world, time_scale)
        self.target = target

    @method(SlotParams)
    async def next_slots(self, params: SlotParams, progress: Progress) -> dict:
        """Free slots (lowest first) of a rows × cols layer pattern for boxes of `box_size`."""
        out = self.world.pallet_slots(self.target, params.box_size, params.gap)
        if params.max_slots:
            out["slots"] = out["slots"][: params.max_slots]
        return out

    @method(NoParams)
    async def reset(self, params: NoParams, progress: Progress) -> dict:
        """A fresh pallet: the full one (every object on it) is taken away."""
        return {"pallet": self.target, "removed": self.world.clear_pallet(self.target)}


class IoService(Service):
    """Plain digital I/O of a device (inputs read back the outputs)."""

    kind = "io"

    def __init__(self, srv_id: str, world: World, time_scale: float):
        super().__init__(srv_id, world, time_scale)
        self.values: dict[int, bool] = {}

    @method(OutputParams)
    async def set_digital_output(self, params: OutputParams, progress: Progress) -> dict:
        """Set an output."""
        self.values[params.port] = params.value
        return {"port": params.port, "value": params.value}

    @method(PortParams)
    async def get_digital_input(self, params: PortParams, progress: Progress) -> dict:
        """Read an input (the output of the same number)."""
        return {"port": params.port, "value": self.values.get(params.port, False)}

    async def shutdown(self) -> None:
        self.values.clear()


def build_services(world: World, time_scale: float) -> dict[str, Service]:
    """Every simulated service of ``world``'s cell, by service id."""
    cell = world.cell
    out: dict[str, Service] = {
        cell.camera.id: CameraService(cell.camera.id, world, time_scale),
        "robot": RobotService("robot", world, time_scale),
    }
    for d in cell.devices:
        out[d.id] = _device(d, world, time_scale)
    for i, f in enumerate(world.scene.faults if world.scene is not None else []):
        svc = out.get(f.service)
        if svc is None:
            raise ValueError(f"faults.{i}.service: no service {f.service!r} in cell {cell.name!r}")
        if f.method is not None and f.method not in svc.methods():
            raise ValueError(f"faults.{i}.method: service {f.service!r} has no method "
                             f"{f.method!r} (methods: {', '.join(sorted(svc.methods()))})")
    return out


def _device(d: Device, world: World, time_scale: float) -> Service:
    cell = world.cell
    if d.kind == "vibrator":
        target = d.target or (cell.bins[0].name if cell.bins else None)
        if target is None or target not in {b.name for b in cell.bins}:
            raise ValueError(f"device {d.id!r}: a vibrator needs a bin target")
        return VibratorService(d.id, world, time_scale, target)
    if d.kind == "conveyor":
        target = d.target or (cell.conveyors[0].name if cell.conveyors else None)
        if target is None or target not in {c.name for c in cell.conveyors}:
            raise ValueError(f"device {d.id!r}: a conveyor needs a conveyor target")
        return ConveyorService(d.id, world, time_scale, target)
    if d.kind == "pallet_pattern":
        target = d.target or (cell.pallets[0].name if cell.pallets else None)
        if target is None or target not in {p.name for p in cell.pallets}:
            raise ValueError(f"device {d.id!r}: a pallet pattern needs a pallet target")
        return PalletPatternService(d.id, world, time_scale, target)
    return IoService(d.id, world, time_scale)
