"""A :class:`~fst_ros.bag.writer.BagWriter` in a child process, for batch writers (the replay).

Why: the ``mcap`` library's Writer spends about 5 us of Python per message (a ``Message``
object, the record built field by field, statistics), 2.4 times what the hand-written writer
of earlier versions did; the offline replay writes about two messages per input message, so
the library alone made it a quarter slower. :class:`BackgroundBagWriter` runs the BagWriter in
a child process, on another core: the caller only packs each message into a batch (about
1 us) and goes on with the prediction. On one core use :class:`BagWriter` directly
(:func:`bag_writer` chooses).

Same file: the child makes exactly the :class:`BagWriter` calls the caller makes, in the same
order, so the bag's bytes are those a BagWriter in the caller would write (tested). The
caller's checks of topic, data and times are the BagWriter's, raised at the call as
:class:`~fst_ros.bag.common.BagError`; an error in the child (a full disk, say) is raised by
the next batch sent or by :meth:`close`, with the child's message. If the caller dies, the
child sees the pipe close and finalises the bag with what it received (a valid bag).

The child is forked when the caller has no other Python thread (a few milliseconds), else
started by the ``forkserver``; it is a daemon, joined by :meth:`close`.
"""
from __future__ import annotations

import multiprocessing
import os
import pickle
import struct
import threading

from fst_ros.bag.common import INT64_MAX, BagError, check_message

__all__ = ['BackgroundBagWriter', 'bag_writer']

#: per message in a batch: topic index, log time, publish time, data length
_HEAD = struct.Struct('<HQQI')
_BATCH_MESSAGES = 512
_BATCH_BYTES = 1 << 17
_TOPIC, _MESSAGES, _CLOSE = b'T', b'M', b'C'


def bag_writer(bag_dir, **kwargs):
    """A :class:`BackgroundBagWriter` on a machine with more than one CPU, else a
    :class:`~fst_ros.bag.writer.BagWriter` (same arguments, same file)."""
    if (os.cpu_count() or 1) > 1:
        return BackgroundBagWriter(bag_dir, **kwargs)
    from fst_ros.bag.writer import BagWriter
    return BagWriter(bag_dir, **kwargs)


def _widen(conn, size=1 << 20):
    """Let the pipe hold ``size`` bytes (Linux F_SETPIPE_SZ; elsewhere, or if refused, the
    default 64 KiB stays): a burst of large messages then does not stop the caller."""
    try:
        import fcntl
        fcntl.fcntl(conn.fileno(), getattr(fcntl, 'F_SETPIPE_SZ', 1031), size)
    except (ImportError, OSError):
        pass


def _child(bag_dir, kwargs, inbox, outbox, parent_end):
    """The child process: a BagWriter fed from ``inbox``; replies on ``outbox``."""
    parent_end.close()                    # so that the caller's death closes the pipe
    import signal
    signal.signal(signal.SIGINT, signal.SIG_IGN)   # Ctrl-C is the caller's: it closes us
    from fst_ros.bag.writer import BagWriter
    writer = None
    try:
        writer = BagWriter(bag_dir, **kwargs)
        outbox.send(('ready', None))
        names = []
        head = _HEAD
        while True:
            try:
                item = inbox.recv_bytes()
            except EOFError:              # the caller died: keep what arrived
                break
            tag, body = item[:1], memoryview(item)[1:]
            if tag == _MESSAGES:
                write = writer.write
                pos, end = 0, len(body)
                while pos < end:
                    index, log, pub, size = head.unpack_from(body, pos)
                    pos += head.size
                    write(names[index], bytes(body[pos:pos + size]), log, pub)
                    pos += size
            elif tag == _TOPIC:
                args, kw = pickle.loads(body)
                writer.add_topic(*args, **kw)
                names.append(args[0])
            elif tag == _CLOSE:
                break
        writer.close()
        _tell(outbox, ('closed', writer.message_count))
    except BaseException as exc:          # reported to the caller, who raises it
        _tell(outbox, ('error', str(exc) or type(exc).__name__))
        if writer is not None:
            try:
                writer.close()
            except BaseException:
                pass


def _tell(outbox, reply):
    """Send a reply to the caller; a caller that has died no longer listens."""
    try:
        outbox.send(reply)
    except OSError:                       # BrokenPipeError: the caller is gone
        pass


