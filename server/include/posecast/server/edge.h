// A fan-out edge of a posecast cluster (posecast-server --role edge, docs/scale-out.md): the read
// side of posecast.v1 — Subscribe, ListActors, GetActor, GetSkeleton, WatchStats — for every
// actor of the cluster, served from NATS. It loads no database and synthesises nothing.
//
//   Subscribe    one NATS subscription per actor (NAME.posecast.v1.poses.ACTOR), opened with
//                its first local subscriber and closed after its last, shared by all of them:
//                each pose is copied once from NATS into the shared encoding and written to
//                every local subscriber with its own suffix, through the server's bounded
//                per-subscriber queues (the same reactor, subscribe_reactor.h). When an actor's
//                owner changes (a failover), the first pose of the new owner reaches every
//                subscriber with status.restarted set; a stream never ends because of it.
//   ListActors / GetActor   the owners' announcements (ActorInfo as the owner has it), with
//                subscribers summed over the owner and every edge.
//   GetSkeleton  the skeletons the owners keep in the NAME-skeletons bucket.
//   WatchStats   the edge's own figures (poses in from NATS, out to subscribers, latencies).
// Every other RPC is UNIMPLEMENTED, naming what serves it. Tokens are checked as by the server
// (--tokens, the same Authorizer). Thread-safe.
#ifndef POSECAST_SERVER_EDGE_H_
#define POSECAST_SERVER_EDGE_H_

#include "posecast/server/options.h"

namespace posecast::server {

// Runs the edge until SIGINT or SIGTERM (SIGHUP reloads --tokens), with the listeners, tokens,
// TLS, queue sizes and cluster of `options` (options.cluster.enabled() is required). Returns the
// process exit code: 0 after a clean drain, 1 when the options, the tokens, TLS, NATS (e.g.
// refused credentials) or a port cannot be used.
int RunEdge(const ServerOptions& options);

}  // namespace posecast::server

#endif  // POSECAST_SERVER_EDGE_H_
