# The learner: one pod on a GPU node, checkpoints on a volume; restarts resume
# from the last checkpoint (`--resume-if-present`). Across hosts weights go over
# gRPC only (`--no-shm`; actors use --weights=grpc://learner:50071).
apiVersion: v1
kind: PersistentVolumeClaim
metadata:
  name: learner-checkpoints
spec:
  accessModes: ["ReadWriteOnce"]
  resources:
    requests:
      storage: 10Gi
---
apiVersion: apps/v1
kind: Deployment
metadata:
  name: learner
spec:
  replicas: 1
  strategy:
    type: Recreate
  selector:
    matchLabels:
      app.kubernetes.io/name: l2e-learner
  template:
    metadata:
      # Prometheus' kubernetes_sd pod role keeps these (deploy/k8s/prometheus-scrape.yml).
      annotations:
        prometheus.io/scrape: "true"
        prometheus.io/port: "9464"
        prometheus.io/path: /metrics
      labels:
        app.kubernetes.io/name: l2e-learner
    spec:
      securityContext:
        runAsNonRoot: true
        runAsUser: 10001
        runAsGroup: 10001
        fsGroup: 10001
        seccompProfile:
          type: RuntimeDefault
      terminationGracePeriodSeconds: 120
      tolerations:
        - key: nvidia.com/gpu
          operator: Exists
          effect: NoSchedule
      containers:
        - name: learner
          image: l2e
          imagePullPolicy: IfNotPresent
          args:
            - learner
            - --listen=0.0.0.0:50071
            - --metrics-listen=0.0.0.0:9464
            - --replay=auto
            - --checkpoint-dir=/var/lib/l2e/checkpoints
            - --resume-if-present=/var/lib/l2e/checkpoints
            - --no-shm
            - --config=/etc/l2e/configs/$(CONFIG_FILE)
            - --log-format=json
          ports:
            - name: grpc
              containerPort: 50071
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
              cpu: "4"
              memory: 8Gi
            limits:
              memory: 32Gi
              nvidia.com/gpu: 1
          # Native gRPC probes cannot speak TLS: the entrypoint's `health` asks
          # Status (with the token) and gRPC health over TLS; SERVING while up,
          # NOT_SERVING when draining.
          startupProbe:
            exec:
              command: ["/usr/local/bin/l2e-entrypoint", "health", "127.0.0.1:50071"]
            timeoutSeconds: 5
            periodSeconds: 5
            failureThreshold: 60
          readinessProbe:
            exec:
              command: ["/usr/local/bin/l2e-entrypoint", "health", "127.0.0.1:50071"]
            timeoutSeconds: 5
            periodSeconds: 5
          livenessProbe:
            exec:
              command: ["/usr/local/bin/l2e-entrypoint", "health", "127.0.0.1:50071"]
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
            - name: checkpoints
              mountPath: /var/lib/l2e/checkpoints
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
        - name: checkpoints
          persistentVolumeClaim:
            claimName: learner-checkpoints
---
apiVersion: v1
kind: Service
metadata:
  name: learner
spec:
  selector:
    app.kubernetes.io/name: l2e-learner
  ports:
    - name: grpc
      port: 50071
      targetPort: grpc
      appProtocol: grpc
