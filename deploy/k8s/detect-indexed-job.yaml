# deploy/k8s/detect-indexed-job.yaml - daa detect and daa eval over a corpus as a Kubernetes
# Indexed Job: one completion index per shard (input k of the manifest goes to shard k % N).
# Each pod writes each input's result atomically under a name derived from the input and
# skips inputs whose result exists, so a retried index resumes where the failed pod stopped.
# Retries are per index (backoffLimitPerIndex, Kubernetes >= 1.29; 1.28 with the
# JobBackoffLimitPerIndex feature gate): one bad shard does not use up the others' retries.
#
#   kubectl create configmap daa-manifest --from-file=list.txt=LIST.txt
#   kubectl apply -f deploy/k8s/detect-indexed-job.yaml
#   kubectl wait --for=condition=complete job/daa-detect --timeout=24h
#   # merge (any pod with the volume mounted, e.g. the job's image):
#   daa eval --merge /results/eval --manifest /manifest/list.txt --json /results/merged.json --roc /results/roc.png
#
# Set completions and parallelism to the shard count (the --shard value below must match),
# the image to one with the daa tool (e.g. built from dist/daa_<version>_amd64.deb), and the
# volumes to where the corpus and the results live (results: ReadWriteMany).
apiVersion: batch/v1
kind: Job
metadata:
  name: daa-detect
spec:
  completionMode: Indexed
  completions: 16
  parallelism: 16
  backoffLimitPerIndex: 3
  maxFailedIndexes: 4
  podFailurePolicy:
    rules:
      # exit 2: bad usage (a bad --shard, option or manifest line): retrying cannot help
      - action: FailIndex
        onExitCodes: {containerName: daa, operator: In, values: [2]}
      # evicted or preempted: retry without counting against the index's limit
      - action: Ignore
        onPodConditions: [{type: DisruptionTarget}]
  template:
    spec:
      restartPolicy: Never
      containers:
        - name: daa
          image: registry.example.org/daa:0.1.0
          command: ["/bin/sh", "-c"]
          # JOB_COMPLETION_INDEX (set by Kubernetes for Indexed Jobs) is the shard index.
          args:
            - >-
              daa detect --method cascade --quiet --manifest /manifest/list.txt --shard 16
              -o /results/detections &&
              daa eval --manifest /manifest/list.txt --shard 16
              --detections /results/detections -o /results/eval
          resources:
            requests: {cpu: "4", memory: 8Gi}
            limits: {memory: 8Gi}
          volumeMounts:
            - {name: manifest, mountPath: /manifest, readOnly: true}
            - {name: corpus, mountPath: /corpus, readOnly: true}
            - {name: results, mountPath: /results}
      volumes:
        - name: manifest
          configMap: {name: daa-manifest}
        - name: corpus
          persistentVolumeClaim: {claimName: daa-corpus, readOnly: true}
        - name: results
          persistentVolumeClaim: {claimName: daa-results}
