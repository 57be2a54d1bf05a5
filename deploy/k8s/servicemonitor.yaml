# Optional: for the Prometheus Operator (its ServiceMonitor CRD must be installed), instead of
# the Service's prometheus.io annotations. Scrapes every pose server's /metrics.
apiVersion: monitoring.coreos.com/v1
kind: ServiceMonitor
metadata:
  name: inbetween
  labels: {app.kubernetes.io/name: inbetween}
spec:
  selector:
    matchLabels: {app.kubernetes.io/name: inbetween}
  endpoints:
    - port: http
      path: /metrics
      interval: 15s
