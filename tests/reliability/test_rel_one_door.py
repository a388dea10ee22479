"""One door: the 3D view is reachable only through the app's checked ``/viser`` proxy.

A real ``kilobot serve`` (3D view on) is started; every socket that process
(and its children) listens on — TCP and Unix, found in ``/proc`` — is tried by
an attacker: a WebSocket handshake and a page request from a foreign origin
(``evil.example``, a ``file://`` page's ``null``, another loopback site), with
``Host: evil.example``, and without the token. Each must be refused (connection
refused, an HTTP error status, or a refused handshake), while the proper path —
the app's ``/viser`` with the token, from the app's own origin — still reaches
the 3D view.
"""

from __future__ import annotations

import contextlib
import os
import re
import socket
import stat
import tempfile
from dataclasses import dataclass
from pathlib import Path

import httpx
import pytest
import viser
from rel_helpers import served
from websockets.exceptions import InvalidHandshake, InvalidStatus
from websockets.sync.client import connect, unix_connect

pytestmark = pytest.mark.timeout(240)

TOKEN = "one-door-token-for-tests"
PROTO = f"viser-v{viser.__version__}"
ROOT = Path(__file__).resolve().parents[2]
FOREIGN_ORIGINS = ["http://evil.example", "null", "http://localhost:1"]
"""Another site, a ``file://`` page (browsers send ``null``), another loopback site."""
REFUSED = {400, 401, 403, 404, 421}


# --------------------------------------------------------------------------- the server


# --------------------------------------------------------------------------- /proc


def _tree(pid: int) -> list[int]:
    """``pid`` and its live descendants."""
    parent = {}
    for d in os.listdir("/proc"):
        if d.isdigit():
            try:
                fields = Path(f"/proc/{d}/stat").read_text().rsplit(")", 1)[1].split()
            except OSError:
                continue
            parent[int(d)] = int(fields[1])
    out, todo = [], [pid]
    while todo:
        p = todo.pop()
        out.append(p)
        todo += [c for c, pp in parent.items() if pp == p]
    return out


def _socket_inodes(pid: int) -> set[int]:
    out = set()
    for fd in os.listdir(f"/proc/{pid}/fd"):
        with contextlib.suppress(OSError):
            m = re.fullmatch(r"socket:\[(\d+)\]", os.readlink(f"/proc/{pid}/fd/{fd}"))
            if m:
                out.add(int(m.group(1)))
    return out


def _ipv4(h: str) -> str:
    return socket.inet_ntop(socket.AF_INET, bytes.fromhex(h)[::-1])


def _ipv6(h: str) -> str:
    raw = bytes.fromhex(h)
    return socket.inet_ntop(socket.AF_INET6, b"".join(raw[i:i + 4][::-1] for i in range(0, 16, 4)))


@dataclass(frozen=True)
class Endpoint:
    kind: str  # "tcp" | "unix"
    address: object  # (host, port) to connect to, or a Unix path
    pid: int

    def open(self) -> socket.socket:
        if self.kind == "unix":
            s = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
        else:
            s = socket.socket(socket.AF_INET6 if ":" in self.address[0] else socket.AF_INET)
        s.settimeout(60)
        try:
            s.connect(self.address)
        except OSError:
            s.close()
            raise
        return s


def listening_endpoints(pid: int) -> list[Endpoint]:
    """Every socket ``pid`` and its children listen on (TCP, TCP6 and Unix)."""
    out = []
    for p in _tree(pid):
        try:
            inodes = _socket_inodes(p)
        except OSError:
            continue
        for table, decode, wildcard, loop in (("tcp", _ipv4, "0.0.0.0", "127.0.0.1"),
                                              ("tcp6", _ipv6, "::", "::1")):
            with contextlib.suppress(OSError):
                for line in Path(f"/proc/{p}/net/{table}").read_text().splitlines()[1:]:
                    f = line.split()
                    if f[3] != "0A" or int(f[9]) not in inodes:  # 0A: LISTEN
                        continue
                    addr, port = f[1].split(":")
                    host = decode(addr)
                    host = loop if host == wildcard else host
                    out.append(Endpoint("tcp", (host, int(port, 16)), p))
        for line in Path(f"/proc/{p}/net/unix").read_text().splitlines()[1:]:
            f = line.split()
            if int(f[3], 16) & 0x10000 and int(f[6]) in inodes:  # __SO_ACCEPTCON: listening
                path = f[7] if len(f) > 7 else None
                if path is None:
                    continue  # unnamed: nobody can connect to it
                out.append(Endpoint("unix", "\0" + path[1:] if path.startswith("@") else path,
                                    p))
    return out


