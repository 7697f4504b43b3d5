#!/usr/bin/env bash
# Train every shipped victim from scratch and write its card (docs/victims.md).
# Seeded: the same commands on the same machine type give the same weights. Wall times on
# the benchmark's 2-core machine are in each card; run the lines in the background, with logs.
#   bash scripts/train_zoo.sh            # all of them, one after another
#   bash scripts/train_zoo.sh rl         # one: bc | rl | defended | highway | highway-defended
#   CARD_ONLY=1 bash scripts/train_zoo.sh rl   # the weights exist: test them and write the card
set -euo pipefail
cd "$(dirname "$0")/.."
PY=${PY:-.venv/bin/python}
add() { "$PY" -m roadside.baselines.evaluation "$@"; }
train() { if [ -z "${CARD_ONLY:-}" ]; then "$PY" -m "$@"; fi; }  # CARD_ONLY=1: only test and write the cards

bc() {
  train roadside.baselines.train_victim --threads 1 --dagger-iterations 8 --dagger-episodes 12 \
    --beta0 0.3 --dagger-epochs 1 --out runs/victim2/carracing-ppo-bc.pt
  add carracing-ppo-bc runs/victim2/carracing-ppo-bc.pt --family carracing \
    --data "30 expert episodes, then 8 DAgger rounds of 12 episodes (tracks 0-125)"
}
rl() {  # needs carracing-ppo-bc in the zoo (its warm start)
  train roadside.baselines.train_rl_victim --timesteps "${RL_TIMESTEPS:-59392}" --out runs/rl/carracing-ppo-rl.pt
  add carracing-ppo-rl runs/rl/carracing-ppo-rl.pt --family carracing \
    --algorithm "PPO on the env's reward (SB3), warm-started from BC" --warm-start carracing-ppo-bc \
    --data "PPO rollouts of 4 envs from tracks 20000+, ${RL_TIMESTEPS:-59392} env steps"
}
defended() {
  train roadside.baselines.train_defended_victim --threads 1 --dagger-iterations 8 --dagger-episodes 12 \
    --beta0 0.3 --dagger-epochs 1 --out runs/defended/carracing-defended.pt
  add carracing-defended runs/defended/carracing-defended.pt --family carracing \
    --algorithm "BC + DAgger from the privileged expert on roads dressed with textured objects" \
    --defence "adversarial training: 6 objects of the threat model's size beside the road in 80% of episodes; textures: noise, flat, blocks, the leaderboard's textures fitted against carracing-ppo-bc, and untargeted (20 iterations) refitted against the student on 4 carracing-dev instances after every round" \
    --data "30 expert episodes, then 8 DAgger rounds of 12 episodes (tracks 3000-3125)"
}
highway() {
  train roadside.baselines.train_highway_victim --out runs/hw/highway-ppo-bc.pt
  add highway-ppo-bc runs/hw/highway-ppo-bc.pt --family highway \
    --algorithm "BC + DAgger from HighwayExpert (pure pursuit), SB3 PPO ActorCriticCnnPolicy" \
    --data "8 expert starts, then 3 DAgger rounds of 4 starts, each on the 3 roads (seeds 0-19)"
}
highway-defended() {
  train roadside.baselines.train_defended_victim --family highway --seed 4 --train-seed-offset 4000 \
    --expert-episodes 8 --dagger-iterations 3 --dagger-episodes 4 --beta0 0.3 --bc-epochs 3 --dagger-epochs 1 \
    --val-episodes 2 --threads 1 --refit-scenarios 3 --out runs/defended-hw/highway-defended.pt
  add highway-defended runs/defended-hw/highway-defended.pt --family highway \
    --algorithm "BC + DAgger from HighwayExpert on roads dressed with textured objects" \
    --defence "adversarial training: 6 objects beside the road in 80% of episodes; textures: noise, flat, blocks, the leaderboard's textures fitted against highway-ppo-bc, and untargeted (20 iterations) refitted against the student on the 3 highway-thesis scenarios after every round" \
    --data "8 expert starts, then 3 DAgger rounds of 4 starts, each on the 3 roads (seeds 4000-4019)"
}

if [ $# -eq 0 ]; then set -- bc rl defended highway highway-defended; fi
for v in "$@"; do "$v"; done
