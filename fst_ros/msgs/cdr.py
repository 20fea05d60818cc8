"""Direct CDR (XCDR1) reading and writing of the few message layouts fst_ros uses.

The predictor's hot path needs a handful of numbers from each input message and produces two
small outputs; the train-run simulator (:mod:`fst_ros.sim`) writes the input messages of its
bags (TwistStamped, PointStamped, Odometry) with the same writers. Building Python message
objects (``deserialize_message``) costs ~50 us per message; reading the fields straight out of
the serialized bytes costs ~2 us. Layouts follow the OMG CDR rules used by rmw (4-byte
encapsulation header, then primitives aligned to their size relative to the start of the
payload; strings as uint32 length including the NUL). Both byte orders are read; output is
little endian (``00 01 00 00``) with zero padding, so the same values always give the same
bytes (``rclpy.serialization.serialize_message`` leaves the padding uninitialised).
Equivalence with rclpy's (de)serialisation is tested for every layout.
"""
from __future__ import annotations

import functools
import struct

_LE = b'\x00\x01'
_BE = b'\x00\x00'
HEADER_LE = b'\x00\x01\x00\x00'


class CdrError(ValueError):
    """The bytes are not a CDR message of the expected layout."""


def _endian(buf):
    if len(buf) < 4:
        raise CdrError('shorter than the encapsulation header')
    kind = bytes(buf[:2])
    if kind == _LE:
        return '<'
    if kind == _BE:
        return '>'
    raise CdrError(f'unsupported CDR encapsulation {kind.hex()}')


