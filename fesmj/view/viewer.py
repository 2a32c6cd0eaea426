"""Where a Rerun recording goes: a native viewer (needs a usable display), a file, or the web
viewer.

* :func:`display_problem` says why no native viewer can open (no ``DISPLAY``, or one nobody
  listens on, e.g. ``DISPLAY=:55``): then a run saves its recording instead, and says why, rather
  than spawning a viewer that dies and leaves the recording stream waiting for it for ever.
* :func:`rerun_executable` finds the ``rerun`` viewer that came with the install (the venv's
  ``bin`` folder need not be on ``PATH``).
* :func:`native_viewer`: the native viewer, started by fesmj itself (``rerun --port PORT --bind
  127.0.0.1``) so that a viewer that cannot start is seen within seconds (it exits, and its last
  words are reported) and one that dies later is seen when the recording closes. It takes a free
  port of its own: a listener that was already there (another user's process on a shared machine)
  never receives the recording, unless the user names its port (``--bind 127.0.0.1:9876``). It is
  the one child that outlives the run, on purpose: a window for the user to explore and close.
* :class:`WebViewer`: one ``rerun --serve-web`` process per process, bound to the loopback
  address unless asked otherwise (``fesmj run --rerun web --bind ADDR[:PORT]``), on free ports of
  its own; recordings connect to it. It ends with the run, however the run ends: its own process
  group killed at exit (a signal, a crash) and, should fesmj be killed outright, a parent-death
  signal (:func:`fesmj.interrupts.die_with_parent`).
* :func:`parse_bind` checks a ``--bind`` address up front.
"""

from __future__ import annotations

import atexit
import contextlib
import functools
import ipaddress
import os
import shutil
import signal
import socket
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from urllib.parse import quote

from fesmj.errors import ParameterError
from fesmj.interrupts import Interrupted, parent_death_signal

START_TIMEOUT = 15.0  #: s to wait for a viewer or server process to listen
VIEWER_GRACE = 1.5  #: s a freshly started native viewer must survive after it listens (it opens its
#: window then: a viewer without a usable GPU exits within ~0.1 s here)
FLUSH_TIMEOUT = 10.0  #: s a recording may take to flush to a viewer before the viewer is dropped
WEB_PAGE_PORT = 9090  #: the web page's port when the user names the recordings' port in --bind
BIND_HELP = (
    "an IP address of this machine to listen on, optionally with :PORT: 127.0.0.1 (this machine "
    "only, the default), 0.0.0.0 or :: (every interface), [::1]:9876"
)


def parse_bind(text: str, name: str = "--bind") -> tuple[str, int | None]:
    """``(host, port or None)`` of a ``--bind`` value ``HOST``, ``HOST:PORT`` or ``[V6]:PORT``:
    ``HOST`` an IP address (or ``localhost``) this machine can listen on, ``PORT`` in 1-65535;
    else a :class:`~fesmj.errors.ParameterError` naming it (``name``), before any server starts."""
    if not isinstance(text, str) or not text.strip():
        raise ParameterError(name, text, BIND_HELP)
    host, port_text = text.strip(), ""
    if host.startswith("["):
        host, _, rest = host[1:].partition("]")
        if rest and not rest.startswith(":"):
            raise ParameterError(name, text, BIND_HELP)
        port_text = rest[1:]
    elif host.count(":") == 1:
        host, port_text = host.split(":")
    port = None
    if port_text or text.strip().endswith(":"):
        if not port_text.isdigit() or not 1 <= int(port_text) <= 65535:
            raise ParameterError(name, text, BIND_HELP)
        port = int(port_text)
    if host != "localhost":
        try:
            ipaddress.ip_address(host)
        except ValueError:
            raise ParameterError(name, text, BIND_HELP) from None
    try:
        free_port(host)
    except OSError as exc:
        raise ParameterError(name, text, f"{BIND_HELP} (this one: {exc.strerror})") from None
    return host, port


def free_port(host: str) -> int:
    """A TCP port free on ``host`` now (the kernel's choice for port 0)."""
    family, kind, proto, _, address = socket.getaddrinfo(
        host, 0, type=socket.SOCK_STREAM, flags=socket.AI_PASSIVE
    )[0]
    with socket.socket(family, kind, proto) as s:
        s.bind(address)
        return s.getsockname()[1]


def _client_host(host: str) -> str:
    """Where to connect to a server bound to ``host`` (the loopback for every interface)."""
    return {"0.0.0.0": "127.0.0.1", "::": "::1"}.get(host, host)


def _url_host(host: str) -> str:
    return f"[{host}]" if ":" in host else host


