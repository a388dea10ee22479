"""The 3D view: a viser scene of the cell, the robot, objects, tool paths and a pose gizmo.

The viser server runs in this process (its own thread and event loop) and is
reached only through the app at ``/viser/`` (:mod:`app.routers.scene`), whose
middleware checks Host, token and Origin. It opens **no TCP port**: it listens
on a Unix socket in a private folder (mode 0700, see :class:`PrivateSocket`)
and its handshake also requires a per-process secret header, no ``Origin`` and
a fixed ``Host`` — only the app's proxy has the secret. viser 1.1.1 has no
option for a Unix socket, so :func:`_viser_on_private_socket` hands its server
module a ``websockets`` whose ``serve`` listens there; if viser ever stops
using it, :class:`Scene3D` refuses to start rather than open a TCP port. What
it shows:

* the cell of the program being edited: obstacles, bins, pallets, conveyors,
  the camera, and the robot's links (pinocchio forward kinematics of the
  visual model, meshes loaded by trimesh);
* while a run is followed: the robot at the joints its ``robot_progress``
  events report, the perceived objects (``{srv}_perception`` variables), the
  attached and placed objects, and the tool path of each planned trajectory;
* a transform gizmo at the pose parameter of the node selected in the editor —
  arrows to move it and, on a larger gizmo of its own, rings to turn it, so the
  rings lie outside the arrows; sized to the cell; dragging it sends
  :class:`~app.routers.schemas.ParamEditedMessage` to the editor's scene
  WebSocket, which writes the node's parameter (or the variable the node takes
  its target from). A pose given in a named frame of the cell (``frame``: the
  tray, a bin…) is shown at its world pose with that frame's axes, and a drag
  writes it back relative to that frame; an offset (a Relative move's) is drawn
  from the pose it is relative to and written back as an offset;
* placed objects where they come to rest (the simulated world's rule), and, for a
  new editor session with no run going, the cell at rest (:meth:`Scene3D.rest`).

Viser callbacks run on viser's threads; they hand work to the app's loop with
``loop.call_soon_threadsafe``.
"""

from __future__ import annotations

import asyncio
import contextlib
import hmac
import logging
import os
import queue
import secrets
import shutil
import socket
import stat
import tempfile
import threading
import time
import types
from pathlib import Path
from typing import Any

import numpy as np

from app.routers.schemas import ParamEditedMessage, SceneStatusMessage, SelectRequest
from planner.cell import Cell, CellError, load_cell, resolve_sample
from planner.geometry import WORLD_FRAME, FramedPose, Pose

log = logging.getLogger(__name__)

CELL_COLOUR = (150, 150, 160)
BIN_COLOUR = (70, 110, 170)
PALLET_COLOUR = (170, 130, 80)
CONVEYOR_COLOUR = (60, 60, 60)
OBJECT_COLOUR = (230, 150, 40)
ATTACHED_COLOUR = (60, 190, 90)
PLACED_COLOUR = (120, 120, 200)
PATH_COLOUR = (220, 40, 160)
COLLISION_COLOUR = (225, 45, 45)
"""Where a failed plan's target collides: the robot's ghost there and what it hits."""
GIZMO_SCALE = 0.35
"""Length of the gizmo's arrows, metres, in a cell about a metre across (it grows with the
cell: :meth:`Scene3D.gizmo_scale`): about 65 px in the docked view, 80 px enlarged."""
RINGS_SCALE = 1.7
"""Size of the rotation rings' gizmo against the arrows': its rings (at 0.65 of its size)
lie just outside the arrows' tips, so a press on an arrow never turns the target."""


def _rgb(c) -> tuple[int, int, int]:
    return tuple(int(round(255 * float(v))) for v in c)  # type: ignore[return-value]


def _pose(p: Any) -> Pose | None:
    try:
        return Pose.model_validate(p)
    except Exception:
        return None


def _framed(p: Any) -> FramedPose | None:
    """A pose parameter's value (world, or in the frame it names), or None when not a pose."""
    try:
        return FramedPose.model_validate(p)
    except Exception:
        return None


def _extent(cell: Cell) -> tuple[np.ndarray, float]:
    """The middle of a cell's robot base and furniture (bins, pallets, conveyors), and their
    extent in metres (at least 1)."""
    pts = [np.asarray(cell.robot.base_pose.position, dtype=float)]
    pts += [np.asarray(x.pose.position, dtype=float)
            for x in (*cell.bins, *cell.pallets, *cell.conveyors)]
    span = float(np.max(np.ptp(np.array(pts), axis=0))) if len(pts) > 1 else 1.0
    return np.mean(pts, axis=0), max(1.0, span)


SECRET_HEADER = "X-Kilobot-Viser-Secret"
"""Header carrying the per-process secret the viser handshake requires."""
VISER_HOST = "kilobot-viser"
"""``Host`` the viser handshake requires (the proxy's; no browser sends it)."""