def _align(offset, n):
    """Offset (into the buffer, payload starts at 4) aligned to n bytes."""
    return 4 + (((offset - 4) + n - 1) // n) * n


def _read_header(buf, e):
    """(stamp ns, frame_id, offset after the header) of a std_msgs/Header at the start."""
    try:
        sec, nsec, n = struct.unpack_from(e + 'iII', buf, 4)
        if nsec >= 1_000_000_000:               # builtin_interfaces/Time: [0, 1e9)
            raise CdrError(f'header.stamp.nanosec {nsec} out of range')
        end = 16 + n
        if n == 0 or end > len(buf):
            raise CdrError('bad frame_id length')
        frame = bytes(buf[16:end - 1]).decode('utf-8')
    except (struct.error, UnicodeDecodeError) as exc:
        raise CdrError(f'bad header: {exc}') from None
    return sec * 1_000_000_000 + nsec, frame, end


def _doubles(buf, e, offset, count):
    off = _align(offset, 8)
    try:
        return struct.unpack_from(f'{e}{count}d', buf, off), off + 8 * count
    except struct.error as exc:
        raise CdrError(f'truncated message: {exc}') from None


def read_twist_stamped(buf):
    """(stamp ns, frame_id, twist.linear.x) from a serialized geometry_msgs/TwistStamped."""
    e = _endian(buf)
    stamp, frame, off = _read_header(buf, e)
    twist, _ = _doubles(buf, e, off, 6)           # the whole message must be there
    return stamp, frame, twist[0]


def read_point_stamped(buf):
    """(stamp ns, frame_id, point.x) from a serialized geometry_msgs/PointStamped."""
    e = _endian(buf)
    stamp, frame, off = _read_header(buf, e)
    point, _ = _doubles(buf, e, off, 3)
    return stamp, frame, point[0]


def read_odometry(buf):
    """(stamp ns, frame_id, pose.position.x, twist.linear.x) from a nav_msgs/Odometry."""
    e = _endian(buf)
    stamp, frame, off = _read_header(buf, e)
    try:
        off = _align(off, 4)
        (n,) = struct.unpack_from(e + 'I', buf, off)     # child_frame_id
    except struct.error as exc:
        raise CdrError(f'truncated message: {exc}') from None
    off += 4 + n
    # pose: position (3), orientation (4), covariance (36); twist: linear, angular (6), cov (36)
    values, _ = _doubles(buf, e, off, 7 + 36 + 6 + 36)
    return stamp, frame, values[0], values[43]


def _header_bytes(stamp_ns, frame_id):
    sec, nsec = divmod(int(stamp_ns), 1_000_000_000)
    name = frame_id.encode('utf-8') + b'\x00'
    return HEADER_LE + struct.pack('<iII', sec, nsec, len(name)) + name


def _pad_to(buf, n):
    return buf + b'\x00' * ((-(len(buf) - 4)) % n)


def wrench_stamped(stamp_ns, frame_id, force, torque=(0.0, 0.0, 0.0)):
    """Serialized geometry_msgs/WrenchStamped (bytes) with force and torque (N, N m)."""
    return _pad_to(_header_bytes(stamp_ns, frame_id), 8) + struct.pack('<6d', *force, *torque)


def point_stamped(stamp_ns, frame_id, point):
    """Serialized geometry_msgs/PointStamped (bytes) with point (x, y, z) in m."""
    return _pad_to(_header_bytes(stamp_ns, frame_id), 8) + struct.pack('<3d', *point)


def twist_stamped(stamp_ns, frame_id, linear, angular=(0.0, 0.0, 0.0)):
    """Serialized geometry_msgs/TwistStamped (bytes) with linear (m/s) and angular (rad/s)
    velocity (x, y, z)."""
    return (_pad_to(_header_bytes(stamp_ns, frame_id), 8)
            + struct.pack('<6d', *linear, *angular))


def joint_state(stamp_ns, frame_id, names, position=(), velocity=(), effort=()):
    """Serialized sensor_msgs/JointState (bytes): the names and the three float64 arrays
    (each empty or as long as ``names``), zero padding (deterministic)."""
    w = _Writer()
    sec, nsec = divmod(int(stamp_ns), 1_000_000_000)
    w.buf += struct.pack('<iI', sec, nsec)
    w.string(frame_id)
    w.buf += _string_sequence(tuple(names), (len(w.buf) - 4) % 4)
    for values in (position, velocity, effort):
        w.u32(len(values))
        if len(values):
            w.align(8)
            w.buf += struct.pack(f'<{len(values)}d', *values)
    return bytes(w.buf)


@functools.lru_cache(maxsize=1024)
def _string_sequence(names, offset):
    """A CDR sequence<string> (count, then each string aligned to 4) starting at ``offset``
    mod 4 from the payload start, padding included (cached: the slab names repeat)."""
    w = _Writer()
    w.buf += b'\x00' * offset                   # stand-in bytes for the alignment only
    w.u32(len(names))
    for name in names:
        w.string(name)
    return bytes(w.buf[4 + offset:])


def read_joint_state(buf):
    """(stamp ns, frame_id, names, position, velocity, effort) of a serialized
    sensor_msgs/JointState (the arrays as tuples of floats)."""
    e = _endian(buf)
    stamp, frame, off = _read_header(buf, e)
    try:
        off = _align(off, 4)
        (n,) = struct.unpack_from(e + 'I', buf, off)
        off += 4
        names = []
        for _ in range(n):
            off = _align(off, 4)
            (k,) = struct.unpack_from(e + 'I', buf, off)
            if k == 0 or off + 4 + k > len(buf):
                raise CdrError('bad string length')
            names.append(bytes(buf[off + 4:off + 3 + k]).decode('utf-8'))
            off += 4 + k
        arrays = []
        for _ in range(3):
            off = _align(off, 4)
            (k,) = struct.unpack_from(e + 'I', buf, off)
            off += 4
            if k:
                values, off = _doubles(buf, e, off, k)
            else:
                values = ()
            arrays.append(tuple(values))
    except (struct.error, UnicodeDecodeError) as exc:
        raise CdrError(f'truncated message: {exc}') from None
    return (stamp, frame, names, *arrays)


_NO_COVARIANCE = (0.0,) * 36


def odometry(stamp_ns, frame_id, child_frame_id, position, linear, *,
             orientation=(0.0, 0.0, 0.0, 1.0), angular=(0.0, 0.0, 0.0),
             pose_covariance=_NO_COVARIANCE, twist_covariance=_NO_COVARIANCE):
    """Serialized nav_msgs/Odometry (bytes): pose.pose.position (x, y, z) m and orientation
    (x, y, z, w) in ``frame_id``; twist.twist.linear (m/s) and angular (rad/s) in
    ``child_frame_id``; the 6x6 row-major covariances (36 values each) of the pose
    (m^2, rad^2) and the twist (m^2/s^2, rad^2/s^2)."""
    if len(pose_covariance) != 36 or len(twist_covariance) != 36:
        raise ValueError('pose_covariance and twist_covariance need 36 values each')
    name = child_frame_id.encode('utf-8') + b'\x00'
    head = _pad_to(_header_bytes(stamp_ns, frame_id), 4) + struct.pack('<I', len(name)) + name
    return _pad_to(head, 8) + struct.pack('<85d', *position, *orientation, *pose_covariance,
                                          *linear, *angular, *twist_covariance)


class _Writer:
    """Little-endian CDR writer with alignment relative to the payload start."""

    def __init__(self):
        self.buf = bytearray(HEADER_LE)

    def align(self, n):
        self.buf += b'\x00' * ((-(len(self.buf) - 4)) % n)

    def u8(self, v):
        self.buf.append(v)

    def u32(self, v):
        self.align(4)
        self.buf += struct.pack('<I', v)

    def string(self, text):
        buf = self.buf
        pad = (4 - len(buf)) % 4             # align the length to 4 relative to the payload
        if pad:
            buf += b'\x00' * pad
        buf += _string_bytes(text)


@functools.lru_cache(maxsize=4096)
def _string_bytes(text):
    """A CDR string: uint32 length including the NUL, the UTF-8 bytes, the NUL (cached: the
    diagnostics repeat their keys and names every period)."""
    data = text.encode('utf-8') + b'\x00'
    return struct.pack('<I', len(data)) + data


def diagnostic_array(stamp_ns, frame_id, statuses):
    """Serialized diagnostic_msgs/DiagnosticArray (bytes) from (level, name, message,
    hardware_id, [(key, value), ...]) tuples; zero padding, so deterministic."""
    w = _Writer()
    sec, nsec = divmod(int(stamp_ns), 1_000_000_000)
    w.buf += struct.pack('<iI', sec, nsec)
    w.string(frame_id)
    w.u32(len(statuses))
    for level, name, message, hardware_id, values in statuses:
        w.u8(level)
        w.string(name)
        w.string(message)
        w.string(hardware_id)
        w.u32(len(values))
        for key, value in values:
            w.string(key)
            w.string(value)
    return bytes(w.buf)
