# Prometheus scrapes the coordinator's /metrics with the farm's token (Prometheus
# Operator's ServiceMonitor; for a plain Prometheus, the same as a scrape config:
# scheme https, authorization credentials_file, the CA in tls_config).
apiVersion: monitoring.coreos.com/v1
kind: ServiceMonitor
metadata:
  name: kestrel-coordinator
spec:
  selector:
    matchLabels:
      app.kubernetes.io/name: kestrel
      app.kubernetes.io/component: coordinator
  endpoints:
    - port: dashboard
      path: /metrics
      scheme: https
      interval: 15s
      authorization:
        type: Bearer
        credentials:
          name: kestrel-token
          key: token
      tlsConfig:
        ca:
          secret:
            name: kestrel-tls
            key: ca.crt
        serverName: kestrel-coordinator
