# Merges the 8 shards of tools/k8s/campaign-job.yaml into /results/merged (apply it once
# that Job is complete). Exit 2 names a missing, duplicated or foreign shard.
apiVersion: batch/v1
kind: Job
metadata:
  name: feasible-campaign-merge
spec:
  backoffLimit: 0
  template:
    spec:
      restartPolicy: Never
      containers:
        - name: merge
          image: registry.example.invalid/feasible:0.1.0
          command: ["feasible", "campaign", "merge"]
          args:
            - /results/shard-0
            - /results/shard-1
            - /results/shard-2
            - /results/shard-3
            - /results/shard-4
            - /results/shard-5
            - /results/shard-6
            - /results/shard-7
            - --require-pass-rate
            - "0.99"
            - -o
            - /results/merged
          volumeMounts:
            - { name: results, mountPath: /results }
      volumes:
        - name: results
          persistentVolumeClaim:
            claimName: feasible-campaign
