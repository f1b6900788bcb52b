# The capacity sweep as a Kubernetes Indexed Job: pod i runs shard i of 8 (its index
# comes from JOB_COMPLETION_INDEX, the count from --shards) and appends its trials to
# /results/trials-<i>.jsonl on a shared volume. A pod that is evicted and restarted skips
# the trials already recorded.
#
#   # an image holding the built example (cargo build --release --example tmaze_epuck)
#   # at /usr/local/bin/tmaze_epuck, and a ReadWriteMany claim named resq-sweep-results
#   kubectl apply -f examples/tmaze_epuck/deploy/sweep-indexed-job.yaml
#   kubectl wait --for=condition=complete job/resq-sweep --timeout=2h
#   # then merge, e.g. from a pod mounting the same claim:
#   tmaze_epuck merge --out /results
#
# completions and --shards must be equal.
apiVersion: batch/v1
kind: Job
metadata:
  name: resq-sweep
spec:
  completionMode: Indexed
  completions: 8
  parallelism: 8
  backoffLimit: 16
  template:
    spec:
      restartPolicy: OnFailure
      containers:
        - name: shard
          image: resq-tmaze:latest
          command: ["tmaze_epuck", "sweep", "--shards", "8", "--out", "/results", "--threads", "2", "--quiet"]
          resources:
            requests:
              cpu: "2"
              memory: 2Gi
            limits:
              memory: 4Gi
          volumeMounts:
            - name: results
              mountPath: /results
      volumes:
        - name: results
          persistentVolumeClaim:
            claimName: resq-sweep-results
