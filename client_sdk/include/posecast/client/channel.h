// The gRPC channel every posecast.v1 client uses (the SDK's Client, the sensor agent's uplink):
// TLS or plaintext from TlsOptions, reconnect backoff capped at 1 s so that a restarted server is
// found again within about a second (gRPC's default grows to 2 min; callers pace their stream
// retries on top with their own jittered backoff), keepalives, 16 MiB receive limit.
// Unlike client.h this header needs gRPC: it is for programs that speak the proto directly.
#ifndef POSECAST_CLIENT_CHANNEL_H_
#define POSECAST_CLIENT_CHANNEL_H_

#include <grpcpp/channel.h>

#include <memory>
#include <string>

#include "posecast/client/client.h"

namespace posecast::client {

// `dedicated_connection`: a subchannel of its own rather than one shared with other channels
// to the same server (the load tool's publishers and subscribers).
std::shared_ptr<grpc::Channel> CreatePosecastChannel(const std::string& server,
                                                     const TlsOptions& tls,
                                                     bool dedicated_connection = false);

}  // namespace posecast::client

#endif  // POSECAST_CLIENT_CHANNEL_H_
