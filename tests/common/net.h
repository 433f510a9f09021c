// Loopback ports for programs that cannot pick their own (Prometheus); posecast's programs take
// port 0 and write the port they got (--port-file, WaitForPortFile in tests/common/process.h).
#ifndef POSECAST_TESTS_COMMON_NET_H_
#define POSECAST_TESTS_COMMON_NET_H_

namespace posecast::testing {

// A TCP port on 127.0.0.1 that was free a moment ago (bound to port 0, read, closed); -1 when
// no socket could be bound. Another process may take it before the caller binds it: retry.
int FreeLoopbackPort();

}  // namespace posecast::testing

#endif  // POSECAST_TESTS_COMMON_NET_H_
