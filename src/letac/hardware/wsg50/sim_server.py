"""The simulated WSG 50 on a real TCP socket: :class:`~letac.hardware.wsg50.sim_device.WSG50SimDevice`
behind a ``selectors`` loop.

Design: one thread runs the loop, which owns the device, every connection and every pending
reply, so there are no locks on the hot path; other threads talk to it only through
:meth:`WSG50SimServer.inject` and :meth:`WSG50SimServer.set_object` (locked queues of the
device) and read :meth:`WSG50SimServer.snapshot`. A connection the server drops, or one that
goes without DISCONNECT, is a bare disconnect for the device (FAST STOP).

Units: mm, mm/s, mm/s^2, N, s.
"""

from __future__ import annotations

import contextlib
import selectors
import socket
import threading
from dataclasses import dataclass, field

from letac.errors import DeviceError
from letac.hardware.wsg50.sim_device import (
    Fault,
    FaultKind,
    ServerSnapshot,
    Session,
    SpringObject,
    WSG50ServerConfig,
    WSG50SimDevice,
)

__all__ = [
    "Fault",
    "FaultKind",
    "ServerSnapshot",
    "SpringObject",
    "WSG50ServerConfig",
    "WSG50SimDevice",
    "WSG50SimServer",
]


@dataclass(eq=False)
class _Connection:
    """A client socket, its device session and the bytes not yet accepted by the socket."""

    sock: socket.socket
    session: Session
    pending_out: bytearray = field(default_factory=bytearray)


