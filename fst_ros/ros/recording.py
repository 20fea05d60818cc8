"""The predictor node's recording of its inputs and outputs (rosbag2 MCAP), as a mixin of
:class:`fst_ros.ros.predictor.PredictorNode` (which holds ``self.bag``, ``self.p``,
``self.topics`` and ``self.input_qos``)."""
from __future__ import annotations

from fst_ros.msgs import topics
from fst_ros.msgs.topics import TOPICS, as_offered

#: inputs and predictions reach the disk within ~1 s (the writer's default wait); /diagnostics
#: may wait 10 s, so an idle node (only /diagnostics, at 1 Hz) writes one chunk per 10 s
DIAGNOSTICS_FLUSH_PERIOD_S = 10.0


class RecordingMixin:
    """Open the bag, add topics with their publishers' offered QoS, write messages."""

    def _open_bag(self):
        """Open the recording; the outputs are added now, each input at its first message.

        As rosbag2 records, each topic stores the QoS its publishers offer as the ROS graph
        reports them (``history: unknown``, ``depth: 0``, infinite durations for a default
        publisher) and their type hash (``RIHS01_...``):

        * outputs (``contact_force``, ``rail_displacement``, ``/diagnostics``; with a train
          also every ``wheelset_<j>/contact_force`` and ``wheelset_<j>/rail_displacement``;
          with ``invert.enabled`` ``invert/slab_forces``, ``invert/total_force`` and
          ``invert/slab_forces_relative``):
          this node's
          own publishers, added at open (the graph lists a local publisher at once; should it
          not, the graph's form of the QoS the node publishes with,
          ``as_offered(OUTPUT_QOS)`` of :mod:`fst_ros.msgs.topics`);
        * inputs: every publisher of the topic's type the graph lists when the first message
          is recorded (:meth:`_add_input_topic`), so an input that never delivers a message
          is not in the bag.  If the graph does not list any publisher yet at that first
          message, the topic gets the node's own subscription QoS instead (the only profile
          known to be compatible with the unseen publisher, overrides applied) and a warning
          is logged.

        The type hash is the publishers' (the first valid one), else that of the installed
        type description (:func:`fst_ros.bag.type_description_hash`).
        """
        from fst_ros.bag import BagWriter
        self.bag = BagWriter(self.p['record_bag'])
        self._bag_inputs = set()                  # input topics added to the bag so far
        outputs = ['force', 'displacement', 'diagnostics']
        outputs += [key for key in self.topics if key.startswith(('wheelset_', 'invert/'))]
        for key in outputs:
            topic = self.topics[key]
            profiles, type_hash = self._offered(topic, own=True)
            self.bag.add_topic(self.resolve_topic_name(topic.name), topic.type,
                               profiles or as_offered(topics.OUTPUT_QOS), type_hash,
                               flush_period_s=(DIAGNOSTICS_FLUSH_PERIOD_S
                                               if key == 'diagnostics' else None))
        self.get_logger().info(f'recording to {self.p["record_bag"]}')

    def _offered(self, topic, own=False):
        """(QoS profiles, type hash) of the publishers of ``topic`` (a :class:`Topic`) that
        the graph lists now (only this node's if ``own``); the hash falls back to the
        installed type description's."""
        from fst_ros.bag import type_description_hash
        me = (self.get_name(), self.get_namespace())
        infos = [i for i in self.get_publishers_info_by_topic(topic.name)
                 if i.topic_type == topic.type
                 and (not own or (i.node_name, i.node_namespace) == me)]
        hashes = [str(i.topic_type_hash) for i in infos]
        type_hash = next((h for h in hashes if h.startswith('RIHS01_')),
                         type_description_hash(topic.type))
        return [i.qos_profile for i in infos], type_hash

    def _add_input_topic(self, key, name):
        """Add input topic ``key`` (resolved ``name``) to the bag before its first message."""
        profiles, type_hash = self._offered(TOPICS[key])
        if not profiles:
            profiles = self.input_qos[key]
            self.get_logger().warning(f'recording {name}: the graph lists no publisher yet; '
                                      'storing the subscription QoS as its offered QoS')
        self.bag.add_topic(name, TOPICS[key].type, profiles, type_hash)
        self._bag_inputs.add(key)

    def _record(self, key, data, log_time, publish_time=None):
        if self.bag is None or log_time == 0:     # sim time before the first /clock: drop
            return
        name = self.resolve_topic_name(self.topics[key].name)
        if self.topics[key].direction == 'in' and key not in self._bag_inputs:
            self._add_input_topic(key, name)
        self.bag.write(name, data, log_time, publish_time if publish_time else log_time)

