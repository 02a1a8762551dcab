# ClusterIP Service in front of the ready bwthumb pods (readiness = /readyz).
apiVersion: v1
kind: Service
metadata:
  name: bwthumb
  labels:
    app.kubernetes.io/name: bwthumb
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
