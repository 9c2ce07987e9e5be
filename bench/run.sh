#!/usr/bin/env bash
# Rerun the benchmarks whose results live in this folder. Usage: bash bench/run.sh [TRACE]
# TRACE: a 400x640 trace recorded by avlib (default: the pipeline's hard trace). One thread each, so the
# numbers are per core; each result records the machine's load average and steps per CPU second, which
# other load on a shared machine barely moves.
set -euo pipefail
cd "$(dirname "$0")/.."
export PATH="$PWD/.venv/bin:$PATH"
TRACE="${1:-data/traces/synthetic/road1_dusk_glare}"
[ -d "$TRACE" ] || avlib traces synth "$TRACE" --road 1 --lighting dusk_glare --seconds 60 --size 400x640 --seed 1

# Environment steps/s and the per-step time split (bench/env_speed.jsonl).
for obs in cnn vit; do
  avlib bench env avlib/VistaLaneObstacle-v0 --trace "$TRACE" --obs "$obs" --steps 3000 --out bench/env_speed.jsonl
  avlib bench env avlib/VistaOvertake-v0 --trace "$TRACE" --obs "$obs" --steps 3000 --out bench/env_speed.jsonl
done
avlib bench env avlib/VistaLane-v0 --trace "$TRACE" --steps 3000 --out bench/env_speed.jsonl
avlib bench env avlib/RacecarLane-v0 --steps 3000 --out bench/env_speed.jsonl

# View-synthesis error against the true rendered view (bench/fidelity_<trace>.csv).
avlib bench fidelity "$TRACE" --frames 6 --out bench

# Training throughput of the protocol's six pairs, and PPO-CNN / A2C-CNN side by side with Stable-Baselines3
# (bench/train_speed.csv, bench/train_speed.md).
# Each at both precisions (bf16 helps only on CPUs with bfloat16 units, e.g. AMX).
for precision in fp32 bf16; do
  avlib bench train --env avlib/VistaLaneObstacle-v0 --trace "$TRACE" --algo ppo --model cnn --steps 256 --impl both --repeat 3 --threads 1 --precision "$precision" --out bench
  for pair in reinforce:cnn a2c:cnn ppo:cnn a2c:vit ppo:vit reinforce:cnn_authors a2c:cnn_authors; do
    avlib bench train --env avlib/VistaLaneObstacle-v0 --trace "$TRACE" --algo "${pair%:*}" --model "${pair#*:}" --steps 256 --schedule protocol --threads 1 --precision "$precision" --out bench
  done
  avlib bench train --env avlib/RacecarLane-v0 --algo a2c --model resnet50 --steps 192 --schedule protocol --threads 1 --precision "$precision" --out bench
done
# SAC and TD3 with the CNN beside SB3's (fp32; 100 of the 200 steps are gradient steps of seconds each on a CPU).
for algo in sac td3; do
  avlib bench train --env avlib/VistaLaneObstacle-v0 --trace "$TRACE" --algo "$algo" --model cnn --steps 200 --impl both --threads 1 --out bench
done

# Does the faster setting learn as well? PPO-CNN on VistaLane-v0, 3 seeds: avlib (bf16) and SB3 with 60 training
# episodes each (bench/learning/learning_ppo-cnn.*, ~20 min on 2 cores), then avlib (fp32) with 60 episodes next
# to SB3 with 5000 environment steps, about what avlib's 60 episodes take (learning_ppo-cnn_fp32_sb3-5000-steps.*,
# ~35 min).
avlib bench learning --env avlib/VistaLane-v0 --trace "$TRACE" --algo ppo --model cnn --episodes 60 --seeds 0 1 2 --precision bf16 --jobs 2 --out bench/learning
avlib bench learning --env avlib/VistaLane-v0 --trace "$TRACE" --algo ppo --model cnn --episodes 60 --seeds 0 1 2 --precision fp32 --sb3-steps 5000 --name ppo-cnn_fp32_sb3-5000-steps --jobs 2 --out bench/learning

# The real VISTA comparison needs the optional extra (make vista).
if python -c "import sys; from avlib.envs.vista_real.compat import available; sys.exit(0 if available()[0] else 1)"; then
  avlib bench fidelity "$TRACE" --against vista --out bench
  # Sim-to-sim transfer: the final CNN policies in avlib (both conventions) and in the real VISTA on the same
  # evaluation seeds (bench/transfer/; resumable: rerun with a larger --episodes to add episodes). Needs each run's
  # checkpoint, which the training stage keeps under data/checkpoints/ (not committed).
  for run in vista/reinforce-cnn/trial0 vista/ppo-cnn/trial0 vista/ppo-cnn/trial1 vista/a2c-cnn/trial0; do
    if [ -f "data/checkpoints/$run/checkpoint.pt" ]; then
      avlib bench transfer "data/runs/$run" --episodes 10 --out bench/transfer
    fi
  done
