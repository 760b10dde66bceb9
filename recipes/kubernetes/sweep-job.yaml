# A sweep as a Kubernetes Indexed Job: 16 pods, each one shard. `--shard auto` reads the pod's
# JOB_COMPLETION_INDEX (0-based) and SPINX_SHARD_COUNT (Kubernetes gives no count: keep it
# equal to `completions`). Each shard writes its own directory on the shared volume; merge
# them afterwards with the Job in merge-job.yaml (or `spinx merge` anywhere the volume is).
#
#   kubectl apply -f sweep-job.yaml && kubectl wait --for=condition=complete job/spinx-sweep
#   kubectl apply -f merge-job.yaml
apiVersion: batch/v1
kind: Job
metadata:
  name: spinx-sweep
spec:
  completionMode: Indexed
  completions: 16
  parallelism: 16
  backoffLimitPerIndex: 2
  template:
    spec:
      restartPolicy: Never
      containers:
        - name: spinx
          image: registry.example.org/spinx:latest   # built from ../container/Containerfile
          command: ["spinx", "sweep", "/work/scenarios/map-rudder-aileron.toml", "--shard", "auto", "--resume", "--out", "/work/out/shards/$(JOB_COMPLETION_INDEX)"]
          env:
            - name: SPINX_SHARD_COUNT
              value: "16"
            - name: SPINX_DB
              value: /work/gtm-t2
            # The GPU through Vulkan: the graphics capability mounts NVIDIA's Vulkan driver.
            - name: NVIDIA_DRIVER_CAPABILITIES
              value: compute,graphics,utility
          resources:
            limits:
              nvidia.com/gpu: 1
          volumeMounts:
            - name: work
              mountPath: /work
      volumes:
        - name: work
          persistentVolumeClaim:
            claimName: spinx-work   # holds gtm-t2/, scenarios/, and receives out/
