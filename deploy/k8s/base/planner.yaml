# The planner: stateless, scale with replicas (plans are batched per call).
# Its Service is headless, so the name `planner` resolves to every ready pod:
# actors and the evaluator balance their calls over all of them and re-resolve
# every 10 s (a ClusterIP Service would pin each long-lived HTTP/2 connection,
# and with it every call of an actor, to one pod).
apiVersion: apps/v1
kind: Deployment
metadata:
  name: planner
spec:
  replicas: 1
  selector:
    matchLabels:
      app.kubernetes.io/name: l2e-planner
  template:
    metadata:
      # Prometheus' kubernetes_sd pod role keeps these (deploy/k8s/prometheus-scrape.yml).
      annotations:
        prometheus.io/scrape: "true"
        prometheus.io/port: "9464"
        prometheus.io/path: /metrics
      labels:
        app.kubernetes.io/name: l2e-planner
    spec:
      securityContext:
        runAsNonRoot: true
        runAsUser: 10001
        runAsGroup: 10001
        fsGroup: 10001
        seccompProfile:
          type: RuntimeDefault
      terminationGracePeriodSeconds: 30
      containers:
        - name: planner
          image: l2e
          imagePullPolicy: IfNotPresent
          args:
            - planner
            - --listen=0.0.0.0:50051
            - --metrics-listen=0.0.0.0:9464
            - --config=/etc/l2e/configs/$(CONFIG_FILE)
            - --log-format=json
          ports:
            - name: grpc
              containerPort: 50051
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
              cpu: "1"
              memory: 256Mi
            limits:
              memory: 1Gi
          # Native gRPC probes cannot speak TLS: the entrypoint's `health` asks
          # Status (with the token) and gRPC health over TLS; SERVING while up,
          # NOT_SERVING when draining.
          startupProbe:
            exec:
              command: ["/usr/local/bin/l2e-entrypoint", "health", "127.0.0.1:50051"]
            timeoutSeconds: 5
            periodSeconds: 5
            failureThreshold: 24
          readinessProbe:
            exec:
              command: ["/usr/local/bin/l2e-entrypoint", "health", "127.0.0.1:50051"]
            timeoutSeconds: 5
            periodSeconds: 5
          livenessProbe:
            exec:
              command: ["/usr/local/bin/l2e-entrypoint", "health", "127.0.0.1:50051"]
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
apiVersion: v1
kind: Service
metadata:
  name: planner
spec:
  clusterIP: None
  selector:
    app.kubernetes.io/name: l2e-planner
  ports:
    - name: grpc
      port: 50051
      targetPort: grpc
      appProtocol: grpc
