# The pose servers of a NATS cluster (schema/README.md, "A cluster on NATS"): a Deployment of
# `inbetween serve --nats nats://nats:4222` (NATS from nats-values.yaml) and a Service for their
# HTTP port (metrics, health, the viewer). Characters are created on NATS (inbetween.create) and
# spread over the servers by the queue group; scale with `kubectl scale deployment/inbetween`.
#
# The image is yours to build: the `inbetween` executable (cmake --install) and your library in
# /srv/inbetween/library, with /bin/sh for the preStop hook.
apiVersion: apps/v1
kind: Deployment
metadata:
  name: inbetween
  labels: {app.kubernetes.io/name: inbetween}
spec:
  replicas: 3
  selector:
    matchLabels: {app.kubernetes.io/name: inbetween}
  # One server at a time: each drains (its characters move to the others) before the next stops.
  strategy:
    type: RollingUpdate
    rollingUpdate: {maxUnavailable: 1, maxSurge: 1}
  template:
    metadata:
      labels: {app.kubernetes.io/name: inbetween}
    spec:
      # preStop's drain (at most a few seconds) plus room; then the kubelet sends SIGKILL.
      terminationGracePeriodSeconds: 30
      containers:
        - name: inbetween
          image: registry.example.com/inbetween:latest
          args:
            - serve
            - --library=/srv/inbetween/library
            - --listen=0.0.0.0:7450
            - --http-listen=0.0.0.0:7451
            - --nats=nats://nats:4222
            - --nats-prefix=inbetween
          ports:
            - {name: pose, containerPort: 7450}
            - {name: http, containerPort: 7451}
          readinessProbe:
            httpGet: {path: /readyz, port: http}
            periodSeconds: 2
            failureThreshold: 1
          livenessProbe:
            httpGet: {path: /healthz, port: http}
            initialDelaySeconds: 5
            periodSeconds: 10
            failureThreshold: 3
          lifecycle:
            preStop:
              exec:
                # SIGTERM starts the drain (the heartbeat says draining, the others take the
                # characters over, then the server exits); the hook waits for that exit, so the
                # kubelet's own SIGTERM after it finds nothing left to stop.
                command:
                  - /bin/sh
                  - -c
                  - kill -TERM 1; for i in $(seq 1 250); do kill -0 1 2>/dev/null || exit 0; sleep 0.1; done
          resources:
            # A server's capacity is its cores: request what its characters need (bench/RESULTS.md,
            # "NATS cluster"); watchers cost NATS, not this pod.
            requests: {cpu: "1", memory: 256Mi}
            limits: {memory: 1Gi}
          securityContext:
            runAsNonRoot: true
            runAsUser: 65534
            readOnlyRootFilesystem: true
            allowPrivilegeEscalation: false
            capabilities: {drop: [ALL]}
---
apiVersion: v1
kind: Service
metadata:
  name: inbetween-http
  labels: {app.kubernetes.io/name: inbetween}
  annotations:
    # For a Prometheus that discovers scrape targets by annotation.
    prometheus.io/scrape: "true"
    prometheus.io/port: "7451"
    prometheus.io/path: /metrics
spec:
  selector: {app.kubernetes.io/name: inbetween}
  ports:
    - {name: http, port: 7451, targetPort: http}