fi

# Readings of the paper before any learning (bench/readings/), and PPO's two update schedules (bench/ppo_schedule.*).
avlib bench readings --trace "$TRACE" --episodes 20 --out bench/readings
avlib bench readings --trace "$TRACE" --episodes 20 --setting authors --name authors --out bench/readings  # the authors' environment alone
avlib bench schedule --trace "$TRACE" --episodes 40 --out bench

# The gap explained: the authors' protocol (suite vista) with one factor at a time switched back to the top-level
# readings, and all of them (bench/ablation/ablation.*; avlib's CNN, and A2C's network setting with the authors').
# 38 runs of 100 rows; a 5-row run took ~29 s a row for PPO-CNN and for A2C-CNN (authors') on a loaded 2-core
# machine (load 7-8). Resumable: rerun to continue.
avlib bench ablation --trace "$TRACE" --algo ppo a2c --seeds 0 1 --rows 100 --jobs 2 --out bench/ablation

# Learning checks on the paper's tasks with the current defaults, against the baselines (bench/learning/).
avlib bench learning --env avlib/VistaLaneObstacle-v0 --trace "$TRACE" --algo ppo --model cnn --episodes 80 --seeds 0 1 2 --impl avlib --precision bf16 --baselines zero scripted avoider --jobs 2 --out bench/learning --name ppo-cnn_obstacle_paper-reward
avlib bench learning --env avlib/VistaLaneObstacle-v0 --trace "$TRACE" --algo ppo --model cnn --episodes 80 --seeds 0 1 2 --impl avlib --precision bf16 --env-kwargs '{"reward": "well_posed"}' --baselines zero scripted avoider --jobs 2 --out bench/learning --name ppo-cnn_obstacle_well-posed-reward
avlib bench learning --env avlib/RacecarLane-v0 --algo ppo --model cnn --episodes 40 --seeds 0 1 2 --impl avlib --precision bf16 --env-kwargs '{"max_episode_steps": 1000}' --baselines zero scripted --jobs 2 --out bench/learning --name ppo-cnn_racecar
# The overtaking task (fp32: bf16 is 8.6x slower on CPUs without bfloat16 units), against the scripted overtaker.
avlib bench learning --env avlib/VistaOvertake-v0 --trace "$TRACE" --algo ppo --model cnn --episodes 60 --seeds 0 1 2 --impl avlib --precision fp32 --baselines zero scripted lane_follower --jobs 2 --out bench/learning --name ppo-cnn_overtake
# SAC on the lane task (fp32), at a CPU-sized update rate: a batch of 64 every 4th step (the defaults, 256 every
# step, take 3.4 CPU s a step here). Under the paper's controller box the exploring actor leaves the steering-wheel
# limit within a step or two (one seed shows it); the steering-limit box keeps every action inside it, and PPO
# runs beside SAC with the same box.
avlib bench learning --env avlib/VistaLane-v0 --trace "$TRACE" --algo sac --model cnn --episodes 60 --seeds 0 --impl avlib --precision fp32 --set algos.sac.batch_size=64 --set algos.sac.train_freq=4 --baselines zero scripted --jobs 1 --out bench/learning --name sac-cnn_lane_controller-box
avlib bench learning --env avlib/VistaLane-v0 --trace "$TRACE" --algo sac --model cnn --episodes 60 --seeds 0 1 2 --impl avlib --precision fp32 --env-kwargs '{"action_box": "steering_limit"}' --set algos.sac.batch_size=64 --set algos.sac.train_freq=4 --baselines zero scripted --jobs 2 --out bench/learning --name sac-cnn_lane
avlib bench learning --env avlib/VistaLane-v0 --trace "$TRACE" --algo ppo --model cnn --episodes 60 --seeds 0 1 2 --impl avlib --precision fp32 --env-kwargs '{"action_box": "steering_limit"}' --baselines zero scripted --jobs 2 --out bench/learning --name ppo-cnn_lane_steering-limit-box
# The temperature's own learning rate (the SAC paper's 3e-4), then an initial temperature of 0.1 (pixel SAC's).
avlib bench learning --env avlib/VistaLane-v0 --trace "$TRACE" --algo sac --model cnn --episodes 60 --seeds 0 --impl avlib --precision fp32 --env-kwargs '{"action_box": "steering_limit"}' --set algos.sac.batch_size=64 --set algos.sac.train_freq=4 --set algos.sac.alpha_lr=3e-4 --baselines zero scripted --jobs 1 --out bench/learning --name sac-cnn_lane_alpha-lr
avlib bench learning --env avlib/VistaLane-v0 --trace "$TRACE" --algo sac --model cnn --episodes 60 --seeds 0 --impl avlib --precision fp32 --env-kwargs '{"action_box": "steering_limit"}' --set algos.sac.batch_size=64 --set algos.sac.train_freq=4 --set algos.sac.alpha_lr=3e-4 --set algos.sac.alpha=0.1 --baselines zero scripted --jobs 1 --out bench/learning --name sac-cnn_lane_alpha-0.1
# TD3 on the lane task at the same update rate and in the same box as SAC.
avlib bench learning --env avlib/VistaLane-v0 --trace "$TRACE" --algo td3 --model cnn --episodes 60 --seeds 0 1 2 --impl avlib --precision fp32 --env-kwargs '{"action_box": "steering_limit"}' --set algos.td3.batch_size=64 --set algos.td3.train_freq=4 --baselines zero scripted --jobs 2 --out bench/learning --name td3-cnn_lane
# The same with a uniform warm-up, as TD3's authors use: 1000 uniformly random steps before the first update (seed 0).
avlib bench learning --env avlib/VistaLane-v0 --trace "$TRACE" --algo td3 --model cnn --episodes 60 --seeds 0 --impl avlib --precision fp32 --env-kwargs '{"action_box": "steering_limit"}' --set algos.td3.batch_size=64 --set algos.td3.train_freq=4 --set algos.td3.warmup=uniform --set algos.td3.learning_starts=1000 --baselines zero scripted --jobs 1 --out bench/learning --name td3-cnn_lane_uniform-warmup
# The same with wider exploration noise, 0.3 of the half-range instead of the TD3 paper's 0.1 (seed 0).
avlib bench learning --env avlib/VistaLane-v0 --trace "$TRACE" --algo td3 --model cnn --episodes 60 --seeds 0 --impl avlib --precision fp32 --env-kwargs '{"action_box": "steering_limit"}' --set algos.td3.batch_size=64 --set algos.td3.train_freq=4 --set algos.td3.exploration_noise=0.3 --baselines zero scripted --jobs 1 --out bench/learning --name td3-cnn_lane_noise-0.3
# TD3 probes, seed 0, through a params copy (avlib train has no --set): the actions of a 15-episode run, then a
# 60-episode run at the TD3 paper's learning rate 1e-3 (its episodes.csv: learning/td3-cnn-vistalane-lr1e-3-seed0.csv).
TD3_DIR="$(mktemp -d)"
sed -e '/^  td3:/,/^  ddpg:/{s/batch_size: 256/batch_size: 64/;s/train_freq: 1/train_freq: 4/}' params.yaml > "$TD3_DIR/params.yaml"
[ "$(diff params.yaml "$TD3_DIR/params.yaml" | grep -c '^>')" = 2 ] || { echo "bench/run.sh: algos.td3 batch_size/train_freq not found in params.yaml; update the sed line" >&2; exit 1; }
for run in probe:15: lr1e-3:60:1e-3; do
  IFS=: read -r name episodes lr <<< "$run"
  avlib train --env avlib/VistaLane-v0 --trace "$TRACE" --algo td3 --model cnn --seed 0 --episodes "$episodes" ${lr:+--lr "$lr"} --out "$TD3_DIR/$name" --params "$TD3_DIR/params.yaml" --env-kwargs '{"action_box": "steering_limit"}' --precision fp32 --threads 1 --no-progress --device cpu
  python bench/policy_actions.py "$TD3_DIR/$name"
done
cp "$TD3_DIR/lr1e-3/episodes.csv" bench/learning/td3-cnn-vistalane-lr1e-3-seed0.csv
# SAC and TD3 on the obstacle task with the well-posed reward (where PPO-CNN learns), same box and update rate as on
# the lane task; PPO's own check at 80 episodes is learning_ppo-cnn_obstacle_well-posed-reward.*.
for algo in sac td3; do
  avlib bench learning --env avlib/VistaLaneObstacle-v0 --trace "$TRACE" --algo "$algo" --model cnn --episodes 60 --seeds 0 1 2 --impl avlib --precision fp32 --env-kwargs '{"reward": "well_posed", "action_box": "steering_limit"}' --set "algos.$algo.batch_size=64" --set "algos.$algo.train_freq=4" --baselines zero scripted avoider --jobs 2 --out bench/learning --name "$algo-cnn_obstacle_well-posed-reward"
done

# Recording stages in dvc.lock: dvc commit --force against avlib.lockfile.record (needs the smoke profile's copy,
# which `make reproduce PROFILE=smoke` builds).
if [ -f build/profile-smoke/dvc.lock ]; then
  bash bench/lock_speed.sh build/profile-smoke 3
  bash bench/lock_speed.sh build/profile-smoke 62
fi
