"""``kilobot sim``: serve the simulated services of a cell (camera, robot, devices)."""

from __future__ import annotations

import asyncio
import contextlib
import signal
import sys

from planner.cell import CellError, list_cells, load_cell


def register(sub) -> None:
    p = sub.add_parser(
        "sim", help="serve the simulated camera, robot and devices of a cell over WebSocket",
        description="Serve the simulated services of a cell as their own process, on one "
        "WebSocket endpoint (protocol: docs/services.md). Runs until Ctrl-C.",
    )
    p.add_argument("--cell", default="ur5_bin", help="cell name or file (default: ur5_bin)")
    p.add_argument("--scene", default=None,
                   help="scene name or file (default: the first scene that serves the cell; "
                   "`none` for an empty world)")
    p.add_argument("--host", default="127.0.0.1", help="address to bind (default: 127.0.0.1)")
    p.add_argument("--port", type=int, default=8765, help="TCP port, 0 for any free one (default: 8765)")
    p.add_argument("--seed", type=int, default=None, help="random seed (default: the scene's)")
    p.add_argument("--time-scale", type=float, default=1.0,
                   help="wall seconds per simulated second; 0 = instantaneous (default: 1)")
    p.add_argument("--list", action="store_true", help="list the scenes (shipped, workspace, KILOBOT_SAMPLES) and exit")
    p.set_defaults(func=run)


def _list() -> int:
    from app.sim import list_scenes, load_scene

    status = 0
    cells = []
    for path in list_cells():
        try:
            cells.append(load_cell(path))
        except CellError:
            continue  # `kilobot cells` reports it
    for path in list_scenes():
        try:
            s = load_scene(path)
        except CellError as e:
            print(e, file=sys.stderr)
            status = 1
            continue
        serves = ", ".join(c.name for c in cells if not s.check_cell(c)) or "(no cell)"
        print(f"{path.stem:<16} {serves:<28} {s.description}")
    return status


def run(args) -> int:
    from app.sim import SpawnError, default_scene, load_scene, start_sim

    if args.list:
        return _list()
    try:
        cell = load_cell(args.cell)
        if args.scene is None:
            scene = default_scene(cell)
        elif args.scene.lower() == "none":
            scene = None
        else:
            scene = load_scene(args.scene)
    except CellError as e:
        print(e, file=sys.stderr)
        return 1
    if args.time_scale < 0:
        print("--time-scale must be >= 0", file=sys.stderr)
        return 2

    async def serve() -> None:
        try:
            handle = await start_sim(cell, scene, seed=args.seed, time_scale=args.time_scale,
                                     host=args.host, port=args.port)
        except OSError as e:
            raise SystemExit(f"cannot listen on {args.host}:{args.port}: {e.strerror or e}") from None
        w = handle.world
        print(f"kilobot sim: cell {cell.name}, scene {scene.name if scene else '(none)'}, "
              f"seed {w.seed}, time scale {args.time_scale:g}, {len(w.objects)} objects")
        print(f"services: {', '.join(handle.service_ids())}")
        print(handle.url, flush=True)
        if args.host not in ("127.0.0.1", "localhost", "::1"):
            print(f"warning: listening on {args.host} without authentication", file=sys.stderr)
        stop = asyncio.Event()
        loop = asyncio.get_running_loop()
        for sig in (signal.SIGINT, signal.SIGTERM):
            with contextlib.suppress(NotImplementedError, RuntimeError):
                loop.add_signal_handler(sig, stop.set)
        try:
            await stop.wait()
        finally:
            await handle.stop()
            print("kilobot sim: stopped", flush=True)

    try:
        asyncio.run(serve())
    except SpawnError as e:
        print(f"scene {scene.name if scene else ''}: {e}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        pass
    return 0