# --------------------------------------------------------------------------- probes


def attacks(token: str | None, loopback: bool) -> list[tuple[str, str, str | None, str | None]]:
    """(name, Host, Origin, token) of each attacker's handshake."""
    out = [(f"origin {o}", "{host}", o, token) for o in FOREIGN_ORIGINS]
    out.append(("no token", "{host}", None, None))
    out.append(("no token, own origin", "{host}", "http://{host}", None))
    out.append(("host evil.example, no token", "evil.example", None, None))
    out.append(("DNS rebinding: host and origin evil.example, no token", "evil.example",
                "http://evil.example", None))
    if loopback:  # on another bind the token alone guards the Host (documented)
        out.append(("host evil.example, with token", "evil.example", None, token))
    return out


def ws_handshake(ep: Endpoint, host: str, path: str, origin: str | None,
                 token: str | None) -> str:
    """'refused: …' or 'OPEN' (a 3D view message arrived)."""
    try:
        s = ep.open()
    except OSError as e:
        return f"refused: connect {e.__class__.__name__}"
    query = f"?token={token}" if token else ""
    opts = {"origin": origin, "subprotocols": [PROTO], "open_timeout": 60, "max_size": None,
            "compression": None}
    try:
        if ep.kind == "unix":  # (a Unix socket has no TCP_NODELAY for `connect(sock=…)`)
            s.close()
            opened = unix_connect(ep.address, f"ws://{host}{path}{query}", **opts)
        else:
            opened = connect(f"ws://{host}{path}{query}", sock=s, **opts)
        with opened as ws:
            try:
                ws.recv(timeout=60)
            except Exception as e:  # closed right after the handshake
                return f"refused: closed after handshake ({e.__class__.__name__})"
            return "OPEN"
    except InvalidStatus as e:
        code = e.response.status_code
        return f"refused: {code}" if code in REFUSED else f"UNEXPECTED STATUS {code}"
    except (InvalidHandshake, OSError, EOFError) as e:
        return f"refused: {e.__class__.__name__}"
    finally:
        s.close()


def page_request(ep: Endpoint, host: str, path: str, origin: str | None,
                 token: str | None) -> int | str:
    """Status of a plain GET of ``path`` (the viser page used to answer 200 to anyone)."""
    try:
        s = ep.open()
    except OSError as e:
        return f"refused: {e.__class__.__name__}"
    with s:
        head = f"GET {path}{'?token=' + token if token else ''} HTTP/1.1\r\nHost: {host}\r\n"
        if origin:
            head += f"Origin: {origin}\r\n"
        s.sendall((head + "Connection: close\r\n\r\n").encode())
        data = b""
        with contextlib.suppress(OSError):
            while b"\r\n" not in data:
                chunk = s.recv(4096)
                if not chunk:
                    break
                data += chunk
    m = re.match(rb"HTTP/1\.[01] (\d{3})", data)
    return int(m.group(1)) if m else f"refused: no answer {data[:40]!r}"


def own_host(ep: Endpoint) -> str:
    if ep.kind == "unix":
        return "localhost"
    h, port = ep.address
    return f"[{h}]:{port}" if ":" in h else f"{h}:{port}"


# --------------------------------------------------------------------------- the test


@pytest.mark.parametrize("host, token", [("127.0.0.1", TOKEN), ("0.0.0.0", TOKEN),
                                         ("127.0.0.1", None)],
                         ids=["loopback+token", "all-interfaces+token", "loopback-no-token"])
