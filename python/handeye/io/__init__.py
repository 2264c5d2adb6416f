"""Readers and writers of pose files, and exports of the answer. Units and quaternion orders are
always explicit. Every text reader goes through textfile.py (size, encoding and nesting limits,
docs/file_formats.md "Limits and encodings"); quaternions become matrices in quaternions.py only."""

from .export import FORMATS as EXPORT_FORMATS
from .export import export, export_text, rpy_from_matrix, transform_record
from .kinhec import KinhecSequence, kinhec_sequence_ids, read_kinhec_sequence
from .poses import PoseData, load_poses, read_csv_poses, read_json_poses, read_moveit_samples, read_yaml_poses
from .rosbag import read_bag_poses
from .timesync import StampedPoses, estimate_time_offset, interpolate, pair_by_time, read_stamped_poses

__all__ = [
    "PoseData",
    "load_poses",
    "read_json_poses",
    "read_yaml_poses",
    "read_csv_poses",
    "read_moveit_samples",
    "KinhecSequence",
    "read_kinhec_sequence",
    "kinhec_sequence_ids",
    "EXPORT_FORMATS",
    "export",
    "export_text",
    "rpy_from_matrix",
    "transform_record",
    "StampedPoses",
    "read_stamped_poses",
    "interpolate",
    "pair_by_time",
    "estimate_time_offset",
    "read_bag_poses",
]
