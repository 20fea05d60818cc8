"""Benchmark (issue 11): bag write and read throughput, the mcap-library BagWriter/BagReader
against the hand-written bagio of commit b7d890a, measured side by side in one run.

The old module is loaded from git (``git show b7d890a:fst_ros/bag/bagio.py``) into a temporary
module.  Two cases: ``small`` = N 100-byte payloads over 3 topics; ``mix`` = the messages of
every bundled bag, repeated to N (inputs, outputs and diagnostics as the replay writes them).
Each writer writes its own bag, each reader reads both bags in log-time order, old and new
taking turns (best of ``--repeats`` each) and timed in CPU seconds of this process
(``time.process_time``), which other load on a shared machine disturbs far less than wall
time.  Prints msg/s and the ratio new/old (> 1: the new one is faster).  Acceptance (issue
11): writing within 2x of the old writer.
"""
import argparse
import importlib.util
import itertools
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from fst_ros.bag import BagReader, BagWriter

REPO = Path(__file__).resolve().parents[1]
OLD_COMMIT = 'b7d890a'


def _old_bagio(tmp):
    """Import the hand-written bagio of OLD_COMMIT as a module."""
    source = subprocess.run(['git', 'show', f'{OLD_COMMIT}:fst_ros/bag/bagio.py'], cwd=REPO,
                            check=True, capture_output=True).stdout
    path = tmp / 'old_bagio.py'
    path.write_bytes(source)
    spec = importlib.util.spec_from_file_location('old_bagio', path)
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module         # dataclasses look the module up
    spec.loader.exec_module(module)
    return module


def _small(n):
    """(topics, messages): n 100-byte payloads over 3 topics, 1 ms apart."""
    topics = [(f'/t{k}', 'std_msgs/msg/Float64', None) for k in range(3)]
    payload = bytes(range(100))
    messages = [(f'/t{i % 3}', payload, 10**18 + i * 1_000_000) for i in range(n)]
    return topics, messages


def _mix(n):
    """(topics, messages): every bundled bag's messages, repeated to n, times increasing."""
    topics, source = {}, []
    for bag in sorted(p for p in (REPO / 'bags').iterdir() if (p / 'metadata.yaml').is_file()):
        reader = BagReader(bag)
        for t in reader.topics():
            topics.setdefault(t.name, (t.name, t.type, t.offered_qos_profiles))
        source += [(m.topic, m.data) for m in reader.messages()]
    messages = [(topic, data, 10**18 + i * 1_000_000)
                for i, (topic, data) in zip(range(n), itertools.cycle(source))]
    return list(topics.values()), messages


def _write(writer_class, path, topics, messages):
    """Write one bag; returns the CPU seconds taken (open to close)."""
    t0 = time.process_time()
    with writer_class(path) as writer:
        for name, type_name, qos in topics:
            writer.add_topic(name, type_name, qos)
        write = writer.write
        for topic, data, log in messages:
            write(topic, data, log)
    return time.process_time() - t0


def _read(reader_class, path):
    """Read every message of a bag in log-time order; returns (CPU seconds, count)."""
    t0 = time.process_time()
    count = sum(1 for _ in reader_class(path).messages())
    return time.process_time() - t0, count


def _alternating(repeats, run):
    """Return {label: best seconds} of run('old') and run('new'), taken in turns."""
    best = {'old': float('inf'), 'new': float('inf')}
    for _ in range(repeats):
        for label in best:
            best[label] = min(best[label], run(label))
    return best


def main():
    parser = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    parser.add_argument('-n', type=int, default=200_000, help='messages per case')
    parser.add_argument('--repeats', type=int, default=5)
    opts = parser.parse_args()
    tmp = Path(tempfile.mkdtemp())
    try:
        old = _old_bagio(tmp)
        print(f'{"case":6s} {"what":22s} {"old msg/s":>10s} {"new msg/s":>10s} {"new/old":>8s}'
              f'  (best of {opts.repeats}, {opts.n} messages)')
        for case, make in (('small', _small), ('mix', _mix)):
            topics, messages = make(opts.n)
            n = len(messages)
            bags = {label: tmp / f'{case}_{label}' for label in ('old', 'new')}
            writers = {'old': old.BagWriter, 'new': BagWriter}
            readers = {'old': old.BagReader, 'new': BagReader}

            def write(label):
                shutil.rmtree(bags[label], ignore_errors=True)
                return _write(writers[label], bags[label], topics, messages)
            _row(case, 'write', n, _alternating(opts.repeats, write))
            for written in ('old', 'new'):
                def read(label, written=written):
                    seconds, count = _read(readers[label], bags[written])
                    assert count == n, (label, written, count)
                    return seconds
                _row(case, f'read the {written} bag', n, _alternating(opts.repeats, read))
    finally:
        shutil.rmtree(tmp, ignore_errors=True)


def _row(case, what, n, seconds):
    old, new = n / seconds['old'], n / seconds['new']
    print(f'{case:6s} {what:22s} {old:10.0f} {new:10.0f} {new / old:8.2f}', flush=True)


if __name__ == '__main__':
    main()
