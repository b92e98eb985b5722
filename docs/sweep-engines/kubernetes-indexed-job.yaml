# A sweep as a Kubernetes Indexed Job: pod i runs shard i of `completions`, writing into a
# shared volume; when the Job completes, run the merge (the second Job below, or by hand:
# `lynx-hil sweep merge /sweep/merged /sweep/shard-*`). The image holds the repository at
# /lynx with `cargo build --release --features lynx-hil/arrow` done; the claim `sweep-results`
# must be ReadWriteMany.
apiVersion: batch/v1
kind: Job
metadata:
  name: lynx-sweep
spec:
  completions: 8
  parallelism: 8
  completionMode: Indexed
  template:
    spec:
      restartPolicy: Never
      containers:
        - name: shard
          image: registry.example.org/lynx:latest
          workingDir: /lynx
          resources:
            requests:
              cpu: "4"
          command: ["/bin/sh", "-c"]
          args:
            - >
              target/release/lynx-hil sweep hil-test/sweeps/host_link_noise_seeds.toml
              --shard "$JOB_COMPLETION_INDEX/8" --jobs 4
              --out "/sweep/shard-$JOB_COMPLETION_INDEX"
          volumeMounts:
            - name: results
              mountPath: /sweep
      volumes:
        - name: results
          persistentVolumeClaim:
            claimName: sweep-results
---
# Apply after `kubectl wait --for=condition=complete job/lynx-sweep`.
apiVersion: batch/v1
kind: Job
metadata:
  name: lynx-sweep-merge
spec:
  template:
    spec:
      restartPolicy: Never
      containers:
        - name: merge
          image: registry.example.org/lynx:latest
          workingDir: /lynx
          command: ["/bin/sh", "-c"]
          args: ["target/release/lynx-hil sweep merge /sweep/merged /sweep/shard-*"]
          volumeMounts:
            - name: results
              mountPath: /sweep
      volumes:
        - name: results
          persistentVolumeClaim:
            claimName: sweep-results
