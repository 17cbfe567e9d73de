"""Bag files without ROS: type store, writer, metadata, readers, repair, info, export, CLI."""

from __future__ import annotations

import csv
import math
import subprocess
import sys

import numpy as np
import pytest
from bagutil import STEP_NS, header, synthetic_run, twist_stamped, visual_array
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory
from rosbags.highlevel import AnyReader
from rosbags.rosbag2 import WriterError
from ruamel.yaml import YAML

from aicon_ros.bag import cli
from aicon_ros.bag.export import export_topic, flatten
from aicon_ros.bag.info import bag_info
from aicon_ros.bag.reader import read_topics, select_topics
from aicon_ros.bag.repair import needs_repair, repair
from aicon_ros.bag.typestore import build_typestore, custom_types, find_msg_dir, plain_typestore
from aicon_ros.bag.writer import (
    BagWriter,
    header_stamp_ns,
    log_time_ns,
    make_qos,
    normalize_type,
    stamp_first,
    write_messages,
)

MSG_NAMES = ['AiconStatus', 'CameraMeasurement', 'CameraMeasurementArray', 'EstimatorBelief',
             'EstimatorBeliefArray', 'VisualMeasurement', 'VisualMeasurementArray',
             'WheelCommandStamped']


@pytest.fixture(scope='module')
def ts():
    return build_typestore()


@pytest.fixture(scope='module')
def run_bag(tmp_path_factory):
    msgs, truth = synthetic_run(40)
    path = tmp_path_factory.mktemp('bags') / 'run'
    qos = {'/aicon/status': [make_qos(reliability='best_effort', depth=5)]}
    write_messages(path, msgs, qos=qos, custom_data={'scenario': 'base'})
    return path, msgs, truth


def _meta(path):
    text = (path / 'metadata.yaml').read_text()
    return YAML(typ='safe').load(text)['rosbag2_bagfile_information']


# -- type store ------------------------------------------------------------------------------
def test_typestore_has_every_custom_message(ts):
    assert find_msg_dir().is_dir()
    names = set(custom_types())
    assert names == {f'aicon_msgs/msg/{n}' for n in MSG_NAMES}
    for n in MSG_NAMES:
        msgdef, _ = ts.generate_msgdef(f'aicon_msgs/msg/{n}', ros_version=2)
        assert msgdef.strip()
    assert 'aicon_msgs/msg/AiconStatus' not in plain_typestore().fielddefs
    assert 'nav_msgs/msg/Odometry' in ts.fielddefs


def test_explicit_msg_dir_without_msgs_is_an_error(tmp_path):
    with pytest.raises(FileNotFoundError):
        find_msg_dir(tmp_path)


def test_normalize_type():
    assert normalize_type('std_msgs/Header') == 'std_msgs/msg/Header'
    assert normalize_type('aicon_msgs/msg/AiconStatus') == 'aicon_msgs/msg/AiconStatus'
    with pytest.raises(ValueError):
        normalize_type('Header')


# -- log time rule ---------------------------------------------------------------------------
@pytest.mark.parametrize('little_endian', [True, False])
def test_header_stamp_read_from_bytes(ts, little_endian):
    t = 1_234_567_890_123_456_789
    msg = visual_array(ts, t, 0.1, 0.2)
    raw = ts.serialize_cdr(msg, 'aicon_msgs/msg/VisualMeasurementArray',
                           little_endian=little_endian)
    assert header_stamp_ns(raw) == t
    assert log_time_ns(raw, True, 5) == t
    assert log_time_ns(raw, False, 5) == 5


def test_zero_or_short_stamp_falls_back_to_receive_time(ts):
    raw = ts.serialize_cdr(twist_stamped(ts, 0, 1.0, 0.0, 0.0), 'geometry_msgs/msg/TwistStamped')
    assert header_stamp_ns(raw) is None
    assert log_time_ns(raw, True, 77) == 77
    assert header_stamp_ns(b'\x00\x01\x00\x00') is None