def display_problem(environ=os.environ) -> str | None:
    """Why a native viewer cannot open here, or None: no ``DISPLAY`` / ``WAYLAND_DISPLAY``, or
    nothing listening on the X11 socket (``/tmp/.X11-unix/X<n>`` or TCP port 6000 + n) or the
    Wayland socket the variables name."""
    wayland = environ.get("WAYLAND_DISPLAY")
    if wayland:
        path = (
            Path(wayland)
            if os.path.isabs(wayland)
            else Path(environ.get("XDG_RUNTIME_DIR", "/tmp")) / wayland
        )
        if _listens_unix(path):
            return None
    display = environ.get("DISPLAY")
    if not display:
        return (
            "no display (DISPLAY is not set)" if not wayland else f"no Wayland server at {wayland}"
        )
    host, _, rest = display.rpartition(":")
    number = rest.split(".")[0]
    if not number.isdigit():
        return f"DISPLAY={display!r} is not a display name"
    if host in ("", "unix") and _listens_unix(Path(f"/tmp/.X11-unix/X{number}")):
        return None
    try:
        with socket.create_connection((host or "localhost", 6000 + int(number)), timeout=1.0):
            return None
    except OSError:
        return f"no X server answers on DISPLAY={display}"


def _listens_unix(path: Path) -> bool:
    if not path.exists():
        return False
    s = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
    s.settimeout(1.0)
    try:
        s.connect(str(path))
        return True
    except OSError:
        return False
    finally:
        s.close()


def rerun_executable() -> str:
    """The ``rerun`` program beside this Python (the install's), else the one on ``PATH``."""
    here = Path(sys.executable).parent / "rerun"
    return str(here) if here.is_file() else (shutil.which("rerun") or "rerun")


def _wait_listening(host: str, port: int, proc: subprocess.Popen | None, timeout: float) -> None:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if proc is not None and proc.poll() is not None:
            raise RuntimeError(f"the Rerun server exited with status {proc.returncode}")
        try:
            with socket.create_connection((host, port), timeout=0.5):
                return
        except OSError:
            time.sleep(0.1)
    raise TimeoutError(f"nothing listens on {host}:{port} after {timeout:g} s")


class NativeViewer:
    """A native Rerun viewer on ``bind`` (``HOST`` or ``HOST:PORT``, :func:`parse_bind`): started
    detached, so it stays open after the run for the user to explore; ``port`` (or the one ``bind``
    names) is the port to use, and then a viewer already listening there is reused (``proc`` is
    None); without one, a free port of its own each time it starts."""

    def __init__(self, bind: str = "127.0.0.1", port: int | None = None):
        self.host, named = parse_bind(bind)
        self.bind, self.named = bind, port or named
        self.port = self.named or 0
        self.proc: subprocess.Popen | None = None
        self.log_path: Path | None = None
        self.failed: str | None = None  # why it could not start (later trials do not try again)

    @property
    def grpc_url(self) -> str:
        return f"rerun+http://{_url_host(_client_host(self.host))}:{self.port}/proxy"

    def start(self) -> NativeViewer:
        """Start (or reuse) the viewer; a RuntimeError saying why when it cannot."""
        if self.failed:
            raise RuntimeError(self.failed)
        try:
            return self._start()
        except RuntimeError as exc:
            self.failed = str(exc)
            raise

    def _start(self) -> NativeViewer:
        host = _client_host(self.host)
        if self.proc is not None and self.proc.poll() is None:
            return self
        if self.named:
            try:
                with socket.create_connection((host, self.port), timeout=0.5):
                    return self  # the port the user named has a viewer open: reuse it
            except OSError:
                pass
        else:
            self.port = free_port(self.host)
        fd, name = tempfile.mkstemp(prefix="fesmj-rerun-", suffix=".log")
        self.log_path = Path(name)
        with os.fdopen(fd, "wb") as log:
            self.proc = subprocess.Popen(
                [
                    rerun_executable(),
                    "--port",
                    str(self.port),
                    "--bind",
                    self.host,
                    "--memory-limit",
                    "75%",
                ],
                stdin=subprocess.DEVNULL,
                stdout=log,
                stderr=subprocess.STDOUT,
                start_new_session=True,
            )
        try:
            _wait_listening(host, self.port, self.proc, START_TIMEOUT)
            deadline = time.monotonic() + VIEWER_GRACE
            while time.monotonic() < deadline and self.proc.poll() is None:
                time.sleep(0.05)
        except (RuntimeError, TimeoutError) as exc:
            raise RuntimeError(
                f"the Rerun viewer did not start ({exc}{self.last_words()})"
            ) from None
        why = self.died()
        if why:
            raise RuntimeError(why)
        return self

    def died(self) -> str | None:
        """Why the viewer fesmj started is gone (None while it runs, or when it was reused)."""
        if self.proc is None or self.proc.poll() is None:
            return None
        return f"the Rerun viewer exited with status {self.proc.returncode}{self.last_words()}"

    def last_words(self) -> str:
        if self.log_path is None or not self.log_path.is_file():
            return ""
        lines = [
            ln.strip()
            for ln in self.log_path.read_text(errors="replace").splitlines()
            if ln.strip()
        ]
        return f": {lines[-1][:300]}" if lines else ""


