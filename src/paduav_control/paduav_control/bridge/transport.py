"""Byte transports for one autopilot link: UDP and serial (own), TCP (pymavlink's mavtcp).

UDP is implemented here rather than with ``pymavlink.mavutil.mavudp`` because, in ``udpin``
mode, mavudp sends every outgoing packet to every address that ever sent it a datagram; the bridge
must send only to the one peer that proved to be the configured autopilot (see
:meth:`UdpTransport.pin`). Serial uses termios directly, so pyserial is not needed. Every
transport returns ``(data, address)`` pairs so that each source address gets its own MAVLink
parser (garbage from one sender cannot corrupt another's stream).

URL forms (as pymavlink): ``udpin:HOST:PORT`` (listen; PX4's offboard link sends to it),
``udpout:HOST:PORT`` (send to a listening peer), ``udp:`` (= udpin), ``tcp:HOST:PORT``,
``serial:/dev/ttyX[:BAUD]`` or a bare ``/dev/ttyX`` (baud from the configuration).
"""

import errno
import fcntl
import os
import socket
import termios
import time

MAX_DATAGRAM = 65535


class TransportError(OSError):
    """The link could not be opened."""


def _host_port(rest, url):
    host, sep, port = rest.rpartition(':')
    if not sep or not port.isdigit():
        raise TransportError(f'{url!r}: expected HOST:PORT')
    return host or '0.0.0.0', int(port)


class UdpTransport:
    """Non-blocking UDP socket bound (udpin) or aimed (udpout) as the URL says.

    A udpin port is bound exclusively: a port already in use is a :class:`TransportError` at
    start, and while the bridge holds it another process's bind fails (``EADDRINUSE``).

    Parameters
    ----------
    url : str
        ``udpin:HOST:PORT``, ``udp:HOST:PORT`` or ``udpout:HOST:PORT``. Port 0 with udpin binds an
        ephemeral port (tests); :attr:`local_address` tells which.
    """

    def __init__(self, url):
        self.url = url
        scheme, _, rest = url.partition(':')
        host, port = _host_port(rest, url)
        self.server = scheme in ('udpin', 'udp')
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        try:
            if self.server:
                # Exclusive: no SO_REUSEADDR / SO_REUSEPORT, so (on Linux) no second socket can
                # bind this port, on any address, and take the autopilot's datagrams.
                self.sock.bind((host, port))
                self.peer = None
            else:
                ip = socket.gethostbyname(host)
                self.sock.bind(('127.0.0.1' if ip.startswith('127.') else '0.0.0.0', 0))
                self.peer = (ip, port)
        except OSError as exc:
            self.sock.close()
            raise TransportError(f'{url!r}: {exc}') from exc
        self.sock.setblocking(False)
        self.write_errors = 0

    @property
    def local_address(self):
        """(host, port) the socket is bound to."""
        return self.sock.getsockname()

    @property
    def can_send(self):
        """True once there is a peer to send to (udpout: always; udpin: after :meth:`pin`)."""
        return self.peer is not None

    def pin(self, address):
        """Send to ``address`` from now on (udpin: the address of the verified autopilot)."""
        if self.server and address is not None:
            self.peer = address

    def fileno(self):
        """File descriptor for select()."""
        return self.sock.fileno()

    def read(self, max_datagrams=64):
        """Return up to ``max_datagrams`` pending ``(bytes, (host, port))`` pairs; never blocks."""
        out = []
        for _ in range(max_datagrams):
            try:
                data, addr = self.sock.recvfrom(MAX_DATAGRAM)
            except (BlockingIOError, InterruptedError):
                break
            except ConnectionRefusedError:
                continue  # ICMP port unreachable from an earlier send: keep reading
            except OSError as exc:
                if exc.errno in (errno.EAGAIN, errno.EWOULDBLOCK):
                    break
                raise
            out.append((data, addr))
        return out

    def write(self, buf):
        """Send ``buf`` to the peer; return False when there is none or the send failed."""
        if self.peer is None:
            return False
        try:
            self.sock.sendto(buf, self.peer)
            return True
        except OSError:
            self.write_errors += 1
            return False

    def close(self):
        """Close the socket."""
        self.sock.close()