def test_stamp_first_types(ts):
    assert stamp_first(ts, 'aicon_msgs/msg/AiconStatus')
    assert stamp_first(ts, 'rosgraph_msgs/msg/Clock')
    assert stamp_first(ts, 'nav_msgs/msg/Odometry')
    assert not stamp_first(ts, 'std_msgs/msg/UInt64')
    assert not stamp_first(ts, 'geometry_msgs/msg/Twist')


# -- writer and metadata ---------------------------------------------------------------------
def test_metadata_has_what_ros2_bag_needs(run_bag):
    path, msgs, _ = run_bag
    info = _meta(path)
    assert info['version'] == 9
    assert info['storage_identifier'] == 'mcap'
    assert info['ros_distro'] == 'jazzy'
    assert info['message_count'] == len(msgs)
    assert info['relative_file_paths'] == ['run.mcap']
    assert (path / 'run.mcap').exists()
    assert info['custom_data'] == {'scenario': 'base'}
    assert info['starting_time']['nanoseconds_since_epoch'] == msgs[0][2]
    assert info['duration']['nanoseconds'] == msgs[-1][2] - msgs[0][2]
    topics = {t['topic_metadata']['name']: t for t in info['topics_with_message_count']}
    assert set(topics) == {m[0] for m in msgs}
    for name, t in topics.items():
        meta = t['topic_metadata']
        assert t['message_count'] == sum(1 for m in msgs if m[0] == name)
        assert meta['serialization_format'] == 'cdr'
        assert meta['type_description_hash'].startswith('RIHS01_')
        (qos,) = meta['offered_qos_profiles']
        assert set(qos) >= {'history', 'depth', 'reliability', 'durability', 'deadline',
                            'lifespan', 'liveliness', 'liveliness_lease_duration'}
    assert topics['/aicon/status']['topic_metadata']['offered_qos_profiles'][0][
        'reliability'] == 'best_effort'
    assert topics['/cmd_vel']['topic_metadata']['offered_qos_profiles'][0]['depth'] == 10


def test_mcap_has_zstd_chunks_schemas_and_jazzy_metadata(run_bag):
    path, msgs, _ = run_bag
    with open(path / 'run.mcap', 'rb') as fh:
        reader = make_reader(fh)
        summary = reader.get_summary()
        assert reader.get_header().profile == 'ros2'
        assert summary.chunk_indexes and all(c.compression == 'zstd' for c in summary.chunk_indexes)
        assert len(summary.channels) == len({m[0] for m in msgs})
        for channel in summary.channels.values():
            schema = summary.schemas[channel.schema_id]
            assert schema.encoding == 'ros2msg' and schema.data
            assert channel.message_encoding == 'cdr'
            assert 'offered_qos_profiles' in channel.metadata
        status_schema = next(s for s in summary.schemas.values()
                             if s.name == 'aicon_msgs/msg/AiconStatus').data.decode()
        assert 'float64[] contributions' in status_schema
        assert 'MSG: std_msgs/Header' in status_schema
        (meta,) = list(reader.iter_metadata())
        assert meta.name == 'rosbag2'
        embedded = YAML(typ='safe').load(meta.metadata['serialized_metadata'])
        assert embedded['ros_distro'] == 'jazzy'


