"""Where a Rerun recording goes: a native viewer (needs a usable display), a file, or the web
viewer.

* :func:`display_problem` says why no native viewer can open (no ``DISPLAY``, or one nobody
  listens on, e.g. ``DISPLAY=:55``): then a run saves its recording instead, and says why, rather
  than spawning a viewer that dies and leaves the recording stream waiting for it for ever.
* :func:`rerun_executable` finds the ``rerun`` viewer that came with the install (the venv's
  ``bin`` folder need not be on ``PATH``).
* :func:`native_viewer`: the native viewer, started by fesmj itself (``rerun --port 9876 --bind
  127.0.0.1``) so that a viewer that cannot start is seen within seconds (it exits, and its last
  words are reported) and one that dies later is seen when the recording closes; a viewer already
  listening on the port is reused, as ``rerun.spawn`` does.
* :class:`WebViewer`: one ``rerun --serve-web`` process per process, bound to the loopback
  address unless asked otherwise (``fesmj run --rerun web --bind ADDR``); recordings connect to it.
"""

from __future__ import annotations

import atexit
import functools
import os
import shutil
import socket
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from urllib.parse import quote

START_TIMEOUT = 15.0  #: s to wait for a viewer or server process to listen
VIEWER_GRACE = 1.5  #: s a freshly started native viewer must survive after it listens (it opens its
#: window then: a viewer without a usable GPU exits within ~0.1 s here)
FLUSH_TIMEOUT = 10.0  #: s a recording may take to flush to a viewer before the viewer is dropped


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
    """A native Rerun viewer on ``127.0.0.1:port`` (or ``bind``): started detached, so it stays open
    after the run for the user to explore; ``proc`` is None when an existing viewer was reused."""

    def __init__(self, bind: str = "127.0.0.1", port: int = 9876):
        self.bind, self.port = bind, port
        self.proc: subprocess.Popen | None = None
        self.log_path: Path | None = None
        self.failed: str | None = None  # why it could not start (later trials do not try again)

    @property
    def grpc_url(self) -> str:
        host = "127.0.0.1" if self.bind in ("0.0.0.0", "::") else self.bind
        return f"rerun+http://{host}:{self.port}/proxy"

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
        host = "127.0.0.1" if self.bind in ("0.0.0.0", "::") else self.bind
        if self.proc is not None and self.proc.poll() is None:
            return self
        try:
            with socket.create_connection((host, self.port), timeout=0.5):
                return self  # a viewer is already open there: reuse it
        except OSError:
            pass
        fd, name = tempfile.mkstemp(prefix="fesmj-rerun-", suffix=".log")
        self.log_path = Path(name)
        with os.fdopen(fd, "wb") as log:
            self.proc = subprocess.Popen(
                [
                    rerun_executable(),
                    "--port",
                    str(self.port),
                    "--bind",
                    self.bind,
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
    (``grpc_port``) on ``bind``; started by the first recording, stopped when the process exits."""

    def __init__(self, bind: str = "127.0.0.1", grpc_port: int = 9876, web_port: int = 9090):
        self.bind, self.grpc_port, self.web_port = bind, grpc_port, web_port
        self.proc: subprocess.Popen | None = None

    @property
    def grpc_url(self) -> str:
        return f"rerun+http://{self._host}:{self.grpc_port}/proxy"

    @property
    def page(self) -> str:
        return f"http://{self._host}:{self.web_port}/?url={quote(self.grpc_url, safe='')}"

    @property
    def _host(self) -> str:
        return "127.0.0.1" if self.bind in ("0.0.0.0", "::") else self.bind

    def connect(self, rec, blueprint) -> str:
        if self.proc is None or self.proc.poll() is not None:
            self.proc = subprocess.Popen(
                [
                    rerun_executable(),
                    "--serve-web",
                    "--bind",
                    self.bind,
                    "--port",
                    str(self.grpc_port),
                    "--web-viewer-port",
                    str(self.web_port),
                ],
                stdout=subprocess.DEVNULL,
                stderr=subprocess.DEVNULL,
            )
            atexit.register(self.stop)
            _wait_listening(self._host, self.grpc_port, self.proc, START_TIMEOUT)
            print(f"Rerun web viewer: {self.page}", file=sys.stderr, flush=True)
        rec.connect_grpc(self.grpc_url, default_blueprint=blueprint)
        return self.page

    def stop(self) -> None:
        if self.proc is not None and self.proc.poll() is None:
            self.proc.terminate()
            try:
                self.proc.wait(5.0)
            except subprocess.TimeoutExpired:
                self.proc.kill()


@functools.cache
def web_viewer(bind: str = "127.0.0.1") -> WebViewer:
    """The process's one :class:`WebViewer` on ``bind``."""
    return WebViewer(bind)
