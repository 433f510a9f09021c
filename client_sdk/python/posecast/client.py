"""The posecast client: health, actors, skeletons, subscribe, publish, takes.

Every call raises posecast.Error (carrying the gRPC status code's name and the server's message,
prefixed with the call) when the server refuses or cannot be reached. One Client holds one
gRPC channel; it may be used from several threads (grpcio's channels are thread-safe), a
subscription's iterator from one thread at a time.
"""

import dataclasses
import os
import time
from typing import Iterable, Iterator, List, Optional, Sequence, Tuple

import grpc

from posecast._health import health_pb2
from posecast.v1 import posecast_pb2 as pb
from posecast.v1 import posecast_pb2_grpc as pb_grpc

try:  # numpy is optional: Pose.dof_values is a numpy array when it is installed
    import numpy as _np
except ImportError:  # pragma: no cover - exercised on machines without numpy
    _np = None

# SensorFrame.sites order (proto SensorSite HEAD … RIGHT_ANKLE).
SITES = ("head", "torso", "left_hand", "right_hand", "left_ankle", "right_ankle")


class Error(Exception):
    """A refused or failed call: `code` is the gRPC status code's name (e.g. "NOT_FOUND")."""

    def __init__(self, call: str, code: str, details: str):
        super().__init__("%s: %s: %s" % (call, code, details))
        self.call = call
        self.code = code
        self.details = details


def _error(call: str, e: grpc.RpcError) -> Error:
    return Error(call, e.code().name, e.details() or "")


def _now_ns() -> int:
    return time.time_ns()


@dataclasses.dataclass(frozen=True)
class StageTimes:
    """A pose's stage stamps (ns since the Unix epoch; DESIGN.md §3)."""

    capture_ns: int
    received_ns: int
    dequeued_ns: int
    solved_ns: int
    sent_ns: int
    client_received_ns: int  # stamped by this package when the pose was read


@dataclasses.dataclass
class Pose:
    """One synthesised pose. dof_values follows dof_names (GetSkeleton's DOF order)."""

    actor: str
    sequence: int
    dof_names: Tuple[str, ...]
    dof_values: object  # numpy.ndarray (float64) with numpy, else a list of floats
    root_translation_m: Tuple[float, float, float]
    root_rotation: Tuple[float, float, float, float]  # (w, x, y, z)
    times: StageTimes
    sites_valid: int
    sites_missing: int
    prior_only: bool
    cold_start: bool
    solver_iterations: int
    solver_final_cost: float
    solver_converged: bool
    synth_total_s: float
    missed: int  # poses this subscription lost since its previous pose
    delivered_total: int
    missed_total: int

    @property
    def latency_s(self) -> float:
        """Capture → received by this client, seconds (meaningful when the clocks agree)."""
        return (self.times.client_received_ns - self.times.capture_ns) * 1e-9

    def __getitem__(self, dof_name: str) -> float:
        """The value of one DOF by name, e.g. pose["lfemur.rx"]."""
        try:
            index = self.dof_names.index(dof_name)
        except ValueError:
            raise KeyError("%r is not a DOF of %s's skeleton" % (dof_name, self.actor)) from None
        return float(self.dof_values[index])


@dataclasses.dataclass(frozen=True)
class Skeleton:
    name: str
    actor: str  # empty for the database's reference skeleton
    joint_names: Tuple[str, ...]
    parents: Tuple[int, ...]  # -1 for the root
    dof_names: Tuple[str, ...]
    rest_pose: Tuple[float, ...]
    calibrated: bool


@dataclasses.dataclass(frozen=True)
class ActorInfo:
    name: str
    publishers: int
    subscribers: int
    frames_received: int
    frames_rejected: int
    frames_synthesized: int
    last_sequence: int
    calibrated: bool
    skeleton_name: str
    num_dofs: int
    recording_take: str


@dataclasses.dataclass(frozen=True)
class TakeInfo:
    take: str
    actor: str
    state: str  # "recording", "complete", "interrupted"
    frames: int
    frame_time_s: float
    files: Tuple[Tuple[str, int], ...]  # (name, bytes)


@dataclasses.dataclass
class SiteReading:
    """One sensor site: world position (m) and orientation (w, x, y, z); None when invalid."""

    position_m: Optional[Sequence[float]] = None
    orientation: Optional[Sequence[float]] = None


@dataclasses.dataclass
class SensorFrame:
    """Six readings in SITES order; t_capture_ns 0 lets the server stamp its receive time."""

    sites: Sequence[SiteReading]
    t_capture_ns: int = 0


@dataclasses.dataclass
class PublishResult:
    sent: int = 0
    accepted: int = 0
    rejected: int = 0
    rejects: List[Tuple[int, str, str]] = dataclasses.field(default_factory=list)  # seq, reason, message


def _actor_info(a) -> ActorInfo:
    return ActorInfo(a.name, a.publishers, a.subscribers, a.frames_received, a.frames_rejected,
                     a.frames_synthesized, a.last_sequence, a.calibrated, a.skeleton_name,
                     a.num_dofs, a.recording_take)


