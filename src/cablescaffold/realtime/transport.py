"""Byte transports to a board: pyserial URLs, and the pty pair a virtual rig serves on.

:class:`Transport` opens anything :func:`serial.serial_for_url` opens: a device
(``/dev/ttyACM0``, the Mega's USB serial port), a pty path (the virtual rig prints one),
``socket://host:port`` (a board behind a TCP bridge), ``loop://`` (pyserial's loopback, for
unit tests). Reads return what has arrived (at most after ``timeout``, possibly nothing);
a port that goes away raises :class:`PortClosed`, naming the URL.

:func:`open_pty` makes the pty pair of the virtual rig: the master end for the rig (raw,
non-blocking), the slave's path for the host. The rig keeps its own slave descriptor open,
so the pty survives a host that disconnects (or is killed) and reconnects.
"""

from __future__ import annotations

import os
import termios
import threading
import tty

from ..errors import InputError

__all__ = ["Transport", "PortClosed", "PortError", "open_pty", "DEFAULT_BAUD"]

#: the board's UART rate (firmware/README.md): exact at 16 MHz, 100 000 bytes/s each way
DEFAULT_BAUD = 1_000_000


class PortError(InputError):
    """A port that cannot be opened (names it and why)."""


class PortClosed(ConnectionError):
    """The port went away (the board was unplugged, the virtual rig stopped)."""


def _serial():
    try:
        import serial  # pyserial
    except ImportError:  # pragma: no cover - the 'realtime' extra installs it
        raise PortError("--port: talking to a board needs pyserial: pip install "
                        "'cablescaffold[realtime]'", "--port") from None
    return serial


class Transport:
    """A byte stream to the board over a pyserial URL.

    Parameters
    ----------
    url : str
        Device, pty path, ``socket://host:port`` or ``loop://``.
    baudrate : int
        Ignored by ptys, sockets and the loopback.
    timeout : float, s
        Longest wait of one :meth:`read`.
    """

    def __init__(self, url: str, baudrate: int = DEFAULT_BAUD, timeout: float = 0.02):
        if not isinstance(url, str) or not url or len(url) > 4096 or "\x00" in url:
            raise PortError(f"--port: expected a device, pty path or URL, got {url!r:.60}",
                            "--port")
        serial = _serial()
        self.url = url
        self._lock = threading.Lock()
        try:
            self._port = serial.serial_for_url(url, baudrate=baudrate, timeout=timeout,
                                               write_timeout=1.0, exclusive=None)
        except (serial.SerialException, OSError, ValueError) as exc:
            raise PortError(f"--port: cannot open '{url}': {exc}", "--port") from None
        self._closed = False
        self._serial_exc = serial.SerialException

    @property
    def closed(self) -> bool:
        return self._closed

    def read(self, max_bytes: int = 4096) -> bytes:
        """The bytes that have arrived (waits up to ``timeout`` for the first one)."""
        if self._closed:
            raise PortClosed(f"the port '{self.url}' is closed")
        try:
            waiting = self._port.in_waiting
            return self._port.read(min(max(1, waiting), max_bytes))
        except (self._serial_exc, OSError, TypeError, AttributeError) as exc:
            # pyserial reports a pty or device that went away as "device reports readiness
            # to read but returned no data"; a closed socket likewise
            raise PortClosed(f"the port '{self.url}' closed ({exc})") from None

    def write(self, data: bytes) -> None:
        """Send ``data`` whole (threads may share a transport: writes never interleave)."""
        if self._closed:
            raise PortClosed(f"the port '{self.url}' is closed")
        with self._lock:
            try:
                self._port.write(data)
            except (self._serial_exc, OSError, TypeError, AttributeError) as exc:
                raise PortClosed(f"the port '{self.url}' closed ({exc})") from None

    def discard_input(self) -> None:
        """Drop what arrived before now (stale frames of an earlier session)."""
        try:
            self._port.reset_input_buffer()
        except (self._serial_exc, OSError, AttributeError):
            pass

    def close(self) -> None:
        if not self._closed:
            self._closed = True
            try:
                self._port.close()
            except (self._serial_exc, OSError):
                pass

    def __enter__(self) -> Transport:
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def open_pty() -> tuple[int, int, str]:
    """A raw pty pair: ``(master_fd, slave_fd, slave_path)``; the master is non-blocking.

    Raw mode on both ends (no echo, no line editing, no CR/LF translation: the protocol is
    binary). The caller keeps ``slave_fd`` open for the pty's lifetime and closes both.
    """
    master, slave = os.openpty()
    for fd in (master, slave):
        tty.setraw(fd, termios.TCSANOW)
    os.set_blocking(master, False)
    return master, slave, os.ttyname(slave)