@functools.cache
def native_viewer(bind: str = "127.0.0.1") -> NativeViewer:
    """The process's native viewer on ``bind`` (see :class:`NativeViewer`)."""
    return NativeViewer(bind)


class WebViewer:
    """A ``rerun --serve-web`` process serving the web viewer (``web_port``) and a gRPC proxy
    (``grpc_port``) on ``bind`` (``HOST`` or ``HOST:PORT``, :func:`parse_bind`): free ports of its
    own, unless ``bind`` names the proxy's port (then the page is on :data:`WEB_PAGE_PORT`).
    Started by the first recording in its own process group, with a parent-death signal; the
    group is killed when the process exits, whichever way (:meth:`stop`)."""

    def __init__(
        self, bind: str = "127.0.0.1", grpc_port: int | None = None, web_port: int | None = None
    ):
        self.host, named = parse_bind(bind)
        self.bind = bind
        self.grpc_port = grpc_port or named or 0
        self.web_port = web_port or (WEB_PAGE_PORT if named else 0)
        self.proc: subprocess.Popen | None = None

    @property
    def grpc_url(self) -> str:
        return f"rerun+http://{_url_host(_client_host(self.host))}:{self.grpc_port}/proxy"

    @property
    def page(self) -> str:
        host = _url_host(_client_host(self.host))
        return f"http://{host}:{self.web_port}/?url={quote(self.grpc_url, safe='')}"

    def serving(self) -> bool:
        return self.proc is not None and self.proc.poll() is None

    def connect(self, rec, blueprint) -> str:
        if not self.serving():
            self._start()
        rec.connect_grpc(self.grpc_url, default_blueprint=blueprint)
        return self.page

    def _start(self) -> None:
        self.grpc_port = self.grpc_port or free_port(self.host)
        while not self.web_port or self.web_port == self.grpc_port:
            self.web_port = free_port(self.host)
        parent = os.getpid()
        self.proc = subprocess.Popen(
            [
                rerun_executable(),
                "--serve-web",
                "--bind",
                self.host,
                "--port",
                str(self.grpc_port),
                "--web-viewer-port",
                str(self.web_port),
            ],
            stdin=subprocess.DEVNULL,
            stdout=subprocess.DEVNULL,
            stderr=subprocess.DEVNULL,
            start_new_session=True,  # its own process group: stop() ends it and its children
            preexec_fn=parent_death_signal(signal.SIGTERM, parent),
        )
        atexit.register(self.stop)
        _wait_listening(_client_host(self.host), self.grpc_port, self.proc, START_TIMEOUT)
        print(f"Rerun web viewer: {self.page}", file=sys.stderr, flush=True)

    def stop(self) -> None:
        """SIGTERM to the server's process group, SIGKILL after 5 s."""
        if self.proc is None:
            return
        with contextlib.suppress(OSError):
            os.killpg(self.proc.pid, signal.SIGTERM)
        try:
            self.proc.wait(5.0)
        except subprocess.TimeoutExpired:
            with contextlib.suppress(OSError):
                os.killpg(self.proc.pid, signal.SIGKILL)
            self.proc.wait()


_WEB_VIEWERS: dict[str, WebViewer] = {}


def web_viewer(bind: str = "127.0.0.1") -> WebViewer:
    """The process's one :class:`WebViewer` on ``bind``."""
    if bind not in _WEB_VIEWERS:
        _WEB_VIEWERS[bind] = WebViewer(bind)
    return _WEB_VIEWERS[bind]


def web_pages() -> list[str]:
    """The pages of the web viewers this process serves now (none when a viewer never started or
    died: then a run saved its recording instead and there is nothing to wait for)."""
    return [v.page for v in _WEB_VIEWERS.values() if v.serving()]


def serve_until_interrupted() -> None:
    """Keep this process (and the web viewer it serves) alive until Ctrl-C or SIGTERM: the way a
    user ends ``--rerun web``."""
    print("serving the Rerun web viewer; press Ctrl-C to stop", file=sys.stderr)
    try:
        while True:
            time.sleep(1.0)
    except (KeyboardInterrupt, Interrupted):
        pass
