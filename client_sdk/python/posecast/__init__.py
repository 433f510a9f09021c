"""posecast: a Python client of posecast-server (proto/posecast/v1/posecast.proto).

    import posecast
    with posecast.Client("127.0.0.1:50051") as client:
        print(client.health())                     # "SERVING"
        for pose in client.subscribe("alice"):     # reconnects are the caller's (see subscribe)
            print(pose.sequence, pose.latency_s, pose["lfemur.rx"])

Units and frames are the wire protocol's: metres, radians, world frame right-handed Y up,
quaternions (w, x, y, z), timestamps in nanoseconds since the Unix epoch (CLOCK_REALTIME).

The message and stub modules (posecast.v1.posecast_pb2, posecast_pb2_grpc) are generated from
proto/ by the build (Debian's protoc and grpc_python_plugin) next to this package in
build/client_sdk/python/; put that folder on PYTHONPATH. Runs on Debian's python3-grpcio and
python3-protobuf; numpy, when installed, gives Pose.dof_values as a numpy array.
"""

from posecast.client import (  # noqa: F401
    ActorInfo,
    Client,
    Error,
    Pose,
    PublishResult,
    SensorFrame,
    SiteReading,
    Skeleton,
    StageTimes,
    TakeInfo,
    SITES,
)

__all__ = [
    "ActorInfo",
    "Client",
    "Error",
    "Pose",
    "PublishResult",
    "SensorFrame",
    "SiteReading",
    "Skeleton",
    "StageTimes",
    "TakeInfo",
    "SITES",
]