def test_decoded_values_equal_written_without_custom_types(run_bag):
    path, msgs, truth = run_bag
    # rosbags AnyReader, type store without aicon_msgs: types come from the bag's schemas
    with AnyReader([path], default_typestore=plain_typestore()) as reader:
        decoded = [(c.topic, t, reader.deserialize(raw, c.msgtype))
                   for c, t, raw in reader.messages()]
    assert [(d[0], d[1]) for d in decoded] == [(m[0], m[2]) for m in msgs]
    for (_, _, got), (_, _, _, want) in zip(decoded, msgs, strict=True):
        assert flatten(got) == pytest.approx(flatten(want), nan_ok=True)
    # mcap-ros2 decoder: dynamic types from the embedded schemas only
    with open(path / 'run.mcap', 'rb') as fh:
        reader = make_reader(fh, decoder_factories=[DecoderFactory()])
        d_hat = [dec.beliefs[1].mean[1]
                 for _, ch, _, dec in reader.iter_decoded_messages(topics=['/aicon/beliefs'])]
        fh.seek(0)
        reader = make_reader(fh, decoder_factories=[DecoderFactory()])
        vm = [(m.log_time, dec.measurements[0].visual_angle, dec.header.stamp.sec,
               dec.header.stamp.nanosec)
              for _, _, m, dec in reader.iter_decoded_messages(topics=['/visual_measurements'])]
    np.testing.assert_allclose(d_hat, truth['d_hat'])
    want = [(t, m.measurements[0].visual_angle) for tp, _, t, m in msgs
            if tp == '/visual_measurements']
    assert [(v[0], v[1]) for v in vm] == want
    assert all(v[2] * 10**9 + v[3] == v[0] for v in vm)


def test_writer_rejects_unknown_type_and_type_change(tmp_path, ts):
    with BagWriter(tmp_path / 'b') as bag:
        with pytest.raises(KeyError):
            bag.add_topic('/x', 'nope_msgs/msg/Nothing')
        bag.add_topic('/x', 'std_msgs/msg/UInt64')
        assert bag.add_topic('/x', 'std_msgs/UInt64').topic == '/x'
        with pytest.raises(ValueError):
            bag.add_topic('/x', 'std_msgs/msg/String')
    with pytest.raises(WriterError):
        BagWriter(tmp_path / 'b')  # exists: rosbags never overwrites


def test_read_topics_and_selection(run_bag):
    path, msgs, _ = run_bag
    got = read_topics(path, ['aicon/status', '/missing'])
    assert len(got['aicon/status']) == sum(1 for m in msgs if m[0] == '/aicon/status')
    assert got['/missing'] == []
    topics = ['/a/b', '/cmd_vel', '/ground_truth/robot']
    assert select_topics(topics) == topics
    assert select_topics(topics, ['cmd_vel'], r'^/ground') == ['/cmd_vel', '/ground_truth/robot']


# -- kill -9 and repair ----------------------------------------------------------------------
def _twist_value(msg):
    return msg.twist.linear.x


def test_repair_keeps_every_completed_chunk(tmp_path, ts):
    path = tmp_path / 'killed'
    bag = BagWriter(path, flush_interval_s=None).open()
    bag.add_topic('/cmd_vel', 'geometry_msgs/msg/TwistStamped', qos=[make_qos()])
    bag.add_topic('/count', 'std_msgs/msg/UInt64', qos=[make_qos(durability='transient_local')])
    uint = ts.types['std_msgs/msg/UInt64']
    n = 0
    sizes = []
    for _chunk in range(4):
        for _ in range(250):
            t = 10**9 + n * STEP_NS
            raw = ts.serialize_cdr(twist_stamped(ts, t, float(n), 0.0, 0.0),
                                   'geometry_msgs/msg/TwistStamped')
            bag.write_received('/cmd_vel', 0, raw)
            bag.write('/count', t, ts.serialize_cdr(uint(data=n), 'std_msgs/msg/UInt64'))
            n += 1
        bag.flush()
        sizes.append((path / 'killed.mcap').stat().st_size)
    # the "kill": no close; the last chunk record is cut inside its compressed data, as a
    # dying write would leave it (its message index records come after it)
    bag._writer.storage.bio.close()
    with open(path / 'killed.mcap', 'r+b') as fh:
        fh.truncate(sizes[2] + 200)
    assert needs_repair(path)
    broken = bag_info(path)
    assert broken.source == 'mcap scan' and broken.message_count == 1500

    out = tmp_path / 'fixed'
    report = repair(path, out)
    assert report.messages == {'/cmd_vel': 750, '/count': 750}
    assert report.stopped_by
    assert not needs_repair(out)
    got = read_topics(out, ['/cmd_vel', '/count'])
    assert [_twist_value(m) for _, m in got['/cmd_vel']] == [float(i) for i in range(750)]
    assert [t for t, _ in got['/cmd_vel']] == [10**9 + i * STEP_NS for i in range(750)]
    assert [m.data for _, m in got['/count']] == list(range(750))
    info = _meta(out)
    assert info['ros_distro'] == 'jazzy' and info['message_count'] == 1500
    qos = {t['topic_metadata']['name']: t['topic_metadata']['offered_qos_profiles'][0]
           for t in info['topics_with_message_count']}
    assert qos['/count']['durability'] == 'transient_local'
    hashes = {t['topic_metadata']['type_description_hash']
              for t in info['topics_with_message_count']}
    assert all(h.startswith('RIHS01_') for h in hashes)


