// Loopback ports for programs that cannot pick their own (Prometheus, nats-server, the bridge's
// outputs); posecast's programs take
// port 0 and write the port they got (--port-file, WaitForPortFile in tests/common/process.h).
#ifndef POSECAST_TESTS_COMMON_NET_H_
#define POSECAST_TESTS_COMMON_NET_H_

#include <sys/socket.h>

namespace posecast::testing {

// A port on 127.0.0.1 that was free a moment ago (bound to port 0, read, closed) for sockets of
// `type` (SOCK_STREAM: TCP, SOCK_DGRAM: UDP); -1 when no socket could be bound. Another process
// may take it before the caller binds it: retry.
int FreeLoopbackPort(int type = SOCK_STREAM);

}  // namespace posecast::testing

#endif  // POSECAST_TESTS_COMMON_NET_H_
