# Recording rules for the dashboards and the sizing rule, and the alerts an operator acts on.
# Checked by promtool in tools/scale/prometheus_test.sh.
groups:
  - name: fusion
    rules:
      # Tracker frame in -> pose out, per instance (the service's latency target is 5 ms p99).
      - record: fusion:frame_latency_seconds:p99
        expr: histogram_quantile(0.99, sum by (instance, le) (rate(fusion_frame_latency_seconds_bucket[30s])))
      # One batched optimiser tick, mean, per instance.
      - record: fusion:tick_seconds:mean
        expr: rate(fusion_tick_seconds_sum[30s]) / rate(fusion_tick_seconds_count[30s])
      - record: fusion:sessions:sum
        expr: sum(fusion_sessions)
      # Sessions over the instances that take them: how full the fleet is.
      - record: fusion:ready_instances:count
        expr: count(fusion_ready == 1) or vector(0)

      - alert: FusionInstanceDown
        expr: up{job="fusion"} == 0
        for: 30s
        annotations:
          summary: "fusion-serve {{ $labels.instance }} does not answer /metrics"
      - alert: FusionFrameLatencyHigh
        expr: fusion:frame_latency_seconds:p99 > 0.005
        for: 1m
        annotations:
          summary: "{{ $labels.instance }}: p99 frame latency {{ $value | humanizeDuration }} (target 5 ms)"
      - alert: FusionFleetFull
        expr: fusion:ready_instances:count == 0 and fusion:sessions:sum > 0
        for: 1m
        annotations:
          summary: "no fusion-serve instance takes sessions: scale out"
