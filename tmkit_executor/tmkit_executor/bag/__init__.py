"""rosbag2 bags without ROS: writing, recording, reading, inspecting, recovering, and back to plans.

Bags are standard rosbag2 directories (``metadata.yaml`` plus one ``.mcap`` or
``.db3`` file, format version 9 as in ROS 2 Jazzy) written with :mod:`rosbags`;
messages are stored as the CDR bytes they came off the wire as.  Every topic carries
its complete message definition, type hash and the QoS offered by its publishers.

=================  ============================================================
``definitions``    ``.msg`` texts, ``ros2msg`` definitions, type hashes
``qos``            QoS profiles as rosbag2 stores them
``metadata``       ``metadata.yaml``; the mark of a bag still being written
``writer``         :class:`BagWriter` (crash-safe flushes)
``recorder``       :class:`BagRecorder` (queue + writer thread)
``reader``         :func:`read_messages`, :func:`read_decoded` (rosbags typestore)
``info``           :func:`bag_info`
``recover``        :func:`recover_bag` (with ``mcapscan`` for cut MCAP files)
``execution``      :func:`read_execution`: joint states and op events of a run
``toplan``         :func:`bag_to_plan`: the plan a recorded run carried out
=================  ============================================================
"""

from .definitions import MessageDefinitions
from .errors import BagError
from .execution import ACTION_FAILED, ACTION_FINISHED, ACTION_STARTED, Event, Execution, JointSamples, read_execution
from .info import BagInfo, TopicInfo, bag_info
from .metadata import BAG_VERSION, PUBLISHERS_KEY, STORAGES, is_incomplete
from .qos import make_qos, qos_summary
from .reader import RecordedMessage, read_decoded, read_messages
from .recorder import BagRecorder, RecordingSummary
from .recover import RecoveryReport, recover_bag
from .toplan import DEFAULT_TOLERANCE, bag_to_plan, build_plan, joint_runs, moving_joints, segment_deviation, simplify
from .writer import BagWriter, TopicSpec

__all__ = [
    "ACTION_FAILED",
    "ACTION_FINISHED",
    "ACTION_STARTED",
    "BAG_VERSION",
    "DEFAULT_TOLERANCE",
    "PUBLISHERS_KEY",
    "STORAGES",
    "BagError",
    "BagInfo",
    "BagRecorder",
    "BagWriter",
    "Event",
    "Execution",
    "JointSamples",
    "MessageDefinitions",
    "RecordedMessage",
    "RecordingSummary",
    "RecoveryReport",
    "TopicInfo",
    "TopicSpec",
    "bag_info",
    "bag_to_plan",
    "build_plan",
    "is_incomplete",
    "joint_runs",
    "make_qos",
    "moving_joints",
    "qos_summary",
    "read_decoded",
    "read_execution",
    "read_messages",
    "recover_bag",
    "segment_deviation",
    "simplify",
]
