# Actors: spread over nodes; each pod's id is its pod name (`--id=auto`) and
# its shard its ordinal modulo the shards (`--shard=auto`: actor-0 -> 0,
# actor-1 -> 1, actor-2 -> 0, ...), so every shard gets actors evenly. A
# StatefulSet only for the ordinals: actors keep no state (no volumes) and
# start and stop in parallel. Weights come from the learner's gRPC stream.
# Scale with `kubectl -n l2e scale statefulset/actor --replicas=N`.
apiVersion: apps/v1
kind: StatefulSet
metadata:
  name: actor
spec:
  serviceName: actor
  podManagementPolicy: Parallel
  replicas: 4
  selector:
    matchLabels:
      app.kubernetes.io/name: l2e-actor
  template:
    metadata:
      # Prometheus' kubernetes_sd pod role keeps these (deploy/k8s/prometheus-scrape.yml).
      annotations:
        prometheus.io/scrape: "true"
        prometheus.io/port: "9464"
        prometheus.io/path: /metrics
      labels:
        app.kubernetes.io/name: l2e-actor
    spec:
      securityContext:
        runAsNonRoot: true
        runAsUser: 10001
        runAsGroup: 10001
        fsGroup: 10001
        seccompProfile:
          type: RuntimeDefault
      terminationGracePeriodSeconds: 60
      topologySpreadConstraints:
        - maxSkew: 1
          topologyKey: kubernetes.io/hostname
          whenUnsatisfiable: ScheduleAnyway
          labelSelector:
            matchLabels:
              app.kubernetes.io/name: l2e-actor
      containers:
        - name: actor
          image: l2e
          imagePullPolicy: IfNotPresent
          args:
            - actor
            - --id=auto
            - --shard=auto
            - --planner=planner:50051
            - --replay=auto
            - --weights=grpc://learner:50071
            - --listen=0.0.0.0:50081
            - --metrics-listen=0.0.0.0:9464
            - --config=/etc/l2e/configs/$(CONFIG_FILE)
            - --log-format=json
          ports:
            - name: grpc
              containerPort: 50081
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
              memory: 1Gi
            limits:
              memory: 4Gi
          # Native gRPC probes cannot speak TLS: the entrypoint's `health` asks
          # Status (with the token) and gRPC health over TLS; SERVING while up,
          # NOT_SERVING when draining.
          startupProbe:
            exec:
              command: ["/usr/local/bin/l2e-entrypoint", "health", "127.0.0.1:50081"]
            timeoutSeconds: 5
            periodSeconds: 5
            failureThreshold: 24
          readinessProbe:
            exec:
              command: ["/usr/local/bin/l2e-entrypoint", "health", "127.0.0.1:50081"]
            timeoutSeconds: 5
            periodSeconds: 5
          livenessProbe:
            exec:
              command: ["/usr/local/bin/l2e-entrypoint", "health", "127.0.0.1:50081"]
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
---
# The StatefulSet's governing Service (headless): actor-N.actor names each pod.
apiVersion: v1
kind: Service
metadata:
  name: actor
spec:
  clusterIP: None
  selector:
    app.kubernetes.io/name: l2e-actor
  ports:
    - name: grpc
      port: 50081
      targetPort: grpc
      appProtocol: grpc