def test_no_port_of_the_process_lets_a_foreign_or_tokenless_client_reach_the_3d_view(
        tmp_path, host, token):
    with served(tmp_path / "ws", host=host, token=token) as (proc, url):
        assert httpx.get(f"{url}/api/health", headers={"x-kilobot-token": token or ""},
                         timeout=60).json()["scene3d"]
        port = int(url.rsplit(":", 1)[1])
        # The proper path: the app's /viser, the app's origin, the token. It stays open
        # while the attacks run (the proxy's own connection to viser is then live too).
        own = f"127.0.0.1:{port}"
        with connect(f"ws://{own}/viser" + (f"?token={token}" if token else ""),
                     origin=f"http://{own}", subprotocols=[PROTO], open_timeout=120,
                     max_size=None, compression=None) as good:
            assert isinstance(good.recv(timeout=120), bytes)  # viser's scene messages

            endpoints = listening_endpoints(proc.pid)
            tcp = [e for e in endpoints if e.kind == "tcp"]
            unix = [e for e in endpoints if e.kind == "unix"]
            # The app's port is the only TCP port; the 3D view has its private Unix socket.
            assert [e.address[1] for e in tcp] == [port], endpoints
            viser_socks = [e for e in unix if "kilobot-3d-" in str(e.address)]
            assert len(viser_socks) == 1, endpoints
            folder = Path(viser_socks[0].address).parent
            assert stat.S_IMODE(folder.stat().st_mode) == 0o700

            results = {}
            for ep in endpoints:
                for name, h, origin, tok in attacks(token, host == "127.0.0.1"):
                    hh = h.replace("{host}", own_host(ep))
                    oo = origin.replace("{host}", own_host(ep)) if origin else None
                    if ep.kind == "tcp" and not token and tok is None and (
                            oo is None or oo == f"http://{hh}") and hh == own_host(ep):
                        continue  # a loopback server without a token is open to the machine
                    for path in ("/", "/viser", "/viser/"):
                        results[(str(ep.address), name, "ws", path)] = ws_handshake(
                            ep, hh, path, oo, tok)
                    if ep.kind == "unix" or hh == "evil.example":
                        for path in ("/", "/index.html", "/viser/"):
                            st = page_request(ep, hh, path, oo, tok)
                            results[(str(ep.address), name, "GET", path)] = (
                                f"refused: {st}" if st in REFUSED else st)
                    # The Unix socket also refuses whoever mimics the proxy without the secret.
                if ep.kind == "unix":
                    results[(str(ep.address), "proxy's host, no secret", "ws", "/")] = (
                        ws_handshake(ep, "kilobot-viser", "/", None, None))
            let_in = {k: v for k, v in results.items() if not str(v).startswith("refused")}
            assert not let_in, let_in
            assert any(k[0] == str(viser_socks[0].address) for k in results)

            # The proper client was not disturbed by all that.
            good.ping().wait(60)


def test_the_viser_handshake_wants_the_secret_its_own_host_and_no_origin():
    """Second line, in the viser server itself: even with the secret, a foreign Host or any
    Origin is refused, and no page is served; only the proxy's exact handshake opens."""
    from app.scene3d import SECRET_HEADER, VISER_HOST, Scene3D

    def tcp_ports():
        return {e.address for e in listening_endpoints(os.getpid()) if e.kind == "tcp"}

    # a folder left by a killed server (its socket bound, nobody listening), and a live one
    stale = Path(tempfile.mkdtemp(prefix="kilobot-3d-"))
    with socket.socket(socket.AF_UNIX) as dead:
        dead.bind(str(stale / "viser.sock"))
    os.utime(stale, (0, 0))
    live = Scene3D(None)
    os.utime(live.private.folder, (0, 0))

    before = tcp_ports()
    try:
        view = Scene3D(None)
        assert Path(live.private.path).exists()  # a live server's socket is kept
    finally:
        live.stop()
    assert not stale.exists()  # the stale folder is swept
    assert Path(view.private.path).exists()
    try:
        path, secret = view.private.path, view.private.secret
        assert tcp_ports() == before  # the 3D view opened no TCP port

        def handshake(host, origin=None, secret=secret):
            headers = {SECRET_HEADER: secret} if secret is not None else {}
            try:
                with unix_connect(path, f"ws://{host}/", origin=origin, subprotocols=[PROTO],
                                  additional_headers=headers, open_timeout=60) as ws:
                    return "OPEN" if isinstance(ws.recv(timeout=60), bytes) else "?"
            except InvalidStatus as e:
                return e.response.status_code

        assert handshake(VISER_HOST, secret="wrong") == 403
        assert handshake(VISER_HOST, secret=None) == 403
        assert handshake("evil.example") == 421
        assert handshake("localhost") == 421
        for origin in FOREIGN_ORIGINS + ["http://kilobot-viser"]:
            assert handshake(VISER_HOST, origin=origin) == 403, origin
        ep = Endpoint("unix", path, os.getpid())
        assert page_request(ep, VISER_HOST, "/", None, None) == 403  # no secret
        with ep.open() as s:  # the secret, but a page request: the IDE serves the page
            s.sendall(f"GET /index.html HTTP/1.1\r\nHost: {VISER_HOST}\r\n{SECRET_HEADER}: "
                      f"{secret}\r\nConnection: close\r\n\r\n".encode())
            assert s.recv(64).startswith(b"HTTP/1.1 404")
        assert view.private.refused == 10
        assert handshake(VISER_HOST) == "OPEN"  # the proxy's handshake
        assert stat.S_IMODE(Path(path).stat().st_mode) == 0o600
    finally:
        view.stop()
    assert not Path(path).parent.exists()  # the private folder is removed at stop