def test_repair_in_place_keeps_backup(tmp_path, ts):
    path = tmp_path / 'bag'
    msgs, _ = synthetic_run(10)
    bag = BagWriter(path).open()
    for topic, msgtype, t, msg in msgs:
        bag.add_topic(topic, msgtype)
        bag.write(topic, t, ts.serialize_cdr(msg, msgtype))
    bag.flush()
    bag._writer.storage.bio.close()  # killed after the last flush: nothing lost
    report = repair(path)
    assert report.total == len(msgs)
    assert (tmp_path / 'bag.orig' / 'bag.mcap').exists()
    assert _meta(path)['relative_file_paths'] == ['bag.mcap']
    assert bag_info(path).message_count == len(msgs)
    assert len(read_topics(path, ['/cmd_vel'])['/cmd_vel']) == 10


def test_sigkilled_writer_process_is_repairable(tmp_path):
    """A real SIGKILL of a process writing with the default 1 s flush interval."""
    path = tmp_path / 'proc'
    code = f'''
import sys, time
sys.path.insert(0, {str(tmp_path.parent)!r})
from aicon_ros.bag.typestore import build_typestore
from aicon_ros.bag.writer import BagWriter
ts = build_typestore()
U = ts.types['std_msgs/msg/UInt64']
bag = BagWriter({str(path)!r}, flush_interval_s=0.1).open()
bag.add_topic('/n', 'std_msgs/msg/UInt64')
i = 0
while True:
    bag.write('/n', 10**9 + i, ts.serialize_cdr(U(data=i), 'std_msgs/msg/UInt64'))
    i += 1
    if i % 500 == 0:
        print(i, flush=True)
        time.sleep(0.05)
'''
    proc = subprocess.Popen([sys.executable, '-c', code], stdout=subprocess.PIPE, text=True)
    try:
        for line in proc.stdout:
            if int(line) >= 5000:
                break
    finally:
        proc.kill()
        proc.wait()
    report = repair(path, tmp_path / 'proc_fixed')
    got = [m.data for _, m in read_topics(tmp_path / 'proc_fixed', ['/n'])['/n']]
    # flushed every 0.1 s while 500 messages arrive per 0.05 s: at most ~3 batches lost
    assert len(got) >= 3500
    assert got == list(range(len(got)))
    assert report.total == len(got)


# -- info, export, cli -----------------------------------------------------------------------
def test_info_matches_metadata(run_bag):
    path, msgs, _ = run_bag
    info = bag_info(path)
    assert info.source == 'metadata.yaml'
    assert info.storage == 'mcap' and info.version == 9 and info.ros_distro == 'jazzy'
    assert info.compression == 'zstd'
    assert info.message_count == len(msgs)
    assert math.isclose(info.duration_s, (msgs[-1][2] - msgs[0][2]) / 1e9)
    counts = {t.name: t.count for t in info.topics}
    assert counts['/aicon/beliefs'] == 40
    text = info.text()
    assert 'aicon_msgs/msg/EstimatorBeliefArray' in text and 'best_effort' in text