class PrivateSocket:
    """A listening Unix socket in a fresh folder only this user can enter, and a secret.

    It is bound here, in the caller's thread, so a failure is an exception at
    start (not a retry loop inside viser). :meth:`check` is viser's handshake
    hook: the secret header, ``Host`` :data:`VISER_HOST`, no ``Origin`` and a
    WebSocket upgrade are required, anything else is refused before viser sees it.
    """

    def __init__(self):
        base = tempfile.gettempdir() if len(tempfile.gettempdir()) < 60 else "/tmp"
        _remove_stale(Path(base))  # (the limit: sun_path is ~107 bytes)
        self.folder = Path(tempfile.mkdtemp(prefix="kilobot-3d-", dir=base))  # mode 0700
        self.path = str(self.folder / "viser.sock")
        self.secret = secrets.token_urlsafe(32)
        self.sock = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
        try:
            self.sock.bind(self.path)
            os.chmod(self.path, 0o600)
            self.sock.listen(64)
        except OSError:
            self.close()
            raise
        self.used = False
        self.refused = 0

    def check(self, connection, request):
        """viser's ``process_request``: None lets the handshake go on, else the refusal."""
        h = request.headers
        problem = None
        if not hmac.compare_digest(h.get(SECRET_HEADER, "").encode(), self.secret.encode()):
            problem = (403, "the 3D view is reached only through the KiloBot IDE at /viser/")
        elif h.get("Host", "") != VISER_HOST:
            problem = (421, "host refused")
        elif "Origin" in h:
            problem = (403, "origin refused")
        elif h.get("Upgrade", "").lower() != "websocket":
            problem = (404, "the 3D view page is served by the IDE at /viser/")
        if problem is None:
            return None
        self.refused += 1
        return connection.respond(*problem)

    def close(self) -> None:
        """Close the socket and remove its folder."""
        with contextlib.suppress(OSError):
            self.sock.close()
        shutil.rmtree(self.folder, ignore_errors=True)


def _remove_stale(base: Path) -> None:
    """Remove this user's ``kilobot-3d-*`` folders whose socket nobody listens on (left by a
    killed server). Linux only (it reads ``/proc/net/unix``); elsewhere nothing is removed."""
    try:
        listening = {line.split()[-1] for line in
                     Path("/proc/net/unix").read_text().splitlines()[1:]
                     if len(line.split()) > 7}
    except OSError:
        return
    for d in base.glob("kilobot-3d-*"):
        with contextlib.suppress(OSError):
            st = d.lstat()
            if stat.S_ISDIR(st.st_mode) and st.st_uid == os.getuid() \
                    and time.time() - st.st_mtime > 60 \
                    and str(d / "viser.sock") not in listening:  # (60 s: not one being made)
                shutil.rmtree(d)


_PRIVATE: dict[str, PrivateSocket] = {}
_PRIVATE_LOCK = threading.Lock()


def _viser_on_private_socket() -> None:
    """Give viser's server module a ``websockets`` whose ``serve`` uses a :class:`PrivateSocket`.

    viser 1.1.1 calls ``websockets.asyncio.server.serve(handler, host, port, ...)``
    from ``viser.infra._infra``. For a ``host`` registered in ``_PRIVATE`` the
    replacement listens on that Unix socket and runs the private socket's check
    before the handshake; any other host goes to the real ``serve`` unchanged.
    Only viser's own module sees the replacement.
    """
    import websockets
    import websockets.asyncio
    import websockets.asyncio.server as real_server
    from viser.infra import _infra

    with _PRIVATE_LOCK:
        if getattr(_infra.websockets, "_kilobot_private", False):
            return
        _infra.websockets = _shim(  # type: ignore[attr-defined]
            websockets, _kilobot_private=True,
            asyncio=_shim(websockets.asyncio, server=_shim(real_server, serve=_serve)))


def _shim(real, **over):
    """A module that is ``real`` except for the names in ``over``."""
    m = types.ModuleType(real.__name__)
    m.__dict__.update(over)
    m.__getattr__ = lambda name: getattr(real, name)  # type: ignore[method-assign]
    return m


def _serve(handler, host=None, port=None, **kwargs):
    """``websockets.asyncio.server.serve`` as viser's module sees it (see above)."""
    import websockets.asyncio.server as real_server

    with _PRIVATE_LOCK:
        priv = _PRIVATE.pop(host, None) if isinstance(host, str) else None
    if priv is None:
        return real_server.serve(handler, host, port, **kwargs)
    priv.used = True
    kwargs["process_request"] = priv.check
    kwargs["origins"] = [None]  # second line: a handshake with any Origin is refused
    return real_server.serve(handler, unix=True, sock=priv.sock, **kwargs)


