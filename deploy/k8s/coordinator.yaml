# The coordinator: one replica with its data dir on a persistent volume, the farm's
# token and TLS certificate from Secrets (see secrets.example.yaml), probes on --health,
# the dashboard and Prometheus /metrics on --http.
apiVersion: apps/v1
kind: StatefulSet
metadata:
  name: kestrel-coordinator
  labels:
    app.kubernetes.io/name: kestrel
    app.kubernetes.io/component: coordinator
spec:
  serviceName: kestrel-coordinator
  replicas: 1
  selector:
    matchLabels:
      app.kubernetes.io/name: kestrel
      app.kubernetes.io/component: coordinator
  template:
    metadata:
      labels:
        app.kubernetes.io/name: kestrel
        app.kubernetes.io/component: coordinator
    spec:
      securityContext:
        runAsNonRoot: true
        runAsUser: 65532
        fsGroup: 65532
      # Stopping lets in-flight commits finish; workers reconnect to the new pod.
      terminationGracePeriodSeconds: 30
      containers:
        - name: coordinator
          image: kestrel:latest
          command: ["kestrel-coord"]
          args:
            - --token-file
            - /etc/kestrel/token/token
            - serve
            - --listen
            - 0.0.0.0:7878
            - --data-dir
            - /var/lib/kestrel
            - --tls-cert
            - /etc/kestrel/tls/tls.crt
            - --tls-key
            - /etc/kestrel/tls/tls.key
            - --health
            - 0.0.0.0:8080
            - --http
            - 0.0.0.0:8443
            # Units of about 30 s whatever the scene: the coordinator's load stays flat
            # as the worker count grows (docs/scaling.md).
            - --target-unit-seconds
            - "30"
          env:
            - name: KESTREL_LOG
              value: info
          ports:
            - name: grpc
              containerPort: 7878
            - name: dashboard
              containerPort: 8443
            - name: health
              containerPort: 8080
          livenessProbe:
            httpGet:
              path: /healthz
              port: health
            periodSeconds: 10
            failureThreshold: 3
          readinessProbe:
            httpGet:
              path: /readyz
              port: health
            periodSeconds: 5
          resources:
            requests:
              cpu: "2"
              memory: 4Gi
            limits:
              memory: 16Gi
          volumeMounts:
            - name: data
              mountPath: /var/lib/kestrel
            - name: token
              mountPath: /etc/kestrel/token
              readOnly: true
            - name: tls
              mountPath: /etc/kestrel/tls
              readOnly: true
      volumes:
        - name: token
          secret:
            secretName: kestrel-token
            defaultMode: 256 # 0400: owner read only
        - name: tls
          secret:
            secretName: kestrel-tls
  volumeClaimTemplates:
    - metadata:
        name: data
      spec:
        accessModes: ["ReadWriteOnce"]
        resources:
          requests:
            storage: 100Gi
---
# gRPC for workers and clients, HTTPS for the dashboard and Prometheus.
apiVersion: v1
kind: Service
metadata:
  name: kestrel-coordinator
  labels:
    app.kubernetes.io/name: kestrel
    app.kubernetes.io/component: coordinator
spec:
  selector:
    app.kubernetes.io/name: kestrel
    app.kubernetes.io/component: coordinator
  ports:
    - name: grpc
      port: 7878
      targetPort: grpc
    - name: dashboard
      port: 8443
      targetPort: dashboard
