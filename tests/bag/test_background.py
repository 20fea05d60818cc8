"""BackgroundBagWriter: the same bag as BagWriter, errors at the call or at close, and a
valid bag when its caller dies."""
import subprocess
import sys
import textwrap
import time

import pytest

from fst_ros.bag import BackgroundBagWriter, BagError, BagReader, BagWriter, bag_writer

TOPICS = [('/speed', 'geometry_msgs/msg/TwistStamped'),
          ('/position', 'geometry_msgs/msg/PointStamped'),
          ('/diagnostics', 'diagnostic_msgs/msg/DiagnosticArray')]
BASE = 1_700_000_000 * 10**9


def _write(cls, bag, n=3000):
    with cls(bag, flush_period_s=None, custom_data={'k': 'v'}) as writer:
        for name, typ in TOPICS:
            writer.add_topic(name, typ)
        for i in range(n):              # sizes vary, so batches close by count and by bytes
            name = TOPICS[i % 3][0]
            writer.write(name, bytes([i % 251]) * (20 + (i * 37) % 900), BASE + 1000 * i,
                         BASE + 1000 * i - 7 if i % 2 else None)
        assert writer.message_count == n
    return bag


@pytest.mark.noble_smoke
def test_same_bytes_as_the_bag_writer(tmp_path):
    a = _write(BagWriter, tmp_path / 'plain' / 'bag')
    b = _write(BackgroundBagWriter, tmp_path / 'background' / 'bag')
    for name in ('metadata.yaml', 'bag_0.mcap'):
        assert (a / name).read_bytes() == (b / name).read_bytes(), name
    assert BagReader(b).message_count == 3000


def test_bad_calls_fail_at_the_call(tmp_path):
    (tmp_path / 'full').mkdir()
    (tmp_path / 'full' / 'x').write_text('x')
    with pytest.raises(BagError, match='not an empty directory'):
        BackgroundBagWriter(tmp_path / 'full')
    writer = BackgroundBagWriter(tmp_path / 'bag', flush_period_s=None)
    writer.add_topic(*TOPICS[0])
    with pytest.raises(BagError, match="topic '/nope' was not added"):
        writer.write('/nope', b'x', BASE)
    with pytest.raises(BagError, match='must be serialised bytes'):
        writer.write('/speed', 'text', BASE)
    with pytest.raises(BagError, match='log_time_ns'):
        writer.write('/speed', b'x', -1)
    writer.write('/speed', bytearray(b'ok'), BASE)
    writer.close()
    assert [m.data for m in BagReader(tmp_path / 'bag').messages()] == [b'ok']
    with pytest.raises(BagError, match='closed'):
        writer.write('/speed', b'x', BASE)


def test_an_error_in_the_child_is_raised_with_its_message(tmp_path):
    writer = BackgroundBagWriter(tmp_path / 'bag', flush_period_s=None)
    writer.add_topic('/x', 'not a type')          # checked by the BagWriter in the child
    with pytest.raises(BagError, match='type must be pkg/msg/Type'):
        writer.close()


def test_a_dead_caller_leaves_a_finished_bag(tmp_path):
    """The caller is killed after three full batches: the child finishes the bag with them."""
    code = textwrap.dedent(f'''
        import os, signal
        from fst_ros.bag import BackgroundBagWriter
        w = BackgroundBagWriter({str(tmp_path / 'bag')!r}, flush_period_s=None)
        w.add_topic('/speed', 'geometry_msgs/msg/TwistStamped')
        for i in range(3 * 512 + 100):
            w.write('/speed', b'x' * 10, {BASE} + i)
        os.kill(os.getpid(), signal.SIGKILL)
    ''')
    # stderr is read until the orphaned child has exited too: it must stay quiet
    proc = subprocess.run([sys.executable, '-c', code], timeout=60, capture_output=True,
                          text=True)
    assert proc.returncode == -9 and 'Traceback' not in proc.stderr, proc.stderr
    for _ in range(100):                  # the orphaned child finishes on its own
        reader = BagReader(tmp_path / 'bag')
        if reader.recovered.complete:
            break
        time.sleep(0.1)
    assert reader.recovered.complete and not reader.warnings    # finalised, not killed
    assert reader.message_count == 3 * 512            # every batch sent; the rest was queued


def test_bag_writer_chooses_by_cpu_count(tmp_path, monkeypatch):
    monkeypatch.setattr('os.cpu_count', lambda: 1)
    with bag_writer(tmp_path / 'one', flush_period_s=None) as w:
        assert type(w) is BagWriter
    monkeypatch.setattr('os.cpu_count', lambda: 2)
    with bag_writer(tmp_path / 'two', flush_period_s=None) as w:
        assert type(w) is BackgroundBagWriter