class Scene3D:
    """The viser server and what it shows (see the module doc)."""

    def __init__(self, loop: asyncio.AbstractEventLoop | None = None,
                 workspace: Path | None = None):
        import rich
        import viser

        self.loop = loop
        #: The workspace whose ``cells/`` cell names are also looked up in.
        self.workspace = workspace
        _viser_on_private_socket()
        self.private = PrivateSocket()
        key = f"kilobot-private-{id(self.private)}-{secrets.token_hex(4)}"
        with _PRIVATE_LOCK:
            _PRIVATE[key] = self.private
        console = rich.get_console()
        quiet, console.quiet = console.quiet, True  # viser prints a URL panel that means nothing
        try:
            self.server = viser.ViserServer(host=key, port=0, verbose=False)
        except BaseException:
            with _PRIVATE_LOCK:
                _PRIVATE.pop(key, None)
            self.private.close()
            raise
        finally:
            console.quiet = quiet
        if not self.private.used:  # fail safe: never a viser on a TCP port
            self.server.stop()
            self.private.close()
            raise RuntimeError("viser did not listen on the private socket (changed viser "
                               "internals?); the 3D view is not started")
        # Sharing would open a public tunnel to the view: never.
        self.server.request_share_url = lambda *a, **k: None  # type: ignore[method-assign]
        self.server.gui.configure_theme(show_share_button=False, show_logo=False,
                                        control_width="small")
        # The panel is docked and minimised: the view is small beside the editor.
        self.server.gui.main_panel.dock_right()
        self.server.gui.main_panel.minimize()
        self.server.scene.set_up_direction("+z")
        self.lock = threading.RLock()
        self.cell: Cell | None = None
        self._cell_key: tuple | None = None
        self.robot = None
        self.joints: np.ndarray | None = None
        self.joints_source = "home"
        self.run_id: str | None = None
        self.listeners: set[asyncio.Queue] = set()
        self.selection: SelectRequest | None = None
        self._gizmo = None
        self._rings = None  # the gizmo's rotation rings (a pose target's)
        self._base: np.ndarray | None = None  # the pose an offset being edited is relative to
        self._links: list[tuple[Any, int, np.ndarray]] = []
        #: The robot's link meshes by visual geometry index (a ghost of the robot is made of them).
        self._link_meshes: list[tuple[int, Any]] = []
        #: The configuration in collision of the last plan failure, drawn as a red ghost.
        self._collision: dict | None = None
        self._mesh_cache: dict[str, Any] = {}
        self._paths = 0
        self._paths_shown = 0
        #: Objects drawn, by root (perceived, attached, placed): how many, and where.
        self._object_counts: dict[str, int] = {}
        self._drawn: dict[str, list[dict]] = {}
        self._attached: list[tuple[int, np.ndarray]] = []
        self._attached_handles: list = []
        self.gizmo_updates = 0
        # Run events are drawn on a worker thread so the app's event loop (which also
        # runs the interpreter and the simulated robot) never waits for the 3D view.
        self._inbox: queue.Queue = queue.Queue()
        self._latest_joints: tuple[str, list] | None = None
        self._worker = threading.Thread(target=self._drain, name="scene3d", daemon=True)
        self._worker.start()

    def connect(self, subprotocols=None, **kwargs):
        """Open a WebSocket to the viser server (for the app's proxy): ``await`` it."""
        from websockets.asyncio.client import unix_connect

        return unix_connect(self.private.path, f"ws://{VISER_HOST}/",
                            additional_headers={SECRET_HEADER: self.private.secret},
                            subprotocols=subprotocols, **kwargs)

    def stop(self) -> None:
        """Stop the worker and the viser server, remove the private socket."""
        self._inbox.put(None)
        self._worker.join(5)
        self.server.stop()
        self.private.close()

    def flush(self, timeout: float = 10.0) -> None:
        """Wait until every event handed to :meth:`on_event` is drawn."""
        done = threading.Event()
        self._inbox.put(done)
        done.wait(timeout)

    def _drain(self) -> None:
        while True:
            item = self._inbox.get()
            if item is None:
                return
            if isinstance(item, threading.Event):
                item.set()
                continue
            if item == "joints":
                latest, self._latest_joints = self._latest_joints, None
                if latest is not None and latest[0] == self.run_id:
                    self.set_joints(latest[1], source="run")
                continue
            try:
                self._draw(*item)
            except Exception:
                log.exception("3D view could not show an event")

    # ------------------------------------------------------------------ cell

    def show_cell(self, name: str) -> None:
        """Show cell ``name`` (no-op when it is already shown and its file is unchanged)."""
        with self.lock:
            try:
                path = resolve_sample(name, "cells", self.workspace)
                key = (name, str(path.resolve()), path.stat().st_mtime_ns)
                if self.cell is not None and key == self._cell_key:
                    return
                cell = load_cell(path)
            except (CellError, OSError) as e:
                log.warning("3D view: %s", e)
                return
            self.server.scene.reset()
            self.cell = cell
            self._cell_key = key
            self._links = []
            self._link_meshes = []
            self._collision = None
            # the reset removed every handle: objects held in an earlier cell are gone too
            self._attached, self._attached_handles = [], []
            self._object_counts, self._drawn, self._paths_shown = {}, {}, 0
            self._gizmo = self._rings = None
            self.selection = None
            sc = self.server.scene
            sc.add_grid("/floor", width=6, height=6, cell_size=0.25, section_size=1.0)
            for ob in cell.obstacles:
                self._add_shape(f"/cell/obstacles/{ob.name}", ob.shape, ob.pose, _rgb(ob.color))
            for b in cell.bins:
                self._add_bin(b)
            for p in cell.pallets:
                T = p.pose.matrix()
                c = T @ np.array([0, 0, -p.height / 2, 1.0])
                sc.add_box(f"/cell/pallets/{p.name}", color=PALLET_COLOUR,
                           dimensions=(p.size[0], p.size[1], p.height),
                           position=tuple(c[:3]), wxyz=p.pose.orientation)
            for cv in cell.conveyors:
                T = cv.pose.matrix()
                c = T @ np.array([0, 0, -0.025, 1.0])
                sc.add_box(f"/cell/conveyors/{cv.name}", color=CONVEYOR_COLOUR,
                           dimensions=(cv.size[0], cv.size[1], 0.05),
                           position=tuple(c[:3]), wxyz=cv.pose.orientation)
            if cell.camera is not None:
                sc.add_frame("/cell/camera", axes_length=0.1, axes_radius=0.005,
                             position=cell.camera.pose.position,
                             wxyz=cell.camera.pose.orientation)
            self._add_robot()
            self._aim_camera(cell)
        self._broadcast(SceneStatusMessage(cell=name, run_id=self.run_id).model_dump())

    def _aim_camera(self, cell: Cell) -> None:
        """Look at the middle of the cell's furniture from the front right, above."""
        centre, span = _extent(cell)
        centre = centre + np.array([0.0, 0.0, 0.2])
        cam = self.server.initial_camera
        cam.look_at = tuple(centre)
        cam.position = tuple(centre + span * np.array([0.9, -1.1, 0.8]))

    def _add_shape(self, name: str, shape, pose: Pose, colour, opacity=None):
        sc = self.server.scene
        kw = dict(position=pose.position, wxyz=pose.orientation)
        if shape.type == "box":
            return sc.add_box(name, color=colour, dimensions=tuple(2 * h for h in shape.half_extents),
                              opacity=opacity, **kw)
        if shape.type == "cylinder":
            return sc.add_cylinder(name, radius=shape.radius, height=shape.length, color=colour,
                                   opacity=opacity, **kw)
        if shape.type == "sphere":
            return sc.add_icosphere(name, radius=shape.radius, color=colour, opacity=opacity, **kw)
        if shape.type == "mesh" and self.cell is not None and self.cell.source:
            p = Path(shape.path)
            p = p if p.is_absolute() else Path(self.cell.source).parent / p
            mesh = self._mesh(str(p))
            if mesh is not None:
                return sc.add_mesh_trimesh(name, mesh, scale=shape.scale, **kw)
        return None

    def _add_bin(self, b) -> None:
        sc = self.server.scene
        T = b.pose.matrix()
        lx, ly, h = b.inner_size
        w = b.wall
        parts = {
            "floor": ((0, 0, -w / 2), (lx + 2 * w, ly + 2 * w, w)),
            "wall_x+": ((lx / 2 + w / 2, 0, h / 2), (w, ly + 2 * w, h)),
            "wall_x-": ((-lx / 2 - w / 2, 0, h / 2), (w, ly + 2 * w, h)),
            "wall_y+": ((0, ly / 2 + w / 2, h / 2), (lx, w, h)),
            "wall_y-": ((0, -ly / 2 - w / 2, h / 2), (lx, w, h)),
        }
        for part, (c, dims) in parts.items():
            pc = T @ np.array([*c, 1.0])
            sc.add_box(f"/cell/bins/{b.name}/{part}", color=BIN_COLOUR, dimensions=dims,
                       position=tuple(pc[:3]), wxyz=b.pose.orientation)

    def _mesh(self, path: str):
        if path not in self._mesh_cache:
            import trimesh

            try:
                m = trimesh.load(path, force="mesh")
                self._mesh_cache[path] = m if isinstance(m, trimesh.Trimesh) else None
            except Exception as e:
                log.warning("3D view: cannot load mesh %s: %s", path, e)
                self._mesh_cache[path] = None
        return self._mesh_cache[path]

    def _add_robot(self) -> None:
        try:
            from planner.robot import load_robot

            self.robot = load_robot(self.cell)
        except Exception as e:
            log.warning("3D view: robot not shown: %s", e)
            self.robot = None
            return
        import trimesh

        vm = self.robot.visual_model
        for i, go in enumerate(vm.geometryObjects):
            mesh = None
            path = getattr(go, "meshPath", "") or ""
            if path and Path(path).exists():
                mesh = self._mesh(path)
                if mesh is not None:
                    mesh = mesh.copy()
                    mesh.apply_scale(np.asarray(go.meshScale, dtype=float))
            if mesh is None:
                try:
                    import coal

                    g = go.geometry
                    if isinstance(g, coal.Box):
                        mesh = trimesh.creation.box(extents=2 * np.asarray(g.halfSide))
                    elif isinstance(g, coal.Cylinder):
                        mesh = trimesh.creation.cylinder(radius=g.radius, height=2 * g.halfLength)
                    elif isinstance(g, coal.Sphere):
                        mesh = trimesh.creation.icosphere(radius=g.radius)
                except Exception:
                    mesh = None
            if mesh is None:
                continue
            h = self.server.scene.add_mesh_trimesh(f"/robot/links/{i}_{go.name}", mesh)
            self._links.append((h, i, None))
            self._link_meshes.append((i, mesh))
        for t, tool in enumerate(self.cell.tools):
            for k, g in enumerate(tool.geometry):
                h = self._add_shape(f"/robot/tool{t}/{k}", g.shape, g.pose, (90, 90, 100))
                if h is not None:
                    self._links.append((h, -1 - t, g.pose.matrix()))
        self.set_joints(self.robot.home, source="home")

    def set_joints(self, q, source: str = "run", remember: bool = True) -> None:
        """Show the robot at joint positions ``q`` (radians).

        ``remember=False`` only shows it (a joint target being edited): "teach" keeps
        answering with the robot's real position.
        """
        with self.lock:
            if self.robot is None:
                return
            q = np.asarray(q, dtype=float)
            if q.shape != (self.robot.dof,):
                return

            if remember:
                self.joints = q
                self.joints_source = source
            link_T = self._link_poses(q)
            T_flange = self.robot.fk_flange(q)
            active = 0
            with self.server.atomic():
                for h, i, T_local in self._links:
                    if i >= 0:
                        T = link_T[i]
                    else:
                        tool = -1 - i
                        h.visible = tool == active
                        T = T_flange @ T_local
                    p = Pose.from_matrix(T)
                    h.position = p.position
                    h.wxyz = p.orientation
                for h, (tool, T_tcp_obj) in zip(self._attached_handles, self._attached,
                                                strict=False):
                    if h is not None:
                        p = Pose.from_matrix(self.robot.fk_tcp(q, tool) @ T_tcp_obj)
                        h.position = p.position
                        h.wxyz = p.orientation

    def _link_poses(self, q: np.ndarray) -> list[np.ndarray]:
        """World pose (4x4) of every visual geometry of the robot at joints ``q``."""
        import pinocchio as pin

        assert self.robot is not None
        model, vm = self.robot.model, self.robot.visual_model
        data = model.createData()
        vdata = pin.GeometryData(vm)
        pin.forwardKinematics(model, data, q)
        pin.updateGeometryPlacements(model, data, vm, vdata)
        Tb = self.robot.T_world_base
        return [Tb @ vdata.oMg[i].homogeneous for i in range(len(vm.geometryObjects))]

    def _show_collision(self, ev: dict) -> None:
        """After a plan failure whose targets were in collision: the robot there as a red
        ghost, the obstacles it hits in red, and a label naming the pair; cleared by the next
        plan found."""
        failure = ev.get("failure") if not ev.get("ok") else None
        coll = failure.get("collision") if isinstance(failure, dict) else None
        with self.lock:
            with contextlib.suppress(Exception):
                self.server.scene.remove_by_name("/collision")  # type: ignore[attr-defined]
            self._collision = None
            if not isinstance(coll, dict) or self.robot is None or self.cell is None:
                return
            q = np.asarray(coll.get("joints") or [], dtype=float)
            if q.shape != (self.robot.dof,):
                return
            sc = self.server.scene
            poses = self._link_poses(q)
            for i, mesh in self._link_meshes:
                p = Pose.from_matrix(poses[i])
                sc.add_mesh_simple(f"/collision/robot/{i}", np.asarray(mesh.vertices),
                                   np.asarray(mesh.faces), color=COLLISION_COLOUR, opacity=0.45,
                                   position=p.position, wxyz=p.orientation, cast_shadow=False)
            pairs = [p for p in coll.get("pairs") or [] if isinstance(p, dict)]
            obstacles = {o.name: o for o in self.cell.obstacles}
            for k, pair in enumerate(pairs):
                o = obstacles.get(str(pair.get("other")))
                if o is not None:
                    self._add_shape(f"/collision/other/{k}_{o.name}", o.shape, o.pose,
                                    COLLISION_COLOUR, opacity=0.55)
            if pairs:
                at = self.robot.fk_tcp(q, 0)[:3, 3] + np.array([0.0, 0.0, 0.08])
                sc.add_label("/collision/label", "; ".join(
                    f"{p.get('body')} hits {p.get('other')}" for p in pairs[:3]),
                    position=tuple(float(x) for x in at))
            self._collision = {"joints": [float(x) for x in q],
                               "pairs": [{"body": str(p.get("body")), "other": str(p.get("other"))}
                                         for p in pairs]}

    # ------------------------------------------------------------------ runs

    def follow_run(self, run_id: str, cell: str) -> None:
        """Show ``cell`` and let the robot follow run ``run_id``'s events."""
        self.show_cell(cell)
        with self.lock:
            self.run_id = run_id
            self._collision = None
            for name in ("/objects", "/paths", "/collision"):
                try:
                    self.server.scene.remove_by_name(name)  # type: ignore[attr-defined]
                except Exception:
                    pass
            self._paths = 0
            self._paths_shown = 0
            self._object_counts, self._drawn = {}, {}
            self._attached, self._attached_handles = [], []
        self._broadcast(SceneStatusMessage(cell=cell, run_id=run_id).model_dump())

    def rest(self, cell: str | None = None, busy=lambda: False,
             objects: list | None = None) -> bool:
        """Show the cell at rest: the robot at home, no objects or tool paths of an earlier run.

        For a new editor session that attaches to no going run (a run's picture is not left
        for the next person to take for the present). ``cell``: show that cell first.
        ``busy()`` tells whether a run goes on it; it is asked with the scene locked, so a
        run that starts meanwhile (and follows the scene) is never cleared. ``objects``: the
        scene's objects as a run starts with them (id, shape, pose), drawn. Returns whether
        the scene was set at rest.
        """
        with self.lock:
            if cell:
                self.show_cell(cell)
            if busy():
                return False
            self.run_id = None
            self._latest_joints = None
            self._collision = None
            for name in ("/objects", "/paths", "/collision"):
                with contextlib.suppress(Exception):
                    self.server.scene.remove_by_name(name)  # type: ignore[attr-defined]
            self._paths = 0
            self._paths_shown = 0
            self._object_counts, self._drawn = {}, {}
            self._attached, self._attached_handles = [], []
            if self.robot is not None:
                self.set_joints(self.robot.home, source="home")
            if objects:
                self._show_objects("/objects/scene", objects, OBJECT_COLOUR)
        self._broadcast(SceneStatusMessage(cell=self.cell.name if self.cell else None,
                                           run_id=None).model_dump())
        return True

    def shown(self) -> dict:
        """What the view shows now: cell, run followed, where the robot's position comes from,
        how many objects and tool paths are drawn, where the placed objects rest."""
        with self.lock:
            return {"cell": self.cell.name if self.cell is not None else None,
                    "run_id": self.run_id, "robot": self.joints_source,
                    "objects": sum(self._object_counts.values()), "paths": self._paths_shown,
                    "objects_by_kind": {k.rsplit("/", 1)[-1]: n
                                        for k, n in sorted(self._object_counts.items()) if n},
                    "placed": list(self._drawn.get("/objects/placed", [])),
                    "collision": self._collision}

    def on_event(self, run_id: str, ev: dict) -> None:
        """Queue one run event for the scene (cheap: called on the app loop for every event)."""
        if run_id != self.run_id:
            return
        t = ev.get("type")
        if t == "robot_progress":
            q = ev.get("positions") or ev.get("joints") or ev.get("q")
            if q:
                # Only the newest robot position matters: coalesce.
                pending = self._latest_joints is not None
                self._latest_joints = (run_id, q)
                if not pending:
                    self._inbox.put("joints")
        elif t in ("variable_changed", "planning_finished"):
            self._inbox.put((run_id, ev))

    def _draw(self, run_id: str, ev: dict) -> None:
        if run_id != self.run_id:
            return
        t = ev.get("type")
        if t == "variable_changed":
            name, value = ev.get("name", ""), ev.get("value")
            if name.endswith("_perception") and isinstance(value, dict):
                self._show_objects("/objects/perceived", value.get("objects", []), OBJECT_COLOUR)
            elif name == "picked_objects" and isinstance(value, list):
                self._show_attached(value)
            elif name == "placed_objects" and isinstance(value, list):
                self._show_objects("/objects/placed", self._at_rest(value), PLACED_COLOUR)
            elif name == "jps" and isinstance(value, list):
                self.set_joints(value, source="run")
        elif t == "planning_finished":
            self._show_paths(ev)
            self._show_collision(ev)

    def _show_attached(self, objects: list) -> None:
        """Objects held by the tool: drawn at TCP × ``T_tcp_obj``, following the robot."""
        with self.lock:
            self._attached = []
            with_pose = []
            for o in objects:
                if not isinstance(o, dict) or "T_tcp_obj" not in o:
                    continue
                T = np.asarray(o["T_tcp_obj"], dtype=float)
                if T.shape != (4, 4):
                    continue
                with_pose.append({**o, "pose": Pose.from_matrix(self._tcp() @ T).model_dump()})
                self._attached.append((int(o.get("tool", 0)), T))
            self._attached_handles = self._show_objects("/objects/attached", with_pose,
                                                        ATTACHED_COLOUR)

    def _at_rest(self, objects: list) -> list:
        """Placed objects where they come to rest: a part let go above a tray falls onto it.

        ``placed_objects`` holds the poses the parts were let go at (where the tool was);
        the simulated world drops a released part onto the surface beneath, and so is it
        drawn — by the world's own rule (:meth:`app.sim.world.World.put`), in order, each
        on the cell and the parts placed before it.
        """
        if self.cell is None:
            return objects
        from app.sim.scene import ObjectType
        from app.sim.world import World

        try:
            world = World(self.cell)
        except Exception as e:  # the view still shows them, where they were let go
            log.warning("3D view: placed objects not settled: %s", e)
            return objects
        out = []
        for o in objects:
            pose = _pose(o.get("pose")) if isinstance(o, dict) else None
            try:
                otype = ObjectType(name=str(o.get("type") or "object"), shape=o.get("shape"))
            except Exception:
                otype = None
            if pose is None or otype is None:
                out.append(o)
                continue
            rest = world.put(otype, pose.matrix())
            out.append({**o, "pose": Pose.from_matrix(rest).model_dump(mode="json")})
        return out

    def _tcp(self, tool: int = 0) -> np.ndarray:
        q = self.joints if self.joints is not None else self.robot.home
        return self.robot.fk_tcp(q, tool)

    def _show_objects(self, root: str, objects: list, colour) -> list:
        with self.lock:
            try:
                self.server.scene.remove_by_name(root)  # type: ignore[attr-defined]
            except Exception:
                pass
            from planner.cell import BoxShape, CylinderShape

            handles = []
            drawn: list[tuple[dict, Pose]] = []
            for k, o in enumerate(objects):
                if not isinstance(o, dict):
                    continue
                pose = _pose(o.get("pose") or o.get("world_pose"))
                shape = o.get("shape") or {}
                if pose is None:
                    continue
                try:
                    s = (CylinderShape.model_validate(shape) if shape.get("type") == "cylinder"
                         else BoxShape.model_validate(shape))
                except Exception:
                    dims = o.get("dimensions") or [0.05, 0.05, 0.05]
                    s = BoxShape(half_extents=tuple(float(d) / 2 for d in dims[:3]))
                handles.append(self._add_shape(f"{root}/{k}_{o.get('id', k)}", s, pose, colour))
                drawn.append((o, pose))
            self._object_counts[root] = sum(h is not None for h in handles)
            self._drawn[root] = [{"id": str(o.get("id", k)), "position": list(p.position)}
                                 for k, (o, p) in enumerate(drawn)]
        return handles

    def _show_paths(self, ev: dict) -> None:
        """Draw the TCP path of every trajectory found in a planning result."""
        if self.robot is None:
            return
        trajs = []

        def walk(x):
            if isinstance(x, dict):
                if "points" in x and "joint_names" in x:
                    trajs.append(x)
                    return
                for v in x.values():
                    walk(v)
            elif isinstance(x, list):
                for v in x:
                    walk(v)

        walk(ev)
        with self.lock:
            if trajs:  # show the tool paths of the newest plan only
                try:
                    self.server.scene.remove_by_name("/paths")  # type: ignore[attr-defined]
                except Exception:
                    pass
                self._paths_shown = 0
            for tr in trajs:
                pts = []
                for p in tr.get("points", [])[:: max(1, len(tr["points"]) // 60)]:
                    q = p.get("positions")
                    if q is not None and len(q) == self.robot.dof:
                        pts.append(self.robot.fk_tcp(q, 0)[:3, 3])
                if len(pts) >= 2:
                    self._paths += 1
                    self._paths_shown += 1
                    self.server.scene.add_spline_catmull_rom(
                        f"/paths/{self._paths}", np.array(pts), color=PATH_COLOUR,
                        thickness=0.004)

    # ------------------------------------------------------------------ gizmo

    def gizmo_scale(self) -> float:
        """Length of the gizmo's arrows for the shown cell: :data:`GIZMO_SCALE` per metre of
        the cell's extent (:func:`_extent`), at least :data:`GIZMO_SCALE`."""
        return GIZMO_SCALE * (_extent(self.cell)[1] if self.cell is not None else 1.0)

    def select(self, sel: SelectRequest, base: np.ndarray | None = None) -> dict:
        """Put the gizmo on the selected node's pose parameter (or remove it).

        ``base``: for an offset (``sel.relative``), the TCP pose (4x4, world) it is relative
        to; the gizmo is drawn where the offset leads from there.
        """
        self.show_cell(sel.cell)
        with self.lock:
            for g in (self._gizmo, self._rings):
                if g is not None:
                    g.remove()
            self._gizmo = self._rings = None
            self._base = base if sel.relative is not None else None
            self.selection = sel if sel.node else None
            if not sel.node or sel.kind == "none":
                return {"gizmo": False}
            try:
                self.server.scene.remove_by_name("/gizmo_frame")  # type: ignore[attr-defined]
            except Exception:
                pass
            pose = None
            frame = WORLD_FRAME
            if sel.kind == "pose" and sel.relative is not None:
                off = _pose(sel.value) if sel.value is not None else Pose()
                if base is None or off is None:
                    return {"gizmo": False}
                from app.teach import moved

                pose = Pose.from_matrix(moved(base, off.matrix(), sel.relative.frame))
            elif sel.kind == "pose":
                framed = _framed(sel.value)
                T_frame = self._frame(framed.frame) if framed is not None else None
                if framed is not None and T_frame is None:
                    return {"gizmo": False, "error": f"no frame {framed.frame!r} in cell "
                            f"{sel.cell!r}"}
                if framed is not None:
                    frame = framed.frame
                    pose = framed.in_world(T_frame)
            elif sel.kind == "joints" and self.robot is not None and isinstance(sel.value, list) \
                    and len(sel.value) == self.robot.dof:
                pose = Pose.from_matrix(self.robot.fk_tcp(sel.value, 0))
            if pose is None:
                return {"gizmo": False}
            if frame != WORLD_FRAME:
                # the frame the pose is given in, so the numbers in the form can be read
                fp = Pose.from_matrix(self._frame(frame))
                self.server.scene.add_frame("/gizmo_frame", axes_length=0.12, axes_radius=0.004,
                                            position=fp.position, wxyz=fp.orientation)
            scale = self.gizmo_scale()
            # Arrows to move; rings to turn, on a gizmo of their own that is larger, so the
            # rings lie outside the arrows. Each follows the other.
            g = self.server.scene.add_transform_controls(
                "/gizmo", scale=scale, line_width=4.0, position=pose.position,
                wxyz=pose.orientation, disable_sliders=True, disable_rotations=True,
                depth_test=False)
            rings = None
            if sel.kind in ("pose", "joints"):
                rings = self.server.scene.add_transform_controls(
                    "/gizmo_rings", scale=RINGS_SCALE * scale, line_width=3.0,
                    position=pose.position, wxyz=pose.orientation, disable_axes=True,
                    disable_sliders=True, depth_test=False, opacity=0.8)
            self._gizmo, self._rings = g, rings

            @g.on_update
            def _(_event) -> None:
                if rings is not None:
                    rings.position = g.position
                self._gizmo_moved(tuple(g.position), tuple(g.wxyz))

            if rings is not None:
                @rings.on_update
                def _(_event) -> None:
                    g.wxyz = rings.wxyz
                    self._gizmo_moved(tuple(rings.position), tuple(rings.wxyz))

        return {"gizmo": True, "pose": pose.model_dump(mode="json"), "frame": frame,
                "scale": scale, "relative": sel.relative is not None,
                "variable": sel.variable}

    def _frame(self, name: str) -> np.ndarray | None:
        """World pose (4x4) of the shown cell's frame ``name``, or None when it has none."""
        frames = self.cell.frames() if self.cell is not None else {WORLD_FRAME: Pose()}
        f = frames.get(name)
        return f.matrix() if f is not None else None

    def views(self) -> list[dict]:
        """The camera of every browser showing the 3D view (as each reported it last)."""
        out = []
        for cid, client in sorted(self.server.get_clients().items()):
            cam = client.camera
            out.append({"client": int(cid),
                        "position": [float(v) for v in cam.position],
                        "look_at": [float(v) for v in cam.look_at],
                        "up": [float(v) for v in cam.up_direction],
                        "fov": float(cam.fov), "aspect": float(cam.aspect)})
        return out

    def move_gizmo(self, pose: Pose) -> dict:
        """Move the gizmo as a drag would (for tests and scripted tuning)."""
        with self.lock:
            if self._gizmo is None or self.selection is None:
                raise LookupError("no node is selected in the 3D view")
            self._gizmo.position = pose.position
            self._gizmo.wxyz = pose.orientation
            if self._rings is not None:
                self._rings.position = pose.position
                self._rings.wxyz = pose.orientation
        return self._gizmo_moved(pose.position, pose.orientation)

    def _gizmo_moved(self, position, wxyz) -> dict:
        """The gizmo moved: the new pose (or, for a joint target, the IK solution nearest
        the old joints, and the robot is shown there) goes to the editor."""
        sel = self.selection
        if sel is None or sel.kind not in ("pose", "joints"):
            return {}
        p = Pose(position=tuple(float(v) for v in position),
                 orientation=tuple(float(v) for v in wxyz))
        if sel.kind == "pose" and sel.relative is not None:
            if self._base is None:
                return {}
            from app.teach import offset_of

            off = Pose.from_matrix(offset_of(self._base, p.matrix(), sel.relative.frame))
            value = {"position": [round(v, 5) for v in off.position],
                     "orientation": list(off.orientation)}
        elif sel.kind == "pose":
            # written back in the frame the pose is given in (the world unless it names one)
            framed = _framed(sel.value)
            frame = framed.frame if framed is not None else WORLD_FRAME
            T_frame = self._frame(frame)
            if T_frame is None:
                return {}
            rel = FramedPose.from_world(p, frame, T_frame)
            value = {"position": [round(v, 5) for v in rel.position],
                     "orientation": list(rel.orientation)}
            if (isinstance(sel.value, dict) and "frame" in sel.value) or frame != WORLD_FRAME:
                value["frame"] = frame
        else:
            if self.robot is None:
                return {}
            from planner.ik import ik

            seed = np.asarray(sel.value, dtype=float)
            sols = ik(self.robot, p.matrix(), 0, seed=seed)
            if not sols:
                return {"unreachable": True}
            value = [round(float(v), 6) for v in sols[0]]
            self.set_joints(value, source=self.joints_source, remember=False)
        self.gizmo_updates += 1
        msg = ParamEditedMessage(routine=sel.routine, node=sel.node or "", param=sel.param or "",
                                 value=value, variable=sel.variable).model_dump(
            mode="json", exclude={"variable"} if sel.variable is None else None)
        sel.value = value
        self._broadcast(msg)
        return msg

    # ------------------------------------------------------------------ listeners

    def _broadcast(self, msg: dict) -> None:
        def put():
            for q in list(self.listeners):
                q.put_nowait(msg)

        if self.loop is None:
            return
        try:
            running = asyncio.get_running_loop()
        except RuntimeError:
            running = None
        if running is self.loop:
            put()
        else:
            self.loop.call_soon_threadsafe(put)

    def current_joints(self, frame: str = WORLD_FRAME) -> dict:
        """Joints the robot is shown at, with the TCP pose (for "teach").

        The TCP pose is in ``frame`` (a frame of the shown cell; it then names it).
        """
        with self.lock:
            if self.robot is None:
                raise LookupError("no robot is shown (no cell loaded)")
            T_frame = self._frame(frame)
            if T_frame is None:
                raise KeyError(f"no frame {frame!r} in cell {self.cell.name!r} (frames: "
                               f"{', '.join(self.cell.frames())})")
            q = self.joints if self.joints is not None else self.robot.home
            tcp = FramedPose.from_world(Pose.from_matrix(self.robot.fk_tcp(q, 0)), frame,
                                        T_frame)
            return {"joint_names": list(self.robot.joint_names),
                    "positions": [float(v) for v in q],
                    "tcp_pose": tcp.model_dump(mode="json",
                                               exclude={"frame"} if frame == WORLD_FRAME else None),
                    "source": self.joints_source}
