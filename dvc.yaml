# The pipeline: every table and figure of the paper from nothing.  `dvc repro` runs it; `dvc exp run -S profile=quick`
# runs every stage on a small budget. Each stage is a parameterized notebook executed by papermill; the executed
# notebook is kept as an output next to the stage's results.
stages:
  trace_prep:
    cmd:
      - mkdir -p data/notebooks
      - papermill --no-progress-bar notebooks/00_trace_prep.ipynb data/notebooks/00_trace_prep.ipynb -p out_dir data/traces/synthetic
    deps:
      - notebooks/00_trace_prep.ipynb
      - avlib/envs/vista
    params:
      - profile
      - profiles
      - traces
    outs:
      - data/traces/synthetic
      - data/notebooks/00_trace_prep.ipynb

  train_vista:
    matrix:
      exp: ${experiments.vista}
      trial: ${protocol.trials}
    cmd:
      - mkdir -p data/runs/vista/${item.exp.algo}-${item.exp.model}/trial${item.trial}
      - >-
        papermill --no-progress-bar notebooks/10_train_vista.ipynb
        data/runs/vista/${item.exp.algo}-${item.exp.model}/trial${item.trial}/train.ipynb
        -p algo ${item.exp.algo} -p model ${item.exp.model} -p lr ${item.exp.lr} -p trial ${item.trial}
        -p out_dir data/runs/vista/${item.exp.algo}-${item.exp.model}/trial${item.trial}
    deps:
      - notebooks/10_train_vista.ipynb
      - avlib
      - data/traces/synthetic
    params:
      - profile
      - profiles
      - protocol.eval_episodes
      - protocol.eval_seed_offset
      - protocol.checkpoint_every
      - envs.vista
      - traces.hard_trace
      - algos.${item.exp.algo}
      - models.${item.exp.model}
      - models.init_sigma
      - models.min_sigma
      - models.clip_grad
      - models.precision
    outs:
      - data/runs/vista/${item.exp.algo}-${item.exp.model}/trial${item.trial}

  train_racecar:
    matrix:
      exp: ${experiments.racecar}
      trial: ${protocol.trials}
    cmd:
      - mkdir -p data/runs/racecar/${item.exp.algo}-${item.exp.model}/trial${item.trial}
      - >-
        papermill --no-progress-bar notebooks/20_train_racecar.ipynb
        data/runs/racecar/${item.exp.algo}-${item.exp.model}/trial${item.trial}/train.ipynb
        -p algo ${item.exp.algo} -p model ${item.exp.model} -p lr ${item.exp.lr} -p trial ${item.trial}
        -p out_dir data/runs/racecar/${item.exp.algo}-${item.exp.model}/trial${item.trial}
    deps:
      - notebooks/20_train_racecar.ipynb
      - avlib
    params:
      - profile
      - profiles
      - protocol.eval_episodes
      - protocol.eval_seed_offset
      - protocol.checkpoint_every
      - envs.racecar
      - algos.${item.exp.algo}
      - models.${item.exp.model}
      - models.init_sigma
      - models.min_sigma
      - models.clip_grad
      - models.precision
    outs:
      - data/runs/racecar/${item.exp.algo}-${item.exp.model}/trial${item.trial}

  baselines:  # reference lines of every figure and table: zero action and scripted drivers on the evaluation seeds
    cmd: avlib baselines --out data/baselines
    deps:
      - avlib/baselines.py
      - avlib/commands/baselines.py
      - avlib/envs
      - data/traces/synthetic
    params:
      - profile
      - profiles
      - protocol.eval_episodes
      - protocol.eval_seed_offset
      - envs
      - traces.hard_trace
    outs:
      - data/baselines

  analysis:
    cmd:
      - mkdir -p data/notebooks
      - >-
        papermill --no-progress-bar notebooks/30_analysis.ipynb data/notebooks/30_analysis.ipynb
        -p runs_dir data/runs -p out_dir data/analysis -p baselines_dir data/baselines
    deps:
      - notebooks/30_analysis.ipynb
      - avlib/analysis
      - avlib/baselines.py
      - data/runs
      - data/baselines
    params:
      - analysis
      - experiments
    outs:
      - data/analysis/tables
      - data/notebooks/30_analysis.ipynb
    metrics:
      - data/analysis/metrics.json:
          cache: false
    plots:
      - data/analysis/curves.csv:
          cache: false
          x: episode
          y: eval_return_mean

  paper:
    cmd:
      - mkdir -p data/notebooks
      - papermill --no-progress-bar notebooks/40_paper.ipynb data/notebooks/40_paper.ipynb -p runs_dir data/runs -p analysis_dir data/analysis -p out_dir paper
    deps:
      - notebooks/40_paper.ipynb
      - avlib
      - data/runs
      - data/analysis/tables
      - data/analysis/metrics.json
      - data/analysis/curves.csv
    params:
      - profile
    outs:  # not cached: the paper's figures and tables are committed with the source
      - paper/figures:
          cache: false
      - paper/tables:
          cache: false
      - paper/videos:
          cache: false
      - paper/README.md:
          cache: false
      - data/notebooks/40_paper.ipynb