def _take_info(t) -> TakeInfo:
    state = pb.TakeState.Name(t.state).replace("TAKE_", "").lower()
    return TakeInfo(t.take, t.actor, state, t.frames, t.frame_time_s,
                    tuple((f.name, f.bytes) for f in t.files))


def _sensor_frame(actor: str, sequence: int, frame: SensorFrame) -> "pb.SensorFrame":
    if len(frame.sites) != len(SITES):
        raise ValueError("frame %d: expected %d site readings (%s), got %d" %
                         (sequence, len(SITES), ", ".join(SITES), len(frame.sites)))
    out = pb.SensorFrame(actor=actor, sequence=sequence, t_capture_ns=frame.t_capture_ns)
    for reading in frame.sites:
        site = out.sites.add()
        if reading.position_m is not None:
            x, y, z = reading.position_m
            site.position_m.x, site.position_m.y, site.position_m.z = x, y, z
            site.position_valid = True
        if reading.orientation is not None:
            w, x, y, z = reading.orientation
            site.orientation.w, site.orientation.x = w, x
            site.orientation.y, site.orientation.z = y, z
            site.orientation_valid = True
    return out


class Client:
    """A connection to one posecast-server.

    server: "host:port". token: a bearer token (viewer, publish or admin), or token_file: a file
    whose first line is one. root_ca_pem (bytes) connects with TLS verified by those roots
    (tls=True: the system's). timeout_s bounds every unary call.
    """

    def __init__(self, server: str, token: Optional[str] = None, token_file: Optional[str] = None,
                 tls: bool = False, root_ca_pem: Optional[bytes] = None, timeout_s: float = 5.0):
        if not server:
            raise ValueError("server: expected HOST:PORT, got an empty string")
        if token and token_file:
            raise ValueError("give token or token_file, not both")
        if token_file:
            with open(token_file) as f:
                token = f.readline().strip()
            if not token:
                raise ValueError("%s: the first line holds no token" % token_file)
        self._metadata = (("authorization", "Bearer " + token),) if token else ()
        self._timeout_s = timeout_s
        if tls or root_ca_pem:
            self._channel = grpc.secure_channel(server, grpc.ssl_channel_credentials(root_ca_pem))
        else:
            self._channel = grpc.insecure_channel(server)
        self._stub = pb_grpc.PoseCastStub(self._channel)
        self._health_check = self._channel.unary_unary(
            "/grpc.health.v1.Health/Check",
            request_serializer=health_pb2.HealthCheckRequest.SerializeToString,
            response_deserializer=health_pb2.HealthCheckResponse.FromString)
        self._skeletons = {}

    def close(self) -> None:
        self._channel.close()

    def __enter__(self) -> "Client":
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def _call(self, name: str, method, request):
        try:
            return method(request, timeout=self._timeout_s, metadata=self._metadata)
        except grpc.RpcError as e:
            raise _error(name, e) from None

    # ---- health and actors ----

    def health(self, service: str = "") -> str:
        """The health service's status name: "SERVING" once the database is loaded."""
        reply = self._call("Health.Check", self._health_check,
                           health_pb2.HealthCheckRequest(service=service))
        return health_pb2.HealthCheckResponse.ServingStatus.Name(reply.status)

    def actors(self) -> List[ActorInfo]:
        reply = self._call("ListActors", self._stub.ListActors, pb.ListActorsRequest())
        return [_actor_info(a) for a in reply.actors]

    def actor(self, name: str) -> ActorInfo:
        return _actor_info(self._call("GetActor", self._stub.GetActor,
                                      pb.GetActorRequest(actor=name)))

    def create_actor(self, name: str) -> ActorInfo:
        return _actor_info(self._call("CreateActor", self._stub.CreateActor,
                                      pb.CreateActorRequest(actor=name)))

    def skeleton(self, actor: str = "") -> Skeleton:
        """The actor's skeleton (empty actor: the database's reference skeleton)."""
        s = self._call("GetSkeleton", self._stub.GetSkeleton, pb.GetSkeletonRequest(actor=actor))
        return Skeleton(s.name, s.actor, tuple(j.name for j in s.joints),
                        tuple(j.parent for j in s.joints), tuple(d.name for d in s.dofs),
                        tuple(s.rest_pose), s.calibration.calibrated)

    # ---- poses ----

    def subscribe(self, actor: str, wait_for_actor: bool = True, queue_size: int = 0,
                  max_poses: Optional[int] = None) -> Iterator[Pose]:
        """Yields the actor's poses as they arrive, with DOF names from GetSkeleton.

        Ends after max_poses poses, when the server ends the stream (OK), or raises Error (the
        stream's status). A broken stream is not retried: call subscribe again (the C++ SDK
        reconnects by itself; this package leaves the policy to the script).
        """
        skeleton = self.skeleton(actor) if not wait_for_actor else None
        request = pb.SubscribeRequest(actor=actor, wait_for_actor=wait_for_actor,
                                      queue_size=queue_size)
        try:
            stream = self._stub.Subscribe(request, metadata=self._metadata)
        except grpc.RpcError as e:
            raise _error("Subscribe", e) from None
        count = 0
        try:
            for frame in stream:
                received_ns = _now_ns()
                if skeleton is None or len(skeleton.dof_names) != len(frame.dof_values):
                    # Waiting for a new actor, or its calibration changed the skeleton.
                    skeleton = self.skeleton(actor)
                yield self._pose(frame, skeleton.dof_names, received_ns)
                count += 1
                if max_poses is not None and count >= max_poses:
                    break
        except grpc.RpcError as e:
            raise _error("Subscribe", e) from None
        finally:
            stream.cancel()

    @staticmethod
    def _pose(frame, dof_names: Tuple[str, ...], received_ns: int) -> Pose:
        t = frame.timestamps
        s = frame.status
        values = _np.array(frame.dof_values, dtype=_np.float64) if _np else list(frame.dof_values)
        r = frame.root
        return Pose(
            actor=frame.actor, sequence=frame.sequence, dof_names=dof_names, dof_values=values,
            root_translation_m=(r.translation_m.x, r.translation_m.y, r.translation_m.z),
            root_rotation=(r.rotation.w, r.rotation.x, r.rotation.y, r.rotation.z),
            times=StageTimes(t.capture_ns, t.received_ns, t.dequeued_ns, t.solved_ns, t.sent_ns,
                             received_ns),
            sites_valid=s.sites_valid, sites_missing=s.sites_missing, prior_only=s.prior_only,
            cold_start=s.cold_start, solver_iterations=s.solver.iterations,
            solver_final_cost=s.solver.final_cost, solver_converged=s.solver.converged,
            synth_total_s=s.synth_total_s, missed=frame.missed,
            delivered_total=frame.delivered_total, missed_total=frame.missed_total)

    def publish(self, actor: str, frames: Iterable[SensorFrame], first_sequence: int = 1,
                rate_hz: Optional[float] = None) -> PublishResult:
        """Publishes `frames` for `actor` on one Publish stream (sequence numbers from
        first_sequence), optionally paced at rate_hz, and returns once every ack arrived."""
        result = PublishResult()
        bad_frame = []  # a ValueError raised while iterating (grpcio would hide it)

        def requests():
            start = time.monotonic()
            for i, frame in enumerate(frames):
                try:
                    message = _sensor_frame(actor, first_sequence + i, frame)
                except ValueError as e:
                    bad_frame.append(e)
                    return  # half-closes the stream: the frames sent so far are acked
                if rate_hz:
                    delay = start + i / rate_hz - time.monotonic()
                    if delay > 0:
                        time.sleep(delay)
                result.sent += 1
                yield message

        try:
            for ack in self._stub.Publish(requests(), metadata=self._metadata):
                if ack.accepted:
                    result.accepted += 1
                else:
                    result.rejected += 1
                    result.rejects.append(
                        (ack.sequence, pb.RejectReason.Name(ack.reason), ack.message))
        except grpc.RpcError as e:
            raise _error("Publish", e) from None
        if bad_frame:
            raise bad_frame[0]
        return result

    # ---- takes ----

    def takes(self, actor: str = "") -> List[TakeInfo]:
        reply = self._call("ListTakes", self._stub.ListTakes, pb.ListTakesRequest(actor=actor))
        return [_take_info(t) for t in reply.takes]

    def start_take(self, actor: str, name: str = "") -> TakeInfo:
        return _take_info(self._call("StartTake", self._stub.StartTake,
                                     pb.StartTakeRequest(actor=actor, name=name)))

    def stop_take(self, take: str) -> TakeInfo:
        return _take_info(self._call("StopTake", self._stub.StopTake,
                                     pb.StopTakeRequest(take=take)))

    def download_take(self, take: str, file: str, path: str) -> int:
        """Writes one file of an ended take to `path` (through PATH.part, renamed when
        complete) and returns its size in bytes."""
        part = path + ".part"
        received = 0
        total = None
        try:
            with open(part, "wb") as out:
                for chunk in self._stub.DownloadTake(pb.DownloadTakeRequest(take=take, file=file),
                                                     metadata=self._metadata):
                    if chunk.offset != received:
                        raise Error("DownloadTake", "DATA_LOSS", "%s/%s: chunk at %d, expected %d"
                                    % (take, file, chunk.offset, received))
                    out.write(chunk.data)
                    received += len(chunk.data)
                    total = chunk.total_bytes
        except grpc.RpcError as e:
            raise _error("DownloadTake", e) from None
        if total is not None and received != total:
            raise Error("DownloadTake", "DATA_LOSS",
                        "%s/%s: %d of %d bytes" % (take, file, received, total))
        os.replace(part, path)
        return received
