# Workers scaled on the farm's queue depth, read from the coordinator's /metrics by
# Prometheus (prometheus.yaml scrapes it): one worker per 4 units waiting or out, none
# when nothing is. Needs KEDA (keda.sh) and a Prometheus server.
apiVersion: keda.sh/v1alpha1
kind: ScaledObject
metadata:
  name: kestrel-worker
spec:
  scaleTargetRef:
    name: kestrel-worker
  minReplicaCount: 0
  maxReplicaCount: 200
  pollingInterval: 15
  # Scale down only after a quiet spell: a drained worker returns its samples, but a
  # new one has to fetch the scene again.
  cooldownPeriod: 300
  triggers:
    - type: prometheus
      metadata:
        serverAddress: http://prometheus-server.monitoring.svc:9090
        query: sum(kestrel_units_queued) + sum(kestrel_units_leased)
        threshold: "4"
        activationThreshold: "0"
