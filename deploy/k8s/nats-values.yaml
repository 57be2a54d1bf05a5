# Values for the NATS project's own Helm chart (nats/nats, chart 1.x), for the pose servers'
# cluster: three NATS servers routed to each other, no JetStream (the pose servers keep no state
# in NATS: characters live in the servers and move by heartbeats, schema/README.md).
#   helm repo add nats https://nats-io.github.io/k8s/helm/charts/
#   helm install nats nats/nats -f deploy/k8s/nats-values.yaml
# The release name "nats" gives the Service nats:4222 that pose-server.yaml connects to.
config:
  cluster:
    enabled: true
    replicas: 3
  jetstream:
    enabled: false
  # A frame of 58 joints in float32 is about 2.5 kB; the chart's default 1 MB payload is ample,
  # said here so a larger skeleton's limit is a deliberate change.
  merge:
    max_payload: 1048576
natsBox:
  enabled: true   # a pod with the nats CLI, for `nats sub 'inbetween.character.*.frames'`
