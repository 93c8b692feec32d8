# Simulator workers on Ray feeding this learner (fsc_torchrl/training/ray_collection.py):
#   python recipes/train.py collector=ray collector.workers=2                         # a local Ray instance: at most one worker per core
#   python recipes/train.py collector=ray collector.workers=64 collector.address=auto   # on a node of a Ray cluster
# Each worker simulates one batched env of num_envs envs and collects frames_per_batch frames of
# every learner batch (workers x frames_per_batch frames), while the learner updates on the
# previous batch (policy lag: one learner batch). Needs Ray: pip install -e ".[ray]".
defaults:
  - local
  - _self_

backend: ray
workers: 2                  # Ray actors simulating (each: one batched env of num_envs envs)
cpus_per_worker: 1          # Ray CPUs reserved per worker, and its Taichi threads
worker_memory_gb: 2.0       # Ray memory reserved per worker
address: null               # null: a Ray instance on this machine; auto: the cluster this node is part of;
                            # ray://<head>:10001 for a remote cluster
worker_logs: false          # print the workers' logs here (else in Ray's session logs, /tmp/ray/session_latest/logs)
