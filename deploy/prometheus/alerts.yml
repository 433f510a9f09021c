# Alerting rules for posecast-server (docs/operations.md#monitor). Check with:
#   promtool check rules alerts.yml
#
# Windows assume the 5 s scrape interval of prometheus.yml. The server exports every counter
# (and every reject reason) from start-up, so rate() is defined as soon as two scrapes exist.
#
# Latency budget: DESIGN.md §5 holds the service to p99 <= 20 ms end to end (capture on the
# agent -> write to the subscriber) for 16 actors x 16 subscribers at 40 Hz on a 2-core machine,
# and p99 <= 5 ms for one actor on loopback. 20 ms (one IS-900 frame at 50 Hz; 0.8 of a 40 Hz
# frame period) is the page-worthy budget; 0.02 is a histogram bucket bound, so the estimate is
# exact at the threshold.
groups:
  - name: posecast
    rules:
      - alert: PosecastEndToEndLatencyP99High
        expr: |
          histogram_quantile(0.99,
            sum by (job, instance, le) (rate(posecast_end_to_end_seconds_bucket[1m])))
          > 0.020
        for: 5m
        labels:
          severity: warning
        annotations:
          summary: "posecast p99 end-to-end latency {{ $value | humanizeDuration }} on {{ $labels.instance }} (budget 20ms)"
          description: >-
            Capture-to-subscriber p99 over the last minute is above the 20 ms budget for 5 minutes.
            The per-stage panels of the posecast dashboard show where the time goes: queue_wait
            (add --workers or cores), solve (database size), fanout (slow subscribers), ingest
            (network or agent clock offset; end-to-end uses the agent's clock for capture).

      - alert: PosecastFramesRejected
        expr: sum by (job, instance, reason) (rate(posecast_rejects_total[1m])) > 0
        for: 1m
        labels:
          severity: warning
        annotations:
          summary: "posecast rejects {{ $labels.reason }} frames or calls on {{ $labels.instance }} ({{ $value | humanize }}/s)"
          description: >-
            Frames refused in the PublishAck (non_finite, wrong_site_count, non_unit_quaternion,
            stale_sequence, duplicate_sequence, unknown_actor, invalid_actor_name, too_many_actors,
            not_ready) or calls refused with a status (oversized, unauthenticated,
            permission_denied) for a minute. docs/service.md lists what each reason means.

      - alert: PosecastFramesDropped
        expr: sum by (job, instance) (rate(posecast_frames_dropped_total[1m])) > 0
        for: 5m
        labels:
          severity: warning
        annotations:
          summary: "posecast drops {{ $value | humanize }} input frames/s before synthesis on {{ $labels.instance }}"
          description: >-
            Sensor frames were superseded in their actor's full input queue before a worker took
            them (newest frame wins) for 5 minutes: synthesis is falling behind the input rate. Add
            --workers / cores or spread actors over more servers (docs/operations.md#size).

      - alert: PosecastSubscriberFramesMissed
        expr: sum by (job, instance) (rate(posecast_frames_missed_total[1m])) > 0
        for: 5m
        labels:
          severity: warning
        annotations:
          summary: "posecast subscribers miss {{ $value | humanize }} poses/s on {{ $labels.instance }}"
          description: >-
            Poses were discarded from full subscriber queues for 5 minutes: at least one
            subscriber (or its network) does not keep up. Other subscribers are not affected.

      - alert: PosecastSolveFailures
        expr: sum by (job, instance) (rate(posecast_solve_failures_total[1m])) > 0
        for: 2m
        labels:
          severity: warning
        annotations:
          summary: "posecast synthesis fails {{ $value | humanize }} frames/s on {{ $labels.instance }}"
          description: The synthesiser could not process frames for 2 minutes; see the server log.

      # Not a rate: restore errors happen at start-up, before the first scrape, and the actors
      # concerned stay uncalibrated for the life of the process.
      - alert: PosecastCalibrationStateErrors
        expr: sum by (job, instance) (posecast_calibration_state_errors_total) > 0
        labels:
          severity: warning
        annotations:
          summary: "posecast on {{ $labels.instance }} could not restore or save {{ $value | humanize }} actor calibration file(s)"
          description: >-
            A calibration file in --state-dir could not be restored at start-up, or an applied
            calibration could not be written there: those actors synthesise on the uncalibrated
            body (now, or after the next restart). The server log names each file and the reason
            ("calibration not restored" or "not saved to the state directory"); fix or recalibrate,
            then restart the server.

      # A take (--takes-dir) lost poses in the last 5 minutes: its writer fell more than 4096
      # poses behind, or a write failed and the take was cut short.
      - alert: PosecastTakeLosingPoses
        expr: |
          sum by (job, instance) (increase(posecast_take_poses_dropped_total[5m])) > 0
          or sum by (job, instance) (increase(posecast_take_sensor_frames_dropped_total[5m])) > 0
          or sum by (job, instance) (increase(posecast_take_write_errors_total[5m])) > 0
        labels:
          severity: critical
        annotations:
          summary: "posecast on {{ $labels.instance }} is losing poses from the takes it records"
          description: >-
            A take being recorded under --takes-dir dropped poses or sensor frames (its writer
            fell behind) or was cut short by a failed write: the disk is too slow or full. The
            take's take.json counts what was dropped and says why it ended; free or move the
            takes (posecast-takes download, then delete) and record it again.

      # The tokens file was changed and SIGHUP sent, but the new file did not load: the old tokens
      # (including any being revoked) stay in force until a reload succeeds.
      - alert: PosecastTokensStale
        expr: max by (job, instance) (posecast_tokens_stale) == 1
        labels:
          severity: warning
        annotations:
          summary: "posecast on {{ $labels.instance }} could not reload its tokens file"
          description: >-
            The last SIGHUP reload of --tokens failed, so the tokens in force are the previous
            file's: revoked tokens still work and new ones do not. The server log says which line
            is wrong ("tokens not reloaded: FILE:LINE: …"); fix the file and send SIGHUP again.

      # Per actor: the actor has a connected publisher (a Publish stream that has sent it at
      # least one frame and is still open) but no frame was accepted for it in 30 s, for 30 s.
      # Other actors on the same server may be fine. The series are bounded by --max-actors.
      - alert: PosecastInputStalled
        expr: |
          posecast_actor_publishers > 0
          and on (job, instance, actor)
          rate(posecast_actor_frames_in_total[30s]) == 0
        for: 30s
        labels:
          severity: critical
        annotations:
          summary: "posecast actor {{ $labels.actor }} receives no sensor frames on {{ $labels.instance }} although its publisher is connected"
          description: >-
            The actor's Publish stream is open but no frame was accepted for it for a minute: its
            agent's trackers stopped delivering (the agent logs each lost tracker link and keeps
            opening it again: check the cable, adapter and tracker power), the agent hangs, or every
            frame is rejected (posecast_actor_frames_rejected_total; PosecastFramesRejected).

      - alert: PosecastActorWithoutPublisher
        expr: posecast_actor_publishers == 0
        for: 2m
        labels:
          severity: warning
        annotations:
          summary: "posecast actor {{ $labels.actor }} on {{ $labels.instance }} has no publisher"
          description: >-
            The actor's agent disconnected (or never started) 2 minutes ago: its subscribers get
            no new poses. This clears when the agent reconnects, or when an actor that is gone
            for good is deleted (posecast-actors delete NAME --export NAME.json).

      # The registry is nearly full: at --max-actors, a first frame under a new name, CreateActor
      # and Subscribe with wait_for_actor are refused (TOO_MANY_ACTORS).
      - alert: PosecastActorsNearLimit
        expr: posecast_actors >= 0.9 * posecast_max_actors
        for: 5m
        labels:
          severity: warning
        annotations:
          summary: "posecast on {{ $labels.instance }} holds {{ $value }} actors, at least 90 % of its --max-actors"
          description: >-
            New actors are refused with TOO_MANY_ACTORS once the limit is reached. List them with
            posecast-actors list and delete those gone for good (posecast-actors delete NAME
            --export NAME.json keeps a calibration), or raise --max-actors.

      - alert: PosecastNotReady
        expr: posecast_ready == 0
        for: 2m
        labels:
          severity: critical
        annotations:
          summary: "posecast on {{ $labels.instance }} is not ready (health NOT_SERVING)"
          description: >-
            posecast_ready has been 0 for 2 minutes: the server has not finished loading its
            database and synthesis model (loading takes seconds; check the log for a database
            or memory problem), or its SIGTERM drain is stuck (a drain lasts at most
            --shutdown-grace-ms). It rejects frames with NOT_READY meanwhile.

      - alert: PosecastDown
        expr: up{job=~"posecast.*"} == 0
        for: 1m
        labels:
          severity: critical
        annotations:
          summary: "posecast metrics endpoint {{ $labels.instance }} is unreachable"
          description: Prometheus could not scrape /metrics for a minute; the server is down or its --metrics-listen address is wrong.

      # The cluster (docs/scale-out.md). A server without --nats exports these families as zero
      # (posecast_cluster_enabled 0), so they stay quiet on a single server.
      - alert: PosecastClusterLeaseChurn
        expr: |
          sum by (job, instance) (increase(posecast_cluster_lease_gains_total[10m]))
            > 3 * clamp_min(sum by (job, instance) (posecast_cluster_leases_held), 1)
        for: 5m
        labels:
          severity: warning
        annotations:
          summary: "posecast on {{ $labels.instance }} claimed {{ $value | humanize }} actor leases in 10 minutes"
          description: >-
            The server gained more than three leases per actor it holds within 10 minutes: actors
            move back and forth between servers. A failover claims each actor once; repeated claims
            mean an owner that keeps losing NATS (check posecast_cluster_nats_connected and
            posecast_cluster_lease_renewal_failures_total on every server), a --lease-ttl-ms too
            short for the NATS round trip, or agents behind a load balancer bouncing between servers.

      - alert: PosecastClusterLeaseLost
        expr: sum by (job, instance) (increase(posecast_cluster_lease_losses_total[5m])) > 0
        labels:
          severity: warning
        annotations:
          summary: "posecast on {{ $labels.instance }} lost {{ $value | humanize }} actor leases to another server"
          description: >-
            Another server holds an actor this server owned: its renewals did not reach NATS for a
            whole --lease-ttl-ms (it stopped synthesising the actor then), and the actor's next
            frames claimed it elsewhere. Subscribers on edges saw a gap and a restart. Check this
            server's connection to NATS and its load.

      - alert: PosecastClusterNatsDisconnected
        expr: max by (job, instance) (posecast_cluster_nats_connected == 0 and posecast_cluster_enabled == 1)
        for: 30s
        labels:
          severity: critical
        annotations:
          summary: "posecast on {{ $labels.instance }} cannot reach NATS"
          description: >-
            A cluster member has been disconnected from NATS for 30 s. A server keeps synthesising
            the actors it owns for one lease TTL, then refuses their frames (another server may own
            them by then); an edge keeps its subscribers' streams open but has no poses for them.
            Check the NATS servers (JetStream needs a majority of its replicas) and the network.

      - alert: PosecastEdgeQueueDrops
        expr: |
          (sum by (job, instance) (rate(posecast_frames_missed_total[1m])) > 0)
            and on (job, instance) (max by (job, instance) (posecast_cluster_enabled{role="edge"}) == 1)
        for: 2m
        labels:
          severity: warning
        annotations:
          summary: "posecast edge {{ $labels.instance }} drops {{ $value | humanize }} poses/s from subscriber queues"
          description: >-
            An edge discards poses because its subscribers do not read them as fast as they come
            (their bounded queues overflow) or because it fell behind NATS itself: too many
            subscribers for its CPU or network. Scale the edges out (the Deployment's autoscaler
            counts subscribers) or look for slow clients (posecast_subscribers, per-subscriber
            missed in PoseFrame.missed).

      - alert: PosecastEdgeBehindNats
        expr: |
          histogram_quantile(0.99,
            sum by (job, instance, le) (rate(posecast_cluster_receive_seconds_bucket{role="edge"}[1m])))
          > 0.025
        for: 2m
        labels:
          severity: warning
        annotations:
          summary: "posecast edge {{ $labels.instance }}: NATS hop p99 {{ $value | humanizeDuration }}"
          description: >-
            Poses take more than 25 ms from their owner's publish to this edge (p99 over a minute,
            posecast_cluster_receive_seconds): the edge is falling behind the stream (CPU starved,
            its NATS subscription backing up) or NATS is overloaded. Its subscribers' end-to-end
            latency is over the 20 ms budget. Add edges or CPU; check the NATS servers' load.
