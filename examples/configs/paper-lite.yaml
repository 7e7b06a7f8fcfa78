# paper-lite: the lead's experiment budget "C" (examples/docs/mujoco.md, section "Budget C"):
#   --hidden 256,256 --dropout 0.1 --batch 64 --lr 1e-3 --steps 4000 --eval-episodes 25,
#   CPL with --bc-steps 2000 --warmup 400; 200-episode datasets, 2000 pairs of 64 steps.
# PLARE (the noisy teacher at the paper's drawer-open VLM rates, algorithm.md G) against BC
# and CPL on oracle labels, 4 seeds. About 6 minutes a run at one thread on a quiet 2-core
# machine (mujoco.md), 12 runs.
#   plare run examples/configs/paper-lite.yaml --set task=door-open
task: drawer-open
seed: 1                  # the dataset's and the labels' seed
seeds: [1, 2, 3, 4]      # one training run per method and seed
dataset:
  episodes: 200
labels:
  pairs: 2000
  segment_length: 64
teacher:                 # the VLM stand-in: label accuracy and equal rate of Gemini on drawer-open
  name: noisy
  accuracy: 0.7002
  equal_rate: 0.0303
  score: advantage
oracle:                  # ground-truth labels for the oracle CPL baseline
  score: advantage
alg: cpl
alg_kwargs:
  filter: ignore-equal   # PLARE: equal labels are masked out of the CPL loss
network:
  hidden: [256, 256]
  dropout: 0.1
schedule:
  steps: 4000
  lr: 1.0e-3
trainer:
  batch: 64
  eval_every: 250        # 17 evaluation points: an 8-point window fits
  eval_episodes: 25
methods:
  - name: plare
    labels: teacher
    schedule: {bc_steps: 2000, warmup: 400}
  - name: bc
    alg: bc
    labels: teacher
  - name: oracle-cpl
    labels: oracle
    schedule: {bc_steps: 2000, warmup: 400}
report:
  window: 8
