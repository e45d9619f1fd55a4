# A campaign as a Kubernetes Indexed Job: one shard per completion index, merged by a
# second Job once this one has completed. Not tested on a cluster (none is at hand);
# the shard/merge logic it relies on is the one the Slurm test exercises.
#
#   kubectl apply -f tools/k8s/campaign-job.yaml
#   kubectl wait --for=condition=complete job/feasible-campaign --timeout=24h
#   kubectl apply -f tools/k8s/campaign-merge-job.yaml
#
# `--shard auto` reads JOB_COMPLETION_INDEX, which Kubernetes sets in every pod of an
# Indexed Job, and FEASIBLE_SHARD_COUNT, which must equal `completions` (the Job API does
# not pass `completions` to the pod). The image must hold the `feasible` binary and the
# scenario; the results go to a volume every pod mounts read-write (ReadWriteMany), here
# the claim `feasible-campaign`. A pod that is evicted and restarted resumes its shard
# (`--resume`); a failed index is retried up to backoffLimitPerIndex times.
apiVersion: batch/v1
kind: Job
metadata:
  name: feasible-campaign
spec:
  completionMode: Indexed
  completions: 8
  parallelism: 8
  backoffLimitPerIndex: 2
  template:
    spec:
      restartPolicy: Never
      # SIGTERM first: the campaign writes its finished runs and exits 143.
      terminationGracePeriodSeconds: 60
      containers:
        - name: campaign
          image: registry.example.invalid/feasible:0.1.0
          env:
            - name: FEASIBLE_SHARD_COUNT
              value: "8" # = completions
          command: ["/bin/sh", "-c"]
          args:
            - >-
              exec feasible campaign scenarios/arm7/random-noise.toml
              --seeds 10000 --jobs 2 --shard auto --resume
              --require-pass-rate 0.99
              -o /results/shard-$JOB_COMPLETION_INDEX
          resources:
            requests: { cpu: "2", memory: 1Gi }
            limits: { cpu: "2", memory: 2Gi }
          volumeMounts:
            - { name: results, mountPath: /results }
      volumes:
        - name: results
          persistentVolumeClaim:
            claimName: feasible-campaign