class WSG50SimServer:
    """The simulated WSG 50 on a TCP socket; ``start()`` runs it on a background thread.

    ``device`` is the gripper it serves (:class:`WSG50SimDevice`: its config, the part between
    the fingers, the physics and the clock; default: ``WSG50SimDevice()``); the server listens on
    ``device.config.host`` and ``.port``. Use as a context manager
    (``with WSG50SimServer(WSG50SimDevice(cfg, obj)) as srv: srv.address``) or call
    :meth:`serve_forever` from the command line.
    """

    def __init__(self, device: WSG50SimDevice | None = None) -> None:
        self.device = device if device is not None else WSG50SimDevice()
        self.config = self.device.config
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self._listener: socket.socket | None = None
        self._sel: selectors.DefaultSelector | None = None
        self._conns: dict[int, _Connection] = {}
        self._address: tuple[str, int] | None = None
        self.error: BaseException | None = None

    # ------------------------------------------------------------------ lifecycle
    @property
    def address(self) -> tuple[str, int]:
        """(host, port) the server listens on (after :meth:`bind` or :meth:`start`)."""
        if self._address is None:
            raise DeviceError("the simulated WSG 50 is not listening yet; call start() first")
        return self._address

    def bind(self) -> tuple[str, int]:
        """Open the listening socket (idempotent) and return its address."""
        if self._listener is not None:
            return self.address
        cfg = self.config
        listener = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
        listener.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        try:
            listener.bind((cfg.host, cfg.port))
        except OSError as exc:
            listener.close()
            raise DeviceError(
                f"cannot listen on {cfg.host}:{cfg.port} ({exc.strerror}); pick another --port "
                "(ports below 1024 need root)"
            ) from None
        listener.listen(4)
        listener.setblocking(False)
        self._listener = listener
        host, port = listener.getsockname()[:2]
        self._address = (str(host), int(port))
        self._sel = selectors.DefaultSelector()
        self._sel.register(listener, selectors.EVENT_READ, None)
        self.device.start_clock()
        return self._address

    def start(self) -> WSG50SimServer:
        """Bind and serve on a daemon thread; returns self."""
        self.bind()
        if self._thread is None:
            self._thread = threading.Thread(target=self._run_guarded, name="wsg50-sim", daemon=True)
            self._thread.start()
        return self

    def serve_forever(self) -> None:
        """Bind and serve on the calling thread until :meth:`close` (or KeyboardInterrupt)."""
        self.bind()
        self._run()

    def close(self) -> None:
        """Stop serving and close every socket (waits for the server thread, at most 2 s)."""
        self._stop.set()
        if self._thread is not None and self._thread is not threading.current_thread():
            self._thread.join(timeout=2.0)
        self._thread = None
        self._close_all()

    def __enter__(self) -> WSG50SimServer:
        return self.start()

    def __exit__(self, *exc: object) -> None:
        self.close()

    # ------------------------------------------------------------------ external controls
    def inject(self, fault: Fault) -> None:
        """Arm a fault for the next matching request(s) (thread-safe)."""
        self.device.inject(fault)

    def clear_faults(self) -> None:
        """Disarm every injected fault (thread-safe)."""
        self.device.clear_faults()

    def set_object(self, obj: SpringObject | None) -> None:
        """Put a part between the fingers, or take it away with None (thread-safe)."""
        self.device.set_object(obj, immediately=self._thread is None)

    def snapshot(self) -> ServerSnapshot:
        """The latest published state (refreshed every loop iteration, ~1 ms while busy)."""
        if self._address is None:
            raise DeviceError("the simulated WSG 50 has not started; call start() first")
        return self.device.snapshot()

    # ------------------------------------------------------------------ loop
    def _run_guarded(self) -> None:
        try:
            self._run()
        except BaseException as exc:  # keep the reason for tests and the CLI
            self.error = exc
            raise

    def _run(self) -> None:
        sel = self._sel
        if sel is None:
            raise DeviceError("bind() must run before the server loop")
        try:
            while not self._stop.is_set():
                busy = self.device.busy or any(c.pending_out for c in self._conns.values())
                for key, _mask in sel.select(timeout=0.001 if busy else 0.01):
                    if key.data is None:
                        self._accept()
                    else:
                        self._read(key.data)
                self.device.step()  # publishes the snapshot before anything is sent
                self._flush_all()
        finally:
            self._close_all()

    def _close_all(self) -> None:
        for conn in list(self._conns.values()):
            self._drop(conn, bare=False)
        if self._listener is not None:
            if self._sel is not None:
                with contextlib.suppress(KeyError, ValueError):
                    self._sel.unregister(self._listener)
            self._listener.close()
            self._listener = None
        if self._sel is not None:
            self._sel.close()
            self._sel = None

    # ------------------------------------------------------------------ connections
    def _accept(self) -> None:
        assert self._listener is not None and self._sel is not None
        try:
            sock, peer = self._listener.accept()
        except (BlockingIOError, InterruptedError):
            return
        sock.setblocking(False)
        sock.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
        conn = _Connection(sock=sock, session=self.device.open_session(f"{peer[0]}:{peer[1]}"))
        self._conns[sock.fileno()] = conn
        self._sel.register(sock, selectors.EVENT_READ, conn)

    def _drop(self, conn: _Connection, *, bare: bool) -> None:
        """Close a connection (and its session: bare means without DISCONNECT, FAST STOP)."""
        if self._sel is not None:
            with contextlib.suppress(KeyError, ValueError):
                self._sel.unregister(conn.sock)
        self._conns = {k: c for k, c in self._conns.items() if c is not conn}
        with contextlib.suppress(OSError):
            conn.sock.close()
        self.device.close_session(conn.session, bare=bare)

    def _read(self, conn: _Connection) -> None:
        try:
            data = conn.sock.recv(4096)
        except (BlockingIOError, InterruptedError):
            return
        except OSError:
            self._drop(conn, bare=True)
            return
        if not data:
            self._drop(conn, bare=True)
            return
        self.device.receive(conn.session, data)
        if conn.session.closed:  # the device hung up (an injected DROP_CONNECTION)
            self._drop(conn, bare=True)

    def _flush(self, conn: _Connection) -> None:
        conn.pending_out += self.device.take_output(conn.session)
        if not conn.pending_out or conn.session.closed:
            return
        try:
            sent = conn.sock.send(conn.pending_out)
        except (BlockingIOError, InterruptedError):
            return
        except OSError:
            self._drop(conn, bare=True)
            return
        del conn.pending_out[:sent]

    def _flush_all(self) -> None:
        for conn in list(self._conns.values()):
            self._flush(conn)
