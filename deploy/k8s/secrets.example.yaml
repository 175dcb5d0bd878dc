# The farm's token and TLS certificate. Do not commit real values: make them with
#   kubectl create secret generic kestrel-token --from-literal=token=$(openssl rand -hex 32)
#   kubectl create secret generic kestrel-tls --from-file=tls.crt --from-file=tls.key --from-file=ca.crt
# (the certificate must name kestrel-coordinator, the Service workers connect to).
apiVersion: v1
kind: Secret
metadata:
  name: kestrel-token
type: Opaque
stringData:
  token: REPLACE-WITH-A-RANDOM-TOKEN-OF-AT-LEAST-16-CHARACTERS
---
apiVersion: v1
kind: Secret
metadata:
  name: kestrel-tls
type: Opaque
stringData:
  tls.crt: REPLACE-WITH-THE-PEM-CERTIFICATE
  tls.key: REPLACE-WITH-THE-PEM-KEY
  ca.crt: REPLACE-WITH-THE-PEM-CA
