#!/bin/bash
# The colder training policy on Turn on TV with oracle:0.3 (docs/results/critic-quality.md); run from the repository root.
export VIAS_CACHE_DIR=${VIAS_CACHE_DIR:-$(mktemp -d)}
for seed in 0 1 2; do
  vias train --task turn-on-tv --method tdqn-vias --critic oracle:0.3 --seed $seed --steps 5000 \
    --eval-every 1000 --eval-episodes 30 --protocol paper --temperature 0.03 --batch-size 64 \
    --out runs/lead-tv03/t003/seed$seed --quiet
done
