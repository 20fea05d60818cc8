"""rosbag2 bags in MCAP format, as ROS 2 Jazzy writes them (no rclpy needed to read or write).

A bag is a directory ``<bag>/`` holding ``metadata.yaml`` (rosbag2 metadata version 9) and one
MCAP file ``<bag>/<bag>_0.mcap`` in rosbag2_storage_mcap's layout.  Modules, each importing
only those before it:

- :mod:`~fst_ros.bag.common`: :class:`BagError` and the format constants;
- :mod:`~fst_ros.bag.yamlio`: YAML as yaml-cpp writes it (a PyYAML SafeDumper subclass);
- :mod:`~fst_ros.bag.qos`: offered QoS profiles (v9 maps);
- :mod:`~fst_ros.bag.msgdefs`: schema text and RIHS01 type hashes of installed types;
- :mod:`~fst_ros.bag.metadata`: the BagMetadata map and metadata.yaml;
- :mod:`~fst_ros.bag.writer`: :class:`BagWriter` (through ``mcap.writer.Writer``; crash-safe);
- :mod:`~fst_ros.bag.background`: :class:`BackgroundBagWriter`, the same in a child process
  (batch writing on another core; :func:`bag_writer` chooses);
- :mod:`~fst_ros.bag.mcapfile`, :mod:`~fst_ros.bag.reader`: :class:`BagReader` (through the
  ``mcap`` readers; also killed files);
- :mod:`~fst_ros.bag.recovery`: :func:`recover` (``fst-bag recover``).

Decoding messages needs rclpy and lives in :mod:`fst_ros.ros.messages`.
"""
from fst_ros.bag.background import BackgroundBagWriter, bag_writer
from fst_ros.bag.common import (DEFAULT_CHUNK_SIZE, METADATA_FILE, METADATA_VERSION,
                                BagError)
from fst_ros.bag.metadata import metadata_mismatches, metadata_yaml, read_metadata
from fst_ros.bag.msgdefs import message_definition, rihs01_hash, type_description_hash
from fst_ros.bag.qos import QOS_KEYS, normalize_qos, qos_profiles_yaml
from fst_ros.bag.reader import BagMessage, BagReader, RecoveryInfo, TopicInfo
from fst_ros.bag.recovery import RecoverReport, orig_dir, recover
from fst_ros.bag.writer import BagWriter
from fst_ros.bag.yamlio import yaml_dump

__all__ = [
    'BackgroundBagWriter', 'BagError', 'BagMessage', 'BagReader', 'BagWriter',
    'DEFAULT_CHUNK_SIZE', 'METADATA_FILE', 'METADATA_VERSION', 'QOS_KEYS', 'RecoverReport',
    'RecoveryInfo', 'TopicInfo',
    'message_definition', 'metadata_mismatches', 'metadata_yaml', 'normalize_qos', 'orig_dir',
    'qos_profiles_yaml', 'read_metadata', 'recover', 'rihs01_hash', 'type_description_hash',
    'bag_writer', 'yaml_dump',
]
