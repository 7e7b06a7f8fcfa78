# paper: PLARE's shapes and schedule exactly (algorithm.md B.3; PLARE's configs/plare.yaml and
# bash_scripts/run_plare.sh): a 512-512 MLP with PLARE's per-task dropout (network.dropout left
# to the default: 0.4 drawer-open and plate-slide, 0.25 sweep-into and door-open), Adam 1e-4,
# batch 96 pairs, 500k updates of which 200k BC, a 10k linear warm-up after them, 10000
# comparisons of 64-step segments, evaluation every 5000 updates on 25 episodes, CPL's report
# (max of the 8-point moving average of the mean over seeds). 2500-episode datasets as CPL's.
# Days of CPU time per run: this is the reference, not something to run on a laptop.
task: drawer-open
seed: 1
seeds: [1, 2, 3, 4]
dataset:
  episodes: 2500
labels:
  pairs: 10000
  segment_length: 64
teacher:
  name: noisy
  accuracy: 0.7002
  equal_rate: 0.0303
  score: advantage
oracle:
  score: advantage
alg: cpl
alg_kwargs:
  filter: ignore-equal   # PLARE's ignore_unsure=True
  alpha: 0.1
  bias: 0.5
network:
  hidden: [512, 512]
  dropout: ~             # the task's (plare::paper::dropout)
schedule:
  steps: 500000
  bc_steps: 200000
  warmup: 10000
  lr: 1.0e-4
trainer:
  batch: 96
  eval_every: 5000
  eval_episodes: 25
methods:
  - name: plare
    labels: teacher
  - name: bc
    alg: bc
    labels: teacher
  - name: oracle-cpl
    labels: oracle
report:
  window: 8
