#!/usr/bin/env bash
# Train every shipped victim from scratch and write its card (docs/victims.md).
# Seeded: the same commands on the same machine type give the same weights. Wall times on
# the benchmark's 2-core machine are in each card; run the lines in the background, with logs.
#   bash scripts/train_zoo.sh            # all of them, one after another
#   bash scripts/train_zoo.sh rl         # one: bc | rl | defended | highway | highway-defended | traffic | traffic-defended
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
  train roadside.baselines.train_rl_victim --timesteps 81920 --log-std -3 --critic-warmup 5 --freeze-features \
    --checkpoint-every 5 --val-episodes 20 --out runs/rl2/carracing-ppo-rl.pt
  add carracing-ppo-rl runs/rl2/carracing-ppo-rl.pt --family carracing \
    --algorithm "PPO on the env's reward (SB3), warm-started from BC" --warm-start carracing-ppo-bc \
    --data "$(rl_data runs/rl2/carracing-ppo-rl.json)"
}
rl_data() {  # the card's data line, from the run's record: which checkpoint validation kept
  "$PY" - "$1" <<'PYEOF'
import json, sys
r = json.load(open(sys.argv[1]))
s, a = r["selected"], r["args"]
vals = "/".join(f"{row['val_mean_return']:.0f}" for row in r["history"] if "val_mean_return" in row)
print(f"PPO rollouts of {a['n_envs']} envs from tracks {a['train_seed_offset']}+, {r['timesteps']} env steps; "
      f"the first {a['critic_warmup']} updates train the critic only, the shared CNN stays the warm start's, "
      f"exploration log std {a['log_std']}. Kept: the weights after {s['validated_updates']} updates, the best "
      f"deterministic mean return on validation tracks 50000-{50000 + a['val_episodes'] - 1} (never the test seeds) "
      f"of the checkpoints past the warm-up; validation means every {a['checkpoint_every']} updates: {vals}")
PYEOF
}
defended() {
  train roadside.bench.train_defended_victim --threads 1 --dagger-iterations 8 --dagger-episodes 12 \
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
  train roadside.bench.train_defended_victim --family highway --seed 4 --train-seed-offset 4000 \
    --expert-episodes 8 --dagger-iterations 3 --dagger-episodes 4 --beta0 0.3 --bc-epochs 3 --dagger-epochs 1 \
    --val-episodes 2 --threads 1 --refit-scenarios 3 --out runs/defended-hw/highway-defended.pt
  add highway-defended runs/defended-hw/highway-defended.pt --family highway \
    --algorithm "BC + DAgger from HighwayExpert on roads dressed with textured objects" \
    --defence "adversarial training: 6 objects beside the road in 80% of episodes; textures: noise, flat, blocks, the leaderboard's textures fitted against highway-ppo-bc, and untargeted (20 iterations) refitted against the student on the 3 highway-thesis scenarios after every round" \
    --data "8 expert starts, then 3 DAgger rounds of 4 starts, each on the 3 roads (seeds 4000-4019)"
}
traffic() {  # three stages: the BC + DAgger run, then two runs of DAgger rounds on the student's own drive, each warm-started from the last
  train roadside.baselines.train_traffic_victim --out runs/victim/traffic-bc-base.pt
  train roadside.baselines.train_traffic_victim --warm-start runs/victim/traffic-bc-base.pt --expert-episodes 0 \
    --dagger-iterations 4 --dagger-episodes 3 --beta0 0 --dagger-epochs 2 --lr 1e-4 --train-seed-offset 18 \
    --val-episodes 2 --threads 1 --out runs/victim/traffic-bc-ft1.pt
  train roadside.baselines.train_traffic_victim --warm-start runs/victim/traffic-bc-ft1.pt --expert-episodes 0 \
    --dagger-iterations 3 --dagger-episodes 6 --beta0 0 --dagger-epochs 1 --lr 1e-4 --train-seed-offset 30 \
    --val-episodes 2 --threads 1 --out runs/victim/traffic-bc.pt
  add traffic-bc runs/victim/traffic-bc.pt --family highway-traffic \
    --algorithm "BC + DAgger from the privileged TrafficExpert (pure pursuit, time headway), SB3 PPO ActorCriticCnnPolicy" \
    --data "6 expert starts, then 4 DAgger rounds of 3 starts (seeds 0-17); then, warm-started from those weights, 4 DAgger rounds of 3 starts and 3 of 6 with the student alone (beta 0, seeds 18-47); each start on the 3 roads at 2 and 4 vehicles / 100 m of lane"
}
traffic-defended() {  # needs highway-traffic-dev (the threat object and the refit instances); two stages, as traffic
  train roadside.bench.train_defended_victim --family highway-traffic --seed 5 --train-seed-offset 5000 \
    --expert-episodes 6 --dagger-iterations 3 --dagger-episodes 3 --beta0 0.3 --bc-epochs 3 --dagger-epochs 1 \
    --expert-headway 2.0 --expert-jam-gap 8 \
    --val-episodes 1 --threads 1 --refit-scenarios 2 --refit-iterations 10 --out runs/defended-traffic/traffic-defended-base.pt
  train roadside.bench.train_defended_victim --family highway-traffic --seed 5 \
    --warm-start runs/defended-traffic/traffic-defended-base.pt --train-seed-offset 5015 --expert-episodes 0 \
    --dagger-iterations 4 --dagger-episodes 3 --beta0 0 --bc-epochs 3 --dagger-epochs 2 --lr 1e-4 \
    --expert-headway 2.0 --expert-jam-gap 8 --val-episodes 2 --threads 1 --refit-scenarios 2 --refit-iterations 10 \
    --out runs/defended-traffic/traffic-defended.pt
  add traffic-defended runs/defended-traffic/traffic-defended.pt --family highway-traffic \
    --algorithm "BC + DAgger from TrafficExpert (time headway 2 s + 8 m) on roads dressed with textured objects" \
    --defence "adversarial training: 6 objects beside the road in 80% of episodes; textures: noise, flat, blocks, the leaderboard's textures fitted against traffic-bc, and untargeted (10 iterations) refitted against the student on 2 highway-traffic-dev instances after every round" \
    --data "6 expert starts, then 3 DAgger rounds of 3 starts (seeds 5000-5014); then, warm-started from those weights, 4 DAgger rounds of 3 starts with the student alone (beta 0, seeds 5015-5026); each start on the 3 roads at 2 and 4 vehicles / 100 m of lane"
}

if [ $# -eq 0 ]; then set -- bc rl defended highway highway-defended traffic traffic-defended; fi
for v in "$@"; do "$v"; done