def test_export_csv(run_bag, tmp_path):
    path, msgs, truth = run_bag
    out = export_topic(path, '/aicon/beliefs', tmp_path / 'beliefs.csv')
    rows = list(csv.DictReader(open(out)))
    assert len(rows) == 40
    assert rows[0]['beliefs.1.name'] == 'target'
    np.testing.assert_allclose([float(r['beliefs.1.mean.1']) for r in rows], truth['d_hat'])
    assert int(rows[1]['log_time_ns']) - int(rows[0]['log_time_ns']) == STEP_NS
    with pytest.raises(KeyError):
        export_topic(path, '/nothing', tmp_path / 'x.csv')


def test_cli_info_repair_export(run_bag, tmp_path, capsys):
    path, _, _ = run_bag
    assert cli.main(['info', str(path)]) == 0
    assert 'Messages:          280' in capsys.readouterr().out
    assert cli.main(['repair', str(path)]) == 0
    assert 'fine' in capsys.readouterr().out
    out = tmp_path / 'cmd.csv'
    assert cli.main(['export', str(path), '/cmd_vel', '-o', str(out)]) == 0
    assert out.exists()
    assert cli.main(['info', str(tmp_path / 'nope')]) == 1


def _tf_message(ts, stamps):
    tfm = ts.types['tf2_msgs/msg/TFMessage']
    tst = ts.types['geometry_msgs/msg/TransformStamped']
    tr = ts.types['geometry_msgs/msg/Transform']
    v3, quat = ts.types['geometry_msgs/msg/Vector3'], ts.types['geometry_msgs/msg/Quaternion']
    return tfm(transforms=[tst(header=header(ts, t, 'world'), child_frame_id='odom',
                               transform=tr(translation=v3(x=1.0, y=2.0, z=0.0),
                                            rotation=quat(x=0.0, y=0.0, z=0.0, w=1.0)))
                           for t in stamps])


@pytest.mark.parametrize('little_endian', [True, False])
def test_tf_log_time_is_its_first_transforms_stamp(ts, little_endian):
    from aicon_ros.bag.writer import stamp_offset

    assert stamp_offset(ts, 'tf2_msgs/msg/TFMessage') == 8  # after the sequence length
    assert stamp_offset(ts, 'nav_msgs/msg/Odometry') == 4
    assert stamp_offset(ts, 'std_msgs/msg/UInt64') is None
    assert stamp_offset(ts, 'std_msgs/msg/Float64MultiArray') is None  # a sequence, no stamps
    t = 1_700_000_000_123_456_789
    raw = ts.serialize_cdr(_tf_message(ts, [t, t + 5]), 'tf2_msgs/msg/TFMessage',
                           little_endian=little_endian)
    assert header_stamp_ns(raw, 8) == t and log_time_ns(raw, 8, 5) == t
    empty = ts.serialize_cdr(_tf_message(ts, []), 'tf2_msgs/msg/TFMessage',
                             little_endian=little_endian)
    assert header_stamp_ns(empty, 8) is None and log_time_ns(empty, 8, 5) == 5


def test_tf_topics_are_recorded_whatever_the_selection():
    from aicon_ros.bag.recorder import TopicSelection

    sel = TopicSelection(['/cmd_vel:geometry_msgs/msg/TwistStamped'])
    assert sel('/tf') and sel('/tf_static') and not sel('/other')
    assert sel.typed['/tf_static'] == 'tf2_msgs/msg/TFMessage'
    assert not TopicSelection(['/cmd_vel'], tf=False)('/tf')
    assert not TopicSelection(['/cmd_vel'], exclude='^/tf')('/tf_static')
