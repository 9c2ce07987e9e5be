#!/usr/bin/env bash
# The Table 1 rows whose authors' networks are GPU jobs: PPO with the authors' CNN (cnn_authors), A2C and PPO with
# the authors' AC-ViT (vit_authors), each under the paper suite's settings (suites.vista.overrides: the authors'
# protocol), 4 trials at once on one GPU. On a CPU these rows run with avlib's smaller networks instead
# (params.yaml experiments: ppo-cnn, a2c-vit, ppo-vit, labelled as substitutes in every table and figure).
#
# Usage: bash bench/gpu/table1_authors_networks.sh [ROWS] [OUT]
#   ROWS: rows per run (default 250, the paper's budget); a device check of the cost: 5.
#   OUT:  where the run folders go (default data/runs/vista_gpu); each holds episodes.csv and run.json, whose
#         timings give seconds per row on that GPU.
# Then, to put a finished row into Table 1: move its four trial folders to data/runs/vista/<algo>-<model>/, set
# its model in params.yaml experiments (drop its substitute_for), and `dvc commit` the stages
# (`avlib reproduce --plan` lists them as committed runs, kept).
set -euo pipefail
cd "$(dirname "$0")/../.."
ROWS="${1:-250}"
OUT="${2:-data/runs/vista_gpu}"
TRACE=data/traces/synthetic/road1_dusk_glare
[ -d "$TRACE" ] || avlib traces synth "$TRACE" --road 1 --lighting dusk_glare --seconds 60 --size 400x640 --seed 1
python -c "import torch, sys; sys.exit(0 if torch.cuda.is_available() else 'no CUDA device: this script is a GPU job')"
for row in ppo:cnn_authors:5e-5 a2c:vit_authors:5e-6 ppo:vit_authors:5e-6; do
  IFS=: read -r algo model lr <<<"$row"
  for seed in 0 1 2 3; do
    run="$OUT/$algo-$model/trial$seed"
    mkdir -p "$OUT/$algo-$model"
    resume=(); [ -f "$run/checkpoint.pt" ] && resume=(--resume)
    avlib train --suite vista --env avlib/VistaLaneObstacle-v0 --algo "$algo" --model "$model" --lr "$lr" \
      --seed "$seed" --episodes "$ROWS" --trace "$TRACE" --device cuda --threads 1 --no-progress \
      --out "$run" "${resume[@]}" > "$run.log" 2>&1 &
  done
  wait
  python - "$OUT/$algo-$model" <<'PY'
import json, pathlib, sys
for meta in sorted(pathlib.Path(sys.argv[1]).glob("trial*/run.json")):
    d = json.loads(meta.read_text())
    done, wall = d["episodes_done"], d["timings"]["wall_s"]
    print(f"{meta.parent}: {done} rows, {wall:.0f} s, {wall / max(done, 1):.1f} s a row")
PY
done