class BackgroundBagWriter:
    """Write a bag like :class:`~fst_ros.bag.writer.BagWriter`, in a child process.

    ``bag_dir`` and the keyword arguments are those of BagWriter. Methods: :meth:`add_topic`
    (the topic's index is fixed by the order of calls), :meth:`write` (serialised bytes, int
    ns times), :meth:`close`; ``message_count`` counts the messages written. Not for live
    recording: a message reaches the child only when its batch is full or at :meth:`close`.
    Not thread-safe (one caller).
    """

    def __init__(self, bag_dir, **kwargs):
        from pathlib import Path
        path = Path(bag_dir)
        if path.exists() and (not path.is_dir() or any(path.iterdir())):
            raise BagError(f'{path}: exists and is not an empty directory, not overwriting')
        self.path = path
        self._topics = {}
        self._parts = []
        self._size = 0
        self._count = 0
        self._closed = False
        method = 'fork' if threading.active_count() == 1 and \
            'fork' in multiprocessing.get_all_start_methods() else 'forkserver'
        ctx = multiprocessing.get_context(method)
        inbox, self._send = ctx.Pipe(duplex=False)
        _widen(self._send)               # the caller runs ahead of the child, not in step
        self._replies, outbox = ctx.Pipe(duplex=False)
        self._proc = ctx.Process(target=_child, args=(str(path), kwargs, inbox, outbox,
                                                      self._send),
                                 name='fst_ros bag writer', daemon=True)
        self._proc.start()
        inbox.close()
        outbox.close()
        self._ready = False              # the child's BagWriter is open (read without waiting)

    @property
    def message_count(self):
        """Number of messages written so far (int)."""
        return self._count

    @property
    def closed(self):
        """True once :meth:`close` has run."""
        return self._closed

    def add_topic(self, name, type_name, qos=None, type_hash='', **kwargs):
        """Create a topic, as :meth:`BagWriter.add_topic`; returns nothing."""
        self._check_open()
        if name in self._topics:
            raise BagError(f'{self.path}: topic {name} added twice')
        self._flush_batch()
        self._topics[name] = len(self._topics)
        self._post(_TOPIC + pickle.dumps(((name, type_name, qos, type_hash), kwargs)))

    def write(self, topic, data, log_time_ns, publish_time_ns=None):
        """Queue one serialised message, as :meth:`BagWriter.write`; returns nothing."""
        index = self._topics.get(topic)
        if (index is None or self._closed or type(data) is not bytes
                or type(log_time_ns) is not int or not 0 <= log_time_ns <= INT64_MAX
                or (publish_time_ns is not None and (type(publish_time_ns) is not int
                                                     or not 0 <= publish_time_ns <= INT64_MAX))):
            index, data, log_time_ns, publish_time_ns = self._slow_checks(
                topic, data, log_time_ns, publish_time_ns)
        pub = log_time_ns if publish_time_ns is None else publish_time_ns
        self._parts.append(_HEAD.pack(index, log_time_ns, pub, len(data)))
        self._parts.append(data)
        self._size += len(data)
        self._count += 1
        if len(self._parts) >= 2 * _BATCH_MESSAGES or self._size >= _BATCH_BYTES:
            self._flush_batch()

    def close(self):
        """Send what is queued, let the child finish the bag and wait for it; returns
        nothing. Raises BagError if the child failed."""
        if self._closed:
            return
        self._closed = True
        done = False
        try:
            self._flush_batch()
            self._post(_CLOSE)
            if not self._ready:
                self._reply('ready')
            self._reply('closed')
            done = True
        finally:
            self._send.close()
            # the bag is finished once the child said so; its exit (unmapping a copy of a
            # large caller) need not be waited for: the daemon is reaped later
            self._proc.join(timeout=0 if done else 60)
            self._replies.close()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()

    def __repr__(self):
        state = 'closed' if self._closed else 'open'
        return f'<BackgroundBagWriter {self.path} {state}, {self._count} messages>'

    # -- internals ----------------------------------------------------------------------------
    def _check_open(self):
        if self._closed:
            raise BagError(f'{self.path}: bag writer is closed')

    def _slow_checks(self, topic, data, log_time_ns, publish_time_ns):
        """The BagWriter's checks with its messages; returns (index, bytes, log, publish)."""
        self._check_open()
        return check_message(self._topics, self.path, topic, data, log_time_ns,
                             publish_time_ns)

    def _flush_batch(self):
        if self._parts:
            self._post(_MESSAGES + b''.join(self._parts))
            self._parts.clear()
            self._size = 0

    def _post(self, payload):
        if self._replies.poll():          # 'ready', or the child stopped early: say why
            self._reply(None if self._ready else 'ready')
            self._ready = True
        try:
            self._send.send_bytes(payload)
        except (BrokenPipeError, OSError):
            if not self._ready:
                self._reply('ready')
            self._reply(None)
            raise BagError(f'{self.path}: the bag writer process stopped') from None

    def _reply(self, expected):
        """Wait for the child's next reply; raise BagError unless it is ``expected``."""
        try:
            kind, value = self._replies.recv()
        except EOFError:
            raise BagError(f'{self.path}: the bag writer process stopped') from None
        if kind == 'error':
            self._closed = True
            raise BagError(value)
        if kind != expected:
            raise BagError(f'{self.path}: bag writer process said {kind!r}')
        return value
