# Replay shards: one pod per shard (the shard index is the pod ordinal,
# `--shard=auto`), each with its own volume for the write-ahead log. Actors and
# the learner address them as replay-N.replay (the headless Service below).
apiVersion: apps/v1
kind: StatefulSet
metadata:
  name: replay
spec:
  serviceName: replay
  replicas: 2
  podManagementPolicy: Parallel
  selector:
    matchLabels:
      app.kubernetes.io/name: l2e-replay
  template:
    metadata:
      # Prometheus' kubernetes_sd pod role keeps these (deploy/k8s/prometheus-scrape.yml).
      annotations:
        prometheus.io/scrape: "true"
        prometheus.io/port: "9464"
        prometheus.io/path: /metrics
      labels:
        app.kubernetes.io/name: l2e-replay
    spec:
      # Shards on different nodes where there are enough: one node lost takes one shard.
      affinity:
        podAntiAffinity:
          preferredDuringSchedulingIgnoredDuringExecution:
            - weight: 100
              podAffinityTerm:
                topologyKey: kubernetes.io/hostname
                labelSelector:
                  matchLabels:
                    app.kubernetes.io/name: l2e-replay
      securityContext:
        runAsNonRoot: true
        runAsUser: 10001
        runAsGroup: 10001
        fsGroup: 10001
        seccompProfile:
          type: RuntimeDefault
      terminationGracePeriodSeconds: 60
      containers:
        - name: replay
          image: l2e
          imagePullPolicy: IfNotPresent
          args:
            - replay
            - --listen=0.0.0.0:50061
            - --metrics-listen=0.0.0.0:9464
            - --shard=auto
            - --data-dir=/var/lib/l2e/replay
            - --config=/etc/l2e/configs/$(CONFIG_FILE)
            - --log-format=json
          ports:
            - name: grpc
              containerPort: 50061
            - name: metrics
              containerPort: 9464
          envFrom:
            - configMapRef:
                name: l2e-run
            - configMapRef:
                name: l2e-overrides
          env:
            - name: HOME
              value: /tmp
            # The shared token every RPC but gRPC health must carry (Secret l2e-token, required).
            - name: L2E_TOKEN
              valueFrom:
                secretKeyRef:
                  name: l2e-token
                  key: token
            # TLS on: the entrypoint passes tls.crt/tls.key/ca.crt of Secret l2e-tls.
            - name: L2E_TLS_DIR
              value: /etc/l2e/tls
          resources:
            requests:
              cpu: "2"
              memory: 4Gi
            limits:
              memory: 16Gi
          # Native gRPC probes cannot speak TLS: the entrypoint's `health` asks
          # Status (with the token) and gRPC health over TLS; SERVING while up,
          # NOT_SERVING when draining.
          startupProbe:
            exec:
              command: ["/usr/local/bin/l2e-entrypoint", "health", "127.0.0.1:50061"]
            timeoutSeconds: 5
            periodSeconds: 5
            failureThreshold: 24
          readinessProbe:
            exec:
              command: ["/usr/local/bin/l2e-entrypoint", "health", "127.0.0.1:50061"]
            timeoutSeconds: 5
            periodSeconds: 5
          livenessProbe:
            exec:
              command: ["/usr/local/bin/l2e-entrypoint", "health", "127.0.0.1:50061"]
            timeoutSeconds: 5
            periodSeconds: 10
            failureThreshold: 6
          securityContext:
            allowPrivilegeEscalation: false
            readOnlyRootFilesystem: true
            capabilities:
              drop: ["ALL"]
          volumeMounts:
            - name: configs
              mountPath: /etc/l2e/configs
              readOnly: true
            - name: tls
              mountPath: /etc/l2e/tls
              readOnly: true
            - name: tmp
              mountPath: /tmp
            - name: data
              mountPath: /var/lib/l2e/replay
      volumes:
        - name: configs
          configMap:
            name: l2e-configs
        - name: tls
          secret:
            secretName: l2e-tls
            defaultMode: 0440
        - name: tmp
          emptyDir: {}
  volumeClaimTemplates:
    - metadata:
        name: data
      spec:
        accessModes: ["ReadWriteOnce"]
        resources:
          requests:
            storage: 20Gi
---
# Headless: a stable DNS name per shard (replay-0.replay.l2e, replay-1.replay.l2e, ...).
apiVersion: v1
kind: Service
metadata:
  name: replay
spec:
  clusterIP: None
  publishNotReadyAddresses: true
  selector:
    app.kubernetes.io/name: l2e-replay
  ports:
    - name: grpc
      port: 50061
      targetPort: grpc
      appProtocol: grpc