class SerialTransport:
    """Serial port (UART, USB CDC/FTDI) opened raw with termios: no pyserial needed.

    A port that disappears (USB unplugged) is closed and reopened every ``reopen_s`` seconds;
    meanwhile reads return nothing and writes fail (the link then goes down by heartbeat
    timeout, as for any other silence).

    Parameters
    ----------
    url : str
        ``serial:/dev/ttyX[:BAUD]`` or ``/dev/ttyX``.
    baud : int
        Baud rate when the URL gives none.
    """

    server = False
    peer = None
    local_address = None
    can_send = True

    def __init__(self, url, baud, reopen_s=1.0):
        self.url = url
        device = url[len('serial:'):] if url.startswith('serial:') else url
        head, sep, tail = device.rpartition(':')
        if sep and tail.isdigit():
            device, baud = head, int(tail)
        self.device = device
        self.baud = int(baud)
        speed = getattr(termios, f'B{self.baud}', None)
        if speed is None:
            raise TransportError(f'{url!r}: unsupported baud rate {self.baud}')
        self.speed = speed
        self.reopen_s = reopen_s
        self.fd = None
        self.next_open = 0.0
        self.write_errors = 0
        self.reopens = 0
        self._open(initial=True)

    def _open(self, initial=False):
        try:
            fd = os.open(self.device, os.O_RDWR | os.O_NOCTTY | os.O_NONBLOCK)
        except OSError as exc:
            if initial:
                raise TransportError(f'{self.url!r}: {exc}') from exc
            self.next_open = time.monotonic() + self.reopen_s
            return
        try:
            attrs = termios.tcgetattr(fd)
            # Raw 8N1, no flow control, no echo, reads return what is there.
            attrs[0] = 0                                    # iflag
            attrs[1] = 0                                    # oflag
            attrs[2] = termios.CS8 | termios.CREAD | termios.CLOCAL   # cflag
            attrs[3] = 0                                    # lflag
            attrs[4] = attrs[5] = self.speed                # ispeed, ospeed
            attrs[6][termios.VMIN] = 0
            attrs[6][termios.VTIME] = 0
            termios.tcsetattr(fd, termios.TCSANOW, attrs)
            termios.tcflush(fd, termios.TCIOFLUSH)
            # Exclusive: further open()s of the tty fail with EBUSY (except for root).
            fcntl.ioctl(fd, termios.TIOCEXCL)
        except (termios.error, OSError) as exc:
            os.close(fd)
            if initial:
                raise TransportError(f'{self.url!r}: not a serial port: {exc}') from exc
            self.next_open = time.monotonic() + self.reopen_s
            return
        self.fd = fd
        if not initial:
            self.reopens += 1

    def _lost(self):
        if self.fd is not None:
            try:
                os.close(self.fd)
            except OSError:
                pass
        self.fd = None
        self.next_open = time.monotonic() + self.reopen_s

    def pin(self, address):
        """Point-to-point link: nothing to pin."""

    def fileno(self):
        """File descriptor for select(), or None while the port is closed."""
        if self.fd is None and time.monotonic() >= self.next_open:
            self._open()
        return self.fd

    def read(self, max_datagrams=64):
        """Return the pending bytes as ``[(bytes, None)]`` (or [])."""
        if self.fd is None:
            return []
        try:
            data = os.read(self.fd, 4096)
        except (BlockingIOError, InterruptedError):
            return []
        except OSError:
            self._lost()
            return []
        return [(data, None)] if data else []

    def write(self, buf):
        """Write ``buf`` whole or not at all (a full output buffer drops the frame)."""
        if self.fd is None:
            self.write_errors += 1
            return False
        try:
            n = os.write(self.fd, buf)
        except BlockingIOError:
            self.write_errors += 1
            return False
        except OSError:
            self._lost()
            self.write_errors += 1
            return False
        if n < len(buf):
            # A partial frame would corrupt the next one: finish it (short, bounded wait).
            try:
                view = memoryview(buf)[n:]
                end = time.monotonic() + 0.01
                while view and time.monotonic() < end:
                    try:
                        k = os.write(self.fd, view)
                        view = view[k:]
                    except BlockingIOError:
                        time.sleep(0.0005)
            except OSError:
                self._lost()
                return False
        return True

    def close(self):
        """Close the port."""
        self._lost()


class MavutilTransport:
    """TCP client through ``pymavlink.mavutil`` (bytes only; parsing is ours).

    Parameters
    ----------
    url : str
        ``tcp:HOST:PORT``.
    baud : int
        Unused (kept for a uniform signature).
    """

    def __init__(self, url, baud):
        from pymavlink import mavutil
        self.url = url
        device = url
        try:
            self.conn = mavutil.mavlink_connection(device, baud=baud, autoreconnect=True)
        except Exception as exc:  # noqa: BLE001 - serial.SerialException, socket errors, ...
            raise TransportError(f'{url!r}: {exc}') from exc
        self.write_errors = 0

    local_address = None
    can_send = True
    server = False
    peer = None

    def pin(self, address):
        """Point-to-point link: nothing to pin."""

    def fileno(self):
        """File descriptor for select(), or None."""
        try:
            return self.conn.fd if self.conn.fd is not None else self.conn.port.fileno()
        except Exception:  # noqa: BLE001
            return None

    def read(self, max_datagrams=64):
        """Return the pending bytes as ``[(bytes, None)]`` (or [])."""
        try:
            data = self.conn.recv(4096)
        except Exception:  # noqa: BLE001 - a serial or TCP hiccup must not kill the bridge
            return []
        if not data:
            return []
        if isinstance(data, str):
            data = data.encode('latin-1')
        return [(bytes(data), None)]

    def write(self, buf):
        """Write ``buf``; return False on failure."""
        try:
            self.conn.write(buf)
            return True
        except Exception:  # noqa: BLE001
            self.write_errors += 1
            return False

    def close(self):
        """Close the port."""
        try:
            self.conn.close()
        except Exception:  # noqa: BLE001
            pass


def open_transport(url, baud=921600):
    """Open the transport for a pymavlink-style URL."""
    if url.startswith(('udpin:', 'udpout:', 'udp:')):
        return UdpTransport(url)
    if url.startswith(('serial:', '/dev/')):
        return SerialTransport(url, baud)
    if url.startswith(('tcp:', 'tcpin:')):
        return MavutilTransport(url, baud)
    raise TransportError(f'{url!r}: unsupported link URL')


def free_udp_ports(n=2, host='127.0.0.1'):
    """``n`` UDP ports free on ``host`` now (bound to port 0 together, then released)."""
    socks = [socket.socket(socket.AF_INET, socket.SOCK_DGRAM) for _ in range(n)]
    try:
        for sock in socks:
            sock.bind((host, 0))
        return [sock.getsockname()[1] for sock in socks]
    finally:
        for sock in socks:
            sock.close()
