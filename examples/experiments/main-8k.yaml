# The main table at 8000 updates of examples/experiments/RESULTS.md ("The main table at 8000
# updates", issue 24): PLARE against BC, SFT, CPL on oracle labels and RL-VLM-F on the same
# labels, 3 seeds, every method at PLARE's per-task dropout (the program's default for the
# task), the oracle's V the best of 5 expert rollouts at the states where the expert's own
# rollout fails, and the noisy teacher calibrated against that oracle. drawer-open here; the
# other tasks set the task and the paper's VLM rates for it (algorithm.md G):
#   plare run examples/experiments/main-8k.yaml --out out/main8k-drawer-open
#   plare run examples/experiments/main-8k.yaml --set task=door-open \
#     --set teacher.accuracy=0.7001 --set teacher.equal_rate=0.1032 --out out/main8k-door-open
#   (plate-slide 0.8067 / 0.3553, sweep-into 0.6942 / 0.1141). Rerunning a command resumes it.
# The stages are the commands of RESULTS.md's rows (the same data, labels and training options;
# BC reads the teacher's store of the same pairs where RESULTS.md's BC row read the oracle's).
# The IQL reference (1 seed) is the plare train command RESULTS.md gives.
task: drawer-open
seed: 1                  # the dataset's and the labels' seed
seeds: [1, 2, 3]
dataset:
  episodes: 200          # the task's default behaviour mixture
labels:
  pairs: 2000
  segment_length: 64
teacher:
  name: noisy
  accuracy: 0.7002
  equal_rate: 0.0303
  equal_model: mix
  calibration_pairs: 1000
  score: advantage
  value_rollouts: 4      # V: the best of the expert's rollout and 4 noisy ones ...
  value_noise: 0.3
  value_rollouts_at: failures   # ... only where the expert's own rollout fails
oracle:
  score: advantage
  value_rollouts: 4
  value_noise: 0.3
  value_rollouts_at: failures
alg: cpl
alg_kwargs:
  filter: ignore-equal   # PLARE: equal labels masked out of the CPL loss
network:
  hidden: [256, 256]     # dropout: the task's default, PLARE's (0.4 drawer-open and plate-slide,
                         # 0.25 door-open and sweep-into), for every method
schedule:
  steps: 8000
  lr: 1.0e-3
trainer:
  batch: 64
  eval_every: 250        # 33 evaluation points of 25 episodes
  eval_episodes: 25
methods:
  - name: plare
    schedule: {bc_steps: 2000, warmup: 400}
  - name: bc
    alg: bc
  - name: sft                        # BC on all segments, then on the preferred ones only
    alg: sft
    schedule: {bc_steps: 2000}
  - name: oracle-cpl
    labels: oracle
    schedule: {bc_steps: 2000, warmup: 400}
  - name: rlvlmf                     # reward model (2000 updates), then 8000 IQL updates
    alg: rlvlmf
    alg_kwargs:
      filter: soft-equal
      reward_steps: 2000
      reward_hidden: "256,256"
      critic_hidden: "256,256"
      iql_batch: 1024
    schedule: {steps: 10000, lr: 3.0e-4}
report:
  window: 8
