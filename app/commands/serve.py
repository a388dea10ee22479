"""``kilobot serve``: the browser IDE and the HTTP API."""

from __future__ import annotations

import os
import secrets
import sys
import threading
import webbrowser
from pathlib import Path


def register(sub) -> None:
    p = sub.add_parser("serve", help="start the browser IDE and the HTTP API")
    p.add_argument("--host", default="127.0.0.1",
                   help="address to listen on (default 127.0.0.1; anything else needs --token)")
    p.add_argument("--port", type=int, default=8000, help="port (default 8000; 0 picks a free one)")
    p.add_argument("--workspace", default=None,
                   help="folder of the programs, and of your own cells/ and scenes/ "
                        "(default: $KILOBOT_WORKSPACE or the user's data folder)")
    p.add_argument("--token", default=None,
                   help="shared secret required from every client; `--token auto` generates "
                        "one. Any other value is visible to every user of the machine in the "
                        "process list: prefer --token-file or $KILOBOT_TOKEN")
    p.add_argument("--token-file", default=None, metavar="FILE",
                   help="read the shared secret from the first line of FILE")
    p.add_argument("--max-runs", type=int, default=None, metavar="N",
                   help="most runs going at once; more are refused with 429 (default 8)")
    p.add_argument("--max-runs-per-cell", type=int, default=None, metavar="N",
                   help="most runs of one cell going at once (default 4)")
    p.add_argument("--no-3d", action="store_true", help="do not start the 3D view")
    p.add_argument("--open", action="store_true", help="open the IDE in the web browser")
    p.set_defaults(func=run)


def _token(args) -> str | None:
    """The token: ``--token`` (warned about unless ``auto``), ``--token-file``, or
    ``$KILOBOT_TOKEN``."""
    if args.token is not None:
        if args.token != "auto":
            print("kilobot serve: warning: a token given with --token can be read by every "
                  "user of this machine in the process list; use --token-file FILE or "
                  "KILOBOT_TOKEN instead", file=sys.stderr)
        return args.token
    if getattr(args, "token_file", None):
        path = Path(args.token_file).expanduser()
        try:
            lines = path.read_text(encoding="utf-8").splitlines()
        except OSError as e:
            raise OSError(f"cannot read --token-file {path}: {e.strerror}") from None
        token = lines[0].strip() if lines else ""
        if not token:
            raise ValueError(f"--token-file {path} is empty")
        return token
    return os.environ.get("KILOBOT_TOKEN") or None


def run(args) -> int:
    import socket

    import uvicorn

    from app.main import AppConfig, create_app
    from app.security import SecurityConfig, is_loopback
    from planner.cell import default_workspace

    try:
        token = _token(args)
    except (OSError, ValueError) as e:
        print(f"kilobot serve: {e}", file=sys.stderr)
        return 2
    if token == "auto":
        token = secrets.token_urlsafe(18)
    sec = SecurityConfig(host=args.host, token=token or None)
    try:
        sec.check()
    except ValueError as e:
        print(f"kilobot serve: {e}", file=sys.stderr)
        return 2
    limits = {k: v for k, v in (("max_runs", args.max_runs),
                                ("max_runs_per_cell", args.max_runs_per_cell)) if v is not None}
    if any(v < 1 for v in limits.values()):
        print("kilobot serve: --max-runs and --max-runs-per-cell must be at least 1",
              file=sys.stderr)
        return 2
    ws = Path(args.workspace).expanduser() if args.workspace else default_workspace()
    # Build the planner of the first program's cell while the page loads.
    app = create_app(AppConfig(workspace=ws, security=sec, scene3d=not args.no_3d,
                               warm_default=True, **limits))

    sock = socket.socket(socket.AF_INET6 if ":" in args.host else socket.AF_INET)
    sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
    try:
        sock.bind((args.host, args.port))
    except OSError as e:
        print(f"kilobot serve: cannot listen on {args.host}:{args.port}: {e.strerror}",
              file=sys.stderr)
        return 2
    port = sock.getsockname()[1]
    shown = "127.0.0.1" if args.host in ("0.0.0.0", "::") or is_loopback(args.host) else args.host
    host_part = f"[{shown}]" if ":" in shown else shown
    url = f"http://{host_part}:{port}/" + (f"?token={token}" if token else "")
    print(f"KiloBot IDE: {url}  (workspace {ws})", flush=True)
    if args.open:
        threading.Timer(1.0, webbrowser.open, args=(url,)).start()
    config = uvicorn.Config(app, log_level="warning", ws_max_size=sec.max_body,
                            timeout_graceful_shutdown=5)
    server = _server_class()(config)
    server.run(sockets=[sock])
    return 0


def _server_class():
    import uvicorn

    class Server(uvicorn.Server):
        """uvicorn's server, printing ``KiloBot IDE: ready`` once it accepts connections."""

        async def startup(self, sockets=None) -> None:
            await super().startup(sockets=sockets)
            if self.started:  # the app (3D view included) is up and the port listens
                print("KiloBot IDE: ready", flush=True)

    return Server
