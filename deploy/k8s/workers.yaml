# Workers: as many pods as KEDA asks for (keda.yaml), each rendering with the CPUs it
# requests (--threads from the Downward API), a node-local scene cache, and time to
# drain: SIGTERM makes a worker return the samples it finished (within --drain-seconds)
# before the grace period ends.
apiVersion: apps/v1
kind: Deployment
metadata:
  name: kestrel-worker
  labels:
    app.kubernetes.io/name: kestrel
    app.kubernetes.io/component: worker
spec:
  # KEDA owns the count; 0 when the queue is empty.
  replicas: 0
  selector:
    matchLabels:
      app.kubernetes.io/name: kestrel
      app.kubernetes.io/component: worker
  template:
    metadata:
      labels:
        app.kubernetes.io/name: kestrel
        app.kubernetes.io/component: worker
    spec:
      securityContext:
        runAsNonRoot: true
        runAsUser: 65532
      terminationGracePeriodSeconds: 45
      containers:
        - name: worker
          image: kestrel:latest
          command: ["kestrel-worker"]
          args:
            - --coordinator
            - https://kestrel-coordinator:7878
            - --tls-ca
            - /etc/kestrel/tls/ca.crt
            - --token-file
            - /etc/kestrel/token/token
            - --threads
            - $(KESTREL_THREADS)
            - --name
            - $(POD_NAME)
            - --cache-dir
            - /cache
            - --health
            - 0.0.0.0:8080
            - --drain-seconds
            - "30"
          env:
            - name: KESTREL_THREADS
              valueFrom:
                resourceFieldRef:
                  containerName: worker
                  resource: requests.cpu
                  divisor: "1"
            - name: POD_NAME
              valueFrom:
                fieldRef:
                  fieldPath: metadata.name
            - name: KESTREL_LOG
              value: info
          ports:
            - name: health
              containerPort: 8080
          livenessProbe:
            httpGet:
              path: /healthz
              port: health
            periodSeconds: 10
          # Ready once registered, not while draining: no traffic is routed to
          # workers, but rollouts wait for it.
          readinessProbe:
            httpGet:
              path: /readyz
              port: health
            periodSeconds: 5
          resources:
            requests:
              cpu: "8"
              memory: 8Gi
            limits:
              cpu: "8"
              memory: 16Gi
          volumeMounts:
            - name: cache
              mountPath: /cache
            - name: token
              mountPath: /etc/kestrel/token
              readOnly: true
            - name: tls
              mountPath: /etc/kestrel/tls
              readOnly: true
      volumes:
        - name: cache
          emptyDir:
            sizeLimit: 20Gi
        - name: token
          secret:
            secretName: kestrel-token
            defaultMode: 256 # 0400: owner read only
        # Only the CA is needed here.
        - name: tls
          secret:
            secretName: kestrel-tls
            items:
              - key: ca.crt
                path: ca.crt
