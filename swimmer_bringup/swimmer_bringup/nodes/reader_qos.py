"""rclpy QoS to and from view.topic_watch's values: publishers' offers in, reader QoS out."""

from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rclpy.topic_endpoint_info import TopicEndpointInfo

from swimmer_bringup.view.topic_watch import Offer, ReaderQos


def offers(publishers: list[TopicEndpointInfo]) -> list[Offer]:
    """What each publisher offers."""
    return [
        Offer(
            info.qos_profile.durability == DurabilityPolicy.TRANSIENT_LOCAL,
            info.qos_profile.depth,
            info.qos_profile.reliability == ReliabilityPolicy.BEST_EFFORT,
        )
        for info in publishers
    ]


def qos_profile(qos: ReaderQos) -> QoSProfile:
    """The rclpy profile of a reader QoS (keep-last)."""
    return QoSProfile(
        history=HistoryPolicy.KEEP_LAST,
        depth=qos.depth,
        reliability=ReliabilityPolicy.BEST_EFFORT
        if qos.best_effort
        else ReliabilityPolicy.RELIABLE,
        durability=(
            DurabilityPolicy.TRANSIENT_LOCAL if qos.transient_local else DurabilityPolicy.VOLATILE
        ),
    )
