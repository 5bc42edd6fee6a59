# urdfkin on Kubernetes: 3 replicas of one Deployment behind a Service, sharing a PostgreSQL
# database that the cluster already runs (a managed one, or an operator's). Fill in the
# Secret, build and push the image (the repository's Dockerfile), then:
#
#   kubectl apply -f deploy/kubernetes.yaml
#
# The Service balances connections; an Ingress in front of it should append the client's
# address to X-Forwarded-For, and then URDFKIN_TRUST_PROXY may be set to "true".
apiVersion: v1
kind: Secret
metadata:
  name: urdfkin
type: Opaque
stringData:
  # postgres://USER:PASSWORD@HOST:5432/DATABASE; the schema is created at first start.
  database-url: postgres://urdfkin:CHANGE-ME@postgres.example.svc:5432/urdfkin
  admin-token: CHANGE-ME-TOO
---
apiVersion: apps/v1
kind: Deployment
metadata:
  name: urdfkin
  labels: { app: urdfkin }
spec:
  replicas: 3
  selector:
    matchLabels: { app: urdfkin }
  strategy:
    rollingUpdate: { maxUnavailable: 0, maxSurge: 1 }
  template:
    metadata:
      labels: { app: urdfkin }
    spec:
      # SIGTERM gives in-flight requests --shutdown-grace-secs (10 s); the preStop pause
      # lets the Service stop sending new ones first.
      terminationGracePeriodSeconds: 20
      securityContext:
        runAsNonRoot: true
        runAsUser: 10001
      containers:
        - name: urdfkin
          image: urdfkin:latest
          ports:
            - { name: http, containerPort: 8080 }
          env:
            - name: URDFKIN_DATABASE_URL
              valueFrom: { secretKeyRef: { name: urdfkin, key: database-url } }
            - name: URDFKIN_ADMIN_TOKEN
              valueFrom: { secretKeyRef: { name: urdfkin, key: admin-token } }
            - { name: URDFKIN_LOG_FORMAT, value: json }
            # Answers held for clients that have not read them yet: well inside the memory
            # limit below (the default, 1 GiB, is all of it).
            - { name: URDFKIN_MAX_UNREAD_BYTES, value: "402653184" }
            - { name: URDFKIN_MAX_UNREAD_BYTES_PER_CLIENT, value: "134217728" }
          # The port opens only once the store is loaded, so the start-up probe is
          # liveness's own endpoint.
          startupProbe:
            httpGet: { path: /healthz, port: http }
            periodSeconds: 1
            failureThreshold: 60
          livenessProbe:
            httpGet: { path: /healthz, port: http }
            periodSeconds: 10
            timeoutSeconds: 2
            failureThreshold: 3
          # /readyz fails while the database cannot be written. Tolerant on purpose: a
          # short database outage should not take every pod out of the Service, since
          # robots in memory and the course robot are still served.
          readinessProbe:
            httpGet: { path: /readyz, port: http }
            periodSeconds: 5
            timeoutSeconds: 3
            failureThreshold: 6
          lifecycle:
            preStop:
              # (Kubernetes 1.30 and later; before, `exec: { command: [sleep, "5"] }`.)
              sleep: { seconds: 5 }
          resources:
            requests: { cpu: "1", memory: 512Mi }
            limits: { memory: 1Gi }
          securityContext:
            allowPrivilegeEscalation: false
            readOnlyRootFilesystem: true
            capabilities: { drop: [ALL] }
---
apiVersion: v1
kind: Service
metadata:
  name: urdfkin
spec:
  selector: { app: urdfkin }
  ports:
    - { name: http, port: 80, targetPort: http }
