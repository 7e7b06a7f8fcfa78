# The main table of examples/experiments/RESULTS.md (issue 24): PLARE against BC, SFT, CPL on
# oracle labels and RL-VLM-F on the same labels, 3 seeds, at paper-lite's budget (budget C,
# examples/docs/mujoco.md). This file is drawer-open; the other tasks set the task and the
# paper's VLM rates for it (algorithm.md G), e.g.
#   plare run examples/experiments/main.yaml --out out/main-drawer-open
#   plare run examples/experiments/main.yaml --set task=door-open \
#     --set teacher.accuracy=0.7001 --set teacher.equal_rate=0.1032 --out out/main-door-open
# (RESULTS.md lists all four). Rerunning a command resumes it.
task: drawer-open
seed: 1                  # the dataset's and the labels' seed
seeds: [1, 2, 3]         # one training run per method and seed, on the same data and labels
dataset:
  episodes: 200          # the task's default behaviour mixture (40-60 % episode success)
labels:
  pairs: 2000
  segment_length: 64
teacher:                 # the VLM stand-in, calibrated to Gemini's accuracy and equal rate
  name: noisy
  accuracy: 0.7002
  equal_rate: 0.0303
  equal_model: mix       # half the equal labels on random pairs, half on the smallest gaps
  calibration_pairs: 1000
  score: advantage
oracle:                  # ground truth for the oracle CPL row: the value-based score
  score: advantage
alg: cpl
alg_kwargs:
  filter: ignore-equal   # PLARE: equal labels masked out of the CPL loss
network:
  hidden: [256, 256]     # dropout left out: the paper's per task (0.4 drawer-open and plate-slide,
                         # 0.25 sweep-into and door-open) for PLARE; the others set budget C's 0.1
schedule:
  steps: 4000
  lr: 1.0e-3
trainer:
  batch: 64
  eval_every: 250        # 17 evaluation points of 25 episodes: an 8-point window fits
  eval_episodes: 25
methods:
  - name: plare
    schedule: {bc_steps: 2000, warmup: 400}
  - name: bc
    alg: bc
    network: {dropout: 0.1}
  - name: sft                        # CPL's SFT: BC on all segments, then the preferred only
    alg: sft
    network: {dropout: 0.1}
    schedule: {bc_steps: 2000}
  - name: oracle-cpl
    labels: oracle
    network: {dropout: 0.1}
    schedule: {bc_steps: 2000, warmup: 400}
  - name: oracle-cpl-task-dropout    # oracle CPL at PLARE's per-task dropout: like for like with
    labels: oracle                   # PLARE, so the two differ only in their labels
    schedule: {bc_steps: 2000, warmup: 400}
  - name: bc-task-dropout            # BC at the same per-task dropout
    alg: bc
  - name: rlvlmf                     # reward model (2000 updates), then 4000 IQL updates
    alg: rlvlmf
    network: {dropout: 0.1}
    alg_kwargs:
      filter: soft-equal             # PLARE's RL-VLM-F kept equal labels as 0.5
      reward_steps: 2000
      reward_hidden: "256,256"
      critic_hidden: "256,256"
      iql_batch: 1024                # 96 in the paper; at 4000 updates 1024 (RESULTS.md)
    schedule: {steps: 6000, lr: 3.0e-4}
report:
  window: 8
