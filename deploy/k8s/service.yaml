# ClusterIP Service in front of the ready bwthumb pods (readiness = /readyz). The `admin` port is
# for the ServiceMonitor (servicemonitor.yaml scrapes /metrics on it, pod by pod).
apiVersion: v1
kind: Service
metadata:
  name: bwthumb
  labels:
    app.kubernetes.io/name: bwthumb
    app.kubernetes.io/component: server
spec:
  type: ClusterIP
  selector:
    app.kubernetes.io/name: bwthumb
    app.kubernetes.io/component: server
  ports:
    - name: http
      port: 80
      targetPort: http
      protocol: TCP
    - name: admin
      port: 8081
      targetPort: admin
      protocol: TCP
