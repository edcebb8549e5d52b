# Actors: stateless, spread over nodes; each pod's id is its pod name (`--id=auto`).
# Weights come from the learner's gRPC stream. Scale with
# `kubectl -n l2e scale deployment/actor --replicas=N`.
apiVersion: apps/v1
kind: Deployment
metadata:
  name: actor
spec:
  replicas: 4
  selector:
    matchLabels:
      app.kubernetes.io/name: l2e-actor
  template:
    metadata:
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
            - --planner=planner:50051
            - --replay=replay-0.replay:50061,replay-1.replay:50061
            - --weights=grpc://learner:50071
            - --listen=0.0.0.0:50081
            - --config=/etc/l2e/configs/$(CONFIG_FILE)
            - --log-format=json
          ports:
            - name: grpc
              containerPort: 50081
          envFrom:
            - configMapRef:
                name: l2e-run
            - configMapRef:
                name: l2e-overrides
          env:
            - name: HOME
              value: /tmp
            # PLACEHOLDER (not implemented yet): the shared RPC token; the binaries ignore it today.
            - name: L2E_TOKEN
              valueFrom:
                secretKeyRef:
                  name: l2e-token
                  key: token
                  optional: true
            # PLACEHOLDER (not implemented yet): TLS material (tls.crt, tls.key, ca.crt).
            - name: L2E_TLS_DIR
              value: /etc/l2e/tls
          resources:
            requests:
              cpu: "2"
              memory: 1Gi
            limits:
              memory: 4Gi
          # gRPC health (grpc.health.v1, service ""): SERVING while up, NOT_SERVING when draining.
          startupProbe:
            grpc:
              port: 50081
            periodSeconds: 2
            failureThreshold: 60
          readinessProbe:
            grpc:
              port: 50081
            periodSeconds: 5
          livenessProbe:
            grpc:
              port: 50081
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
            optional: true
        - name: tmp
          emptyDir: {}
