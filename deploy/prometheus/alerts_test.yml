# Unit tests of alerts.yml on synthetic series (tests/ops runs them in CI):
#   promtool test rules alerts_test.yml
# Each case feeds series sampled every 5 s (the scrape interval of prometheus.yml) and states
# which alerts fire at a given time; an empty exp_alerts means none fires.
rule_files:
  - alerts.yml

evaluation_interval: 5s

tests:
  # p99 end to end: every observation in the (20 ms, 50 ms] bucket -> p99 ~ 49.7 ms > 20 ms
  # on instance slow; every observation under 5 ms on instance fast.
  - interval: 5s
    input_series:
      - series: 'posecast_end_to_end_seconds_bucket{job="posecast",instance="slow:9464",le="0.005"}'
        values: '0+0x120'
      - series: 'posecast_end_to_end_seconds_bucket{job="posecast",instance="slow:9464",le="0.02"}'
        values: '0+0x120'
      - series: 'posecast_end_to_end_seconds_bucket{job="posecast",instance="slow:9464",le="0.05"}'
        values: '0+200x120'
      - series: 'posecast_end_to_end_seconds_bucket{job="posecast",instance="slow:9464",le="+Inf"}'
        values: '0+200x120'
      - series: 'posecast_end_to_end_seconds_bucket{job="posecast",instance="fast:9464",le="0.005"}'
        values: '0+200x120'
      - series: 'posecast_end_to_end_seconds_bucket{job="posecast",instance="fast:9464",le="0.02"}'
        values: '0+200x120'
      - series: 'posecast_end_to_end_seconds_bucket{job="posecast",instance="fast:9464",le="0.05"}'
        values: '0+200x120'
      - series: 'posecast_end_to_end_seconds_bucket{job="posecast",instance="fast:9464",le="+Inf"}'
        values: '0+200x120'
    promql_expr_test:
      - expr: |
          histogram_quantile(0.99,
            sum by (instance, le) (rate(posecast_end_to_end_seconds_bucket[1m])))
        eval_time: 2m
        exp_samples:
          - labels: '{instance="slow:9464"}'
            value: 0.0497
          - labels: '{instance="fast:9464"}'
            value: 0.00495
    alert_rule_test:
      - alertname: PosecastEndToEndLatencyP99High
        eval_time: 4m  # pending only: the budget must be exceeded for 5 minutes
        exp_alerts: []
      - alertname: PosecastEndToEndLatencyP99High
        eval_time: 7m
        exp_alerts:
          - exp_labels:
              severity: warning
              job: posecast
              instance: slow:9464
            exp_annotations:
              summary: "posecast p99 end-to-end latency 49.7ms on slow:9464 (budget 20ms)"
              description: >-
                Capture-to-subscriber p99 over the last minute is above the 20 ms budget for 5 minutes.
                The per-stage panels of the posecast dashboard show where the time goes: queue_wait
                (add --workers or cores), solve (database size), fanout (slow subscribers), ingest
                (network or agent clock offset; end-to-end uses the agent's clock for capture).

  # Rejects by reason: non_finite frames arrive from minute 1 at 2/s, unauthenticated stays 0.
  - interval: 5s
    input_series:
      - series: 'posecast_rejects_total{job="posecast",instance="a:9464",reason="non_finite"}'
        values: '0x12 0+10x60'
      - series: 'posecast_rejects_total{job="posecast",instance="a:9464",reason="unauthenticated"}'
        values: '0x72'
    alert_rule_test:
      - alertname: PosecastFramesRejected
        eval_time: 1m30s
        exp_alerts: []
      - alertname: PosecastFramesRejected
        eval_time: 3m
        exp_alerts:
          - exp_labels:
              severity: warning
              job: posecast
              instance: a:9464
              reason: non_finite
            exp_annotations:
              summary: "posecast rejects non_finite frames or calls on a:9464 (2/s)"
              description: >-
                Frames refused in the PublishAck (non_finite, wrong_site_count, non_unit_quaternion,
                stale_sequence, duplicate_sequence, unknown_actor, invalid_actor_name, too_many_actors,
                not_ready) or calls refused with a status (oversized, unauthenticated,
                permission_denied) for a minute. docs/service.md lists what each reason means.

  # Drops, misses and solve failures: 1 per 5 s (0.2/s) for 10 minutes.
  - interval: 5s
    input_series:
      - series: 'posecast_frames_dropped_total{job="posecast",instance="a:9464"}'
        values: '0+1x120'
      - series: 'posecast_frames_missed_total{job="posecast",instance="a:9464"}'
        values: '0+1x120'
      - series: 'posecast_solve_failures_total{job="posecast",instance="a:9464"}'
        values: '0+1x120'
    alert_rule_test:
      - alertname: PosecastFramesDropped
        eval_time: 4m
        exp_alerts: []
      - alertname: PosecastFramesDropped
        eval_time: 7m
        exp_alerts:
          - exp_labels:
              severity: warning
              job: posecast
              instance: a:9464
            exp_annotations:
              summary: "posecast drops 200m input frames/s before synthesis on a:9464"
              description: >-
                Sensor frames were superseded in their actor's full input queue before a worker took
                them (newest frame wins) for 5 minutes: synthesis is falling behind the input rate. Add
                --workers / cores or spread actors over more servers (docs/operations.md#size).
      - alertname: PosecastSubscriberFramesMissed
        eval_time: 7m
        exp_alerts:
          - exp_labels:
              severity: warning
              job: posecast
              instance: a:9464
            exp_annotations:
              summary: "posecast subscribers miss 200m poses/s on a:9464"
              description: >-
                Poses were discarded from full subscriber queues for 5 minutes: at least one
                subscriber (or its network) does not keep up. Other subscribers are not affected.
      - alertname: PosecastSolveFailures
        eval_time: 3m
        exp_alerts:
          - exp_labels:
              severity: warning
              job: posecast
              instance: a:9464
            exp_annotations:
              summary: "posecast synthesis fails 200m frames/s on a:9464"
              description: The synthesiser could not process frames for 2 minutes; see the server log.

  # Calibration state: instance a started with two unreadable files in its state directory (the
  # counter is 2 from its first scrape), instance b restored everything, instance c later failed
  # to save one calibration.
  - interval: 5s
    input_series:
      - series: 'posecast_calibration_state_errors_total{job="posecast",instance="a:9464"}'
        values: '2x24'
      - series: 'posecast_calibration_state_errors_total{job="posecast",instance="b:9464"}'
        values: '0x24'
      - series: 'posecast_calibration_state_errors_total{job="posecast",instance="c:9464"}'
        values: '0x12 1x12'
    alert_rule_test:
      - alertname: PosecastCalibrationStateErrors
        eval_time: 30s
        exp_alerts:
          - exp_labels:
              severity: warning
              job: posecast
              instance: a:9464
            exp_annotations:
              summary: "posecast on a:9464 could not restore or save 2 actor calibration file(s)"
              description: >-
                A calibration file in --state-dir could not be restored at start-up, or an applied
                calibration could not be written there: those actors synthesise on the uncalibrated
                body (now, or after the next restart). The server log names each file and the reason
                ("calibration not restored" or "not saved to the state directory"); fix or recalibrate,
                then restart the server.
      - alertname: PosecastCalibrationStateErrors
        eval_time: 1m30s
        exp_alerts:
          - exp_labels:
              severity: warning
              job: posecast
              instance: a:9464
            exp_annotations:
              summary: "posecast on a:9464 could not restore or save 2 actor calibration file(s)"
              description: >-
                A calibration file in --state-dir could not be restored at start-up, or an applied
                calibration could not be written there: those actors synthesise on the uncalibrated
                body (now, or after the next restart). The server log names each file and the reason
                ("calibration not restored" or "not saved to the state directory"); fix or recalibrate,
                then restart the server.
          - exp_labels:
              severity: warning
              job: posecast
              instance: c:9464
            exp_annotations:
              summary: "posecast on c:9464 could not restore or save 1 actor calibration file(s)"
              description: >-
                A calibration file in --state-dir could not be restored at start-up, or an applied
                calibration could not be written there: those actors synthesise on the uncalibrated
                body (now, or after the next restart). The server log names each file and the reason
                ("calibration not restored" or "not saved to the state directory"); fix or recalibrate,
                then restart the server.

  # Input stall, per actor, all on instance a: alice's frames flow for 2 minutes, then stop while
  # her publisher stays connected; bob's frames keep flowing; carol has no publisher and no
  # frames (idle, not stalled: PosecastActorWithoutPublisher covers her, after 2 minutes).
  - interval: 5s
    input_series:
      - series: 'posecast_actor_publishers{job="posecast",instance="a:9464",actor="alice"}'
        values: '1x60'
      - series: 'posecast_actor_frames_in_total{job="posecast",instance="a:9464",actor="alice"}'
        values: '0+200x24 4800x36'
      - series: 'posecast_actor_publishers{job="posecast",instance="a:9464",actor="bob"}'
        values: '1x60'
      - series: 'posecast_actor_frames_in_total{job="posecast",instance="a:9464",actor="bob"}'
        values: '0+200x60'
      - series: 'posecast_actor_publishers{job="posecast",instance="a:9464",actor="carol"}'
        values: '0x60'
      - series: 'posecast_actor_frames_in_total{job="posecast",instance="a:9464",actor="carol"}'
        values: '0x60'
    alert_rule_test:
      - alertname: PosecastInputStalled
        eval_time: 1m55s
        exp_alerts: []
      - alertname: PosecastInputStalled
        eval_time: 2m40s  # stalled, but pending for less than 30 s
        exp_alerts: []
      - alertname: PosecastInputStalled
        eval_time: 3m  # frames stopped at 2m: ~30 s window + 30 s for
        exp_alerts:
          - exp_labels:
              severity: critical
              job: posecast
              instance: a:9464
              actor: alice
            exp_annotations:
              summary: "posecast actor alice receives no sensor frames on a:9464 although its publisher is connected"
              description: >-
                The actor's Publish stream is open but no frame was accepted for it for a minute: its
                agent's trackers stopped delivering (the agent logs each lost tracker link and keeps
                opening it again: check the cable, adapter and tracker power), the agent hangs, or every
                frame is rejected (posecast_actor_frames_rejected_total; PosecastFramesRejected).

  # Two actors with a publisher each; bob's agent disconnects at minute 5 (the server-wide
  # publisher count would still look healthy if another stream had two actors).
  - interval: 5s
    input_series:
      - series: 'posecast_actor_publishers{job="posecast",instance="a:9464",actor="alice"}'
        values: '1x120'
      - series: 'posecast_actor_publishers{job="posecast",instance="a:9464",actor="bob"}'
        values: '1x60 0x60'
    alert_rule_test:
      - alertname: PosecastActorWithoutPublisher
        eval_time: 6m
        exp_alerts: []
      - alertname: PosecastActorWithoutPublisher
        eval_time: 8m
        exp_alerts:
          - exp_labels:
              severity: warning
              job: posecast
              instance: a:9464
              actor: bob
            exp_annotations:
              summary: "posecast actor bob on a:9464 has no publisher"
              description: >-
                The actor's agent disconnected (or never started) 2 minutes ago: its subscribers get
                no new poses. This clears when the agent reconnects, or when an actor that is gone
                for good is deleted (posecast-actors delete NAME --export NAME.json).

  # The registry fills: instance a reaches 29 of 32 actors at minute 2 (then one is deleted at
  # minute 10); instance b stays at 10 of 32.
  - interval: 1m
    input_series:
      - series: 'posecast_actors{job="posecast",instance="a:9464"}'
        values: '20 25 29 30 30 30 30 30 30 30 28 28 28 28 28 28'
      - series: 'posecast_max_actors{job="posecast",instance="a:9464"}'
        values: '32x15'
      - series: 'posecast_actors{job="posecast",instance="b:9464"}'
        values: '10x15'
      - series: 'posecast_max_actors{job="posecast",instance="b:9464"}'
        values: '32x15'
    alert_rule_test:
      - alertname: PosecastActorsNearLimit
        eval_time: 6m  # above 28.8 since minute 2, pending for 4 minutes
        exp_alerts: []
      - alertname: PosecastActorsNearLimit
        eval_time: 8m
        exp_alerts:
          - exp_labels:
              severity: warning
              job: posecast
              instance: a:9464
            exp_annotations:
              summary: "posecast on a:9464 holds 30 actors, at least 90 % of its --max-actors"
              description: >-
                New actors are refused with TOO_MANY_ACTORS once the limit is reached. List them with
                posecast-actors list and delete those gone for good (posecast-actors delete NAME
                --export NAME.json keeps a calibration), or raise --max-actors.
      - alertname: PosecastActorsNearLimit
        eval_time: 12m
        exp_alerts: []

  # Readiness and reachability: instance a never becomes ready; instance b stops answering.
  - interval: 5s
    input_series:
      - series: 'posecast_ready{job="posecast",instance="a:9464"}'
        values: '0x60'
      - series: 'posecast_ready{job="posecast",instance="b:9464"}'
        values: '1x60'
      - series: 'up{job="posecast",instance="a:9464"}'
        values: '1x60'
      - series: 'up{job="posecast",instance="b:9464"}'
        values: '1x12 0x48'
    alert_rule_test:
      - alertname: PosecastNotReady
        eval_time: 1m
        exp_alerts: []
      - alertname: PosecastNotReady
        eval_time: 3m
        exp_alerts:
          - exp_labels:
              severity: critical
              job: posecast
              instance: a:9464
            exp_annotations:
              summary: "posecast on a:9464 is not ready (health NOT_SERVING)"
              description: >-
                posecast_ready has been 0 for 2 minutes: the server has not finished loading its
                database and synthesis model (loading takes seconds; check the log for a database
                or memory problem), or its SIGTERM drain is stuck (a drain lasts at most
                --shutdown-grace-ms). It rejects frames with NOT_READY meanwhile.
      - alertname: PosecastDown
        eval_time: 1m30s
        exp_alerts: []
      - alertname: PosecastDown
        eval_time: 3m
        exp_alerts:
          - exp_labels:
              severity: critical
              job: posecast
              instance: b:9464
            exp_annotations:
              summary: "posecast metrics endpoint b:9464 is unreachable"
              description: Prometheus could not scrape /metrics for a minute; the server is down or its --metrics-listen address is wrong.

  # Tokens: instance a's reload failed at 30 s and a fixed file loaded at 60 s; b never failed.
  - interval: 15s
    input_series:
      - series: 'posecast_tokens_stale{job="posecast",instance="a:9464"}'
        values: '0 0 1 1 0 0'
      - series: 'posecast_tokens_stale{job="posecast",instance="b:9464"}'
        values: '0x5'
    alert_rule_test:
      - alertname: PosecastTokensStale
        eval_time: 15s
        exp_alerts: []
      - alertname: PosecastTokensStale
        eval_time: 45s
        exp_alerts:
          - exp_labels:
              severity: warning
              job: posecast
              instance: a:9464
            exp_annotations:
              summary: "posecast on a:9464 could not reload its tokens file"
              description: >-
                The last SIGHUP reload of --tokens failed, so the tokens in force are the previous
                file's: revoked tokens still work and new ones do not. The server log says which line
                is wrong ("tokens not reloaded: FILE:LINE: …"); fix the file and send SIGHUP again.
      - alertname: PosecastTokensStale
        eval_time: 75s
        exp_alerts: []

  # Takes: instance a drops 3 poses at minute 1 (then nothing), b's takes are fine, c has a
  # failed write at minute 2, d drops 4 sensor frames at minute 2. The alert holds while the loss is inside the 5-minute window.
  - interval: 5s
    input_series:
      - series: 'posecast_take_poses_dropped_total{job="posecast",instance="a:9464"}'
        values: '0x11 3x200'
      - series: 'posecast_take_write_errors_total{job="posecast",instance="a:9464"}'
        values: '0x200'
      - series: 'posecast_take_poses_dropped_total{job="posecast",instance="b:9464"}'
        values: '0x200'
      - series: 'posecast_take_write_errors_total{job="posecast",instance="b:9464"}'
        values: '0x200'
      - series: 'posecast_take_poses_dropped_total{job="posecast",instance="c:9464"}'
        values: '0x200'
      - series: 'posecast_take_write_errors_total{job="posecast",instance="c:9464"}'
        values: '0x23 1x200'
      - series: 'posecast_take_sensor_frames_dropped_total{job="posecast",instance="b:9464"}'
        values: '0x200'
      - series: 'posecast_take_sensor_frames_dropped_total{job="posecast",instance="d:9464"}'
        values: '0x23 4x200'
      - series: 'posecast_take_poses_dropped_total{job="posecast",instance="d:9464"}'
        values: '0x200'
    alert_rule_test:
      - alertname: PosecastTakeLosingPoses
        eval_time: 30s
        exp_alerts: []
      - alertname: PosecastTakeLosingPoses
        eval_time: 1m30s
        exp_alerts:
          - exp_labels:
              severity: critical
              job: posecast
              instance: a:9464
            exp_annotations:
              summary: "posecast on a:9464 is losing poses from the takes it records"
              description: >-
                A take being recorded under --takes-dir dropped poses or sensor frames (its writer
                fell behind) or was cut short by a failed write: the disk is too slow or full. The
                take's take.json counts what was dropped and says why it ended; free or move the
                takes (posecast-takes download, then delete) and record it again.
      - alertname: PosecastTakeLosingPoses
        eval_time: 2m30s
        exp_alerts:
          - exp_labels:
              severity: critical
              job: posecast
              instance: a:9464
            exp_annotations:
              summary: "posecast on a:9464 is losing poses from the takes it records"
              description: >-
                A take being recorded under --takes-dir dropped poses or sensor frames (its writer
                fell behind) or was cut short by a failed write: the disk is too slow or full. The
                take's take.json counts what was dropped and says why it ended; free or move the
                takes (posecast-takes download, then delete) and record it again.
          - exp_labels:
              severity: critical
              job: posecast
              instance: c:9464
            exp_annotations:
              summary: "posecast on c:9464 is losing poses from the takes it records"
              description: >-
                A take being recorded under --takes-dir dropped poses or sensor frames (its writer
                fell behind) or was cut short by a failed write: the disk is too slow or full. The
                take's take.json counts what was dropped and says why it ended; free or move the
                takes (posecast-takes download, then delete) and record it again.
          - exp_labels:
              severity: critical
              job: posecast
              instance: d:9464
            exp_annotations:
              summary: "posecast on d:9464 is losing poses from the takes it records"
              description: >-
                A take being recorded under --takes-dir dropped poses or sensor frames (its writer
                fell behind) or was cut short by a failed write: the disk is too slow or full. The
                take's take.json counts what was dropped and says why it ended; free or move the
                takes (posecast-takes download, then delete) and record it again.
      - alertname: PosecastTakeLosingPoses
        eval_time: 15m
        exp_alerts: []

  # Lease churn: server a claims 6 leases per 10 minutes while holding 1 (flapping); server b
  # claimed its 8 actors once (a failover) and holds them; c is a single server (zeros).
  - interval: 5s
    input_series:
      - series: 'posecast_cluster_lease_gains_total{job="posecast",instance="a:9464",role="server"}'
        values: '0+0.05x360'
      - series: 'posecast_cluster_leases_held{job="posecast",instance="a:9464",role="server"}'
        values: '1x360'
      - series: 'posecast_cluster_lease_gains_total{job="posecast",instance="b:9464",role="server"}'
        values: '0x10 8x350'
      - series: 'posecast_cluster_leases_held{job="posecast",instance="b:9464",role="server"}'
        values: '0x10 8x350'
      - series: 'posecast_cluster_lease_gains_total{job="posecast",instance="c:9464",role="server"}'
        values: '0x360'
      - series: 'posecast_cluster_leases_held{job="posecast",instance="c:9464",role="server"}'
        values: '0x360'
    alert_rule_test:
      - alertname: PosecastClusterLeaseChurn
        eval_time: 20m
        exp_alerts:
          - exp_labels:
              severity: warning
              job: posecast
              instance: a:9464
            exp_annotations:
              summary: "posecast on a:9464 claimed 6 actor leases in 10 minutes"
              description: >-
                The server gained more than three leases per actor it holds within 10 minutes: actors
                move back and forth between servers. A failover claims each actor once; repeated claims
                mean an owner that keeps losing NATS (check posecast_cluster_nats_connected and
                posecast_cluster_lease_renewal_failures_total on every server), a --lease-ttl-ms too
                short for the NATS round trip, or agents behind a load balancer bouncing between servers.
      - alertname: PosecastClusterLeaseChurn
        eval_time: 3m
        exp_alerts: []

  # A lease lost once at 1 minute: the alert fires at once and clears 5 minutes later.
  - interval: 5s
    input_series:
      - series: 'posecast_cluster_lease_losses_total{job="posecast",instance="a:9464",role="server"}'
        values: '0x12 1x120'
      - series: 'posecast_cluster_lease_losses_total{job="posecast",instance="b:9464",role="server"}'
        values: '0x132'
    alert_rule_test:
      - alertname: PosecastClusterLeaseLost
        eval_time: 2m
        exp_alerts:
          - exp_labels:
              severity: warning
              job: posecast
              instance: a:9464
            exp_annotations:
              summary: "posecast on a:9464 lost 1 actor leases to another server"
              description: >-
                Another server holds an actor this server owned: its renewals did not reach NATS for a
                whole --lease-ttl-ms (it stopped synthesising the actor then), and the actor's next
                frames claimed it elsewhere. Subscribers on edges saw a gap and a restart. Check this
                server's connection to NATS and its load.
      - alertname: PosecastClusterLeaseLost
        eval_time: 10m
        exp_alerts: []

  # NATS: the member a disconnected from 1 minute on; the single server c (not a member) reports 0
  # and stays quiet.
  - interval: 5s
    input_series:
      - series: 'posecast_cluster_nats_connected{job="posecast",instance="a:9464",role="server"}'
        values: '1x12 0x60'
      - series: 'posecast_cluster_enabled{job="posecast",instance="a:9464",role="server"}'
        values: '1x72'
      - series: 'posecast_cluster_nats_connected{job="posecast",instance="c:9464",role="server"}'
        values: '0x72'
      - series: 'posecast_cluster_enabled{job="posecast",instance="c:9464",role="server"}'
        values: '0x72'
    alert_rule_test:
      - alertname: PosecastClusterNatsDisconnected
        eval_time: 3m
        exp_alerts:
          - exp_labels:
              severity: critical
              job: posecast
              instance: a:9464
            exp_annotations:
              summary: "posecast on a:9464 cannot reach NATS"
              description: >-
                A cluster member has been disconnected from NATS for 30 s. A server keeps synthesising
                the actors it owns for one lease TTL, then refuses their frames (another server may own
                them by then); an edge keeps its subscribers' streams open but has no poses for them.
                Check the NATS servers (JetStream needs a majority of its replicas) and the network.
      - alertname: PosecastClusterNatsDisconnected
        eval_time: 1m
        exp_alerts: []

  # Edge queue drops: edge e drops 2 poses/s; server s misses poses too (a slow direct subscriber:
  # PosecastSubscriberFramesMissed's business, not this alert's).
  - interval: 5s
    input_series:
      - series: 'posecast_frames_missed_total{job="posecast",instance="e:9464"}'
        values: '0+10x60'
      - series: 'posecast_cluster_enabled{job="posecast",instance="e:9464",role="edge"}'
        values: '1x60'
      - series: 'posecast_frames_missed_total{job="posecast",instance="s:9464"}'
        values: '0+10x60'
      - series: 'posecast_cluster_enabled{job="posecast",instance="s:9464",role="server"}'
        values: '1x60'
    alert_rule_test:
      - alertname: PosecastEdgeQueueDrops
        eval_time: 4m
        exp_alerts:
          - exp_labels:
              severity: warning
              job: posecast
              instance: e:9464
            exp_annotations:
              summary: "posecast edge e:9464 drops 2 poses/s from subscriber queues"
              description: >-
                An edge discards poses because its subscribers do not read them as fast as they come
                (their bounded queues overflow) or because it fell behind NATS itself: too many
                subscribers for its CPU or network. Scale the edges out (the Deployment's autoscaler
                counts subscribers) or look for slow clients (posecast_subscribers, per-subscriber
                missed in PoseFrame.missed).

  # The NATS hop: edge slow's poses all take (25 ms, 50 ms]; edge fast's all under 1 ms.
  - interval: 5s
    input_series:
      - series: 'posecast_cluster_receive_seconds_bucket{job="posecast",instance="slow:9464",role="edge",le="0.001"}'
        values: '0+0x60'
      - series: 'posecast_cluster_receive_seconds_bucket{job="posecast",instance="slow:9464",role="edge",le="0.025"}'
        values: '0+0x60'
      - series: 'posecast_cluster_receive_seconds_bucket{job="posecast",instance="slow:9464",role="edge",le="0.05"}'
        values: '0+200x60'
      - series: 'posecast_cluster_receive_seconds_bucket{job="posecast",instance="slow:9464",role="edge",le="+Inf"}'
        values: '0+200x60'
      - series: 'posecast_cluster_receive_seconds_bucket{job="posecast",instance="fast:9464",role="edge",le="0.001"}'
        values: '0+200x60'
      - series: 'posecast_cluster_receive_seconds_bucket{job="posecast",instance="fast:9464",role="edge",le="0.025"}'
        values: '0+200x60'
      - series: 'posecast_cluster_receive_seconds_bucket{job="posecast",instance="fast:9464",role="edge",le="0.05"}'
        values: '0+200x60'
      - series: 'posecast_cluster_receive_seconds_bucket{job="posecast",instance="fast:9464",role="edge",le="+Inf"}'
        values: '0+200x60'
    alert_rule_test:
      - alertname: PosecastEdgeBehindNats
        eval_time: 4m
        exp_alerts:
          - exp_labels:
              severity: warning
              job: posecast
              instance: slow:9464
            exp_annotations:
              summary: "posecast edge slow:9464: NATS hop p99 49.75ms"
              description: >-
                Poses take more than 25 ms from their owner's publish to this edge (p99 over a minute,
                posecast_cluster_receive_seconds): the edge is falling behind the stream (CPU starved,
                its NATS subscription backing up) or NATS is overloaded. Its subscribers' end-to-end
                latency is over the 20 ms budget. Add edges or CPU; check the NATS servers' load.
