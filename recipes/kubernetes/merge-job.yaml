# Joins the shards of sweep-job.yaml into /work/out/merged (add "--format", "mat" for
# results.mat). Run it once the sweep Job is complete.
apiVersion: batch/v1
kind: Job
metadata:
  name: spinx-merge
spec:
  template:
    spec:
      restartPolicy: Never
      containers:
        - name: spinx
          image: registry.example.org/spinx:latest
          command: ["sh", "-c", "spinx merge /work/out/shards/* --out /work/out/merged"]
          volumeMounts:
            - name: work
              mountPath: /work
      volumes:
        - name: work
          persistentVolumeClaim:
            claimName: spinx-work
