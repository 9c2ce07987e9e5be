# The pipeline: every table and figure of the paper from nothing. `make reproduce` (avlib reproduce) runs it with the
# training trials in parallel and records each stage here; `dvc repro` runs it one stage at a time;
# `make reproduce PROFILE=quick` runs every stage on a small budget in build/profile-quick. Each stage is a
# parameterized notebook executed by papermill; the executed notebook is kept as an output next to its results.
stages:
  trace_prep:
    cmd:
      - mkdir -p data/notebooks
      - papermill --no-progress-bar --log-output notebooks/00_trace_prep.ipynb data/notebooks/00_trace_prep.ipynb -p out_dir data/traces/synthetic
    deps:
      - notebooks/00_trace_prep.ipynb
      - avlib/__init__.py
      - avlib/config.py  # the schema of params.yaml, and what it imports:
      - avlib/schema.py
      - avlib/paths.py
      - avlib/io.py
      - avlib/folders.py
      - avlib/names.py
      - avlib/algos/__init__.py
      - avlib/algos/config.py
      - avlib/models/__init__.py
      - avlib/models/config.py
      - avlib/analysis/__init__.py
      - avlib/analysis/config.py
      - avlib/envs/__init__.py
      - avlib/envs/tasks.py
      - avlib/envs/racecar/__init__.py
      - avlib/envs/racecar/config.py
      - avlib/envs/vista/__init__.py
      - avlib/envs/vista/config.py
      - avlib/stages/__init__.py
      - avlib/stages/trace_prep.py
      - avlib/envs/vista
    params:
      - profile
      - profiles.${profile}
      - traces
    outs:
      - data/traces/synthetic
      - data/notebooks/00_trace_prep.ipynb

  # Training: one stage group, a matrix over every configuration of params.yaml (experiments: task, suite, algorithm,
  # network, learning rate) x trial slots, so a new configuration, suite or task adds no stage text. `avlib reproduce`
  # runs them one per core and records them with `dvc commit`; `dvc repro` runs them one at a time. Each depends on
  # the modules a run imports (every task's simulator: the task registry reads both) and on its own task's settings
  # and the active profile's values only, so an edit elsewhere (the analysis, another task's settings, another
  # profile) leaves trained runs up to date.
  train:
    matrix:
      exp: ${experiments}
      trial: ${protocol.trials}
    cmd:
      - mkdir -p data/runs/${item.exp.suite}/${item.exp.algo}-${item.exp.model}/trial${item.trial}
      - >-
        papermill --no-progress-bar --log-output notebooks/10_train.ipynb
        data/runs/${item.exp.suite}/${item.exp.algo}-${item.exp.model}/trial${item.trial}/train.ipynb
        -p suite ${item.exp.suite} -p algo ${item.exp.algo} -p model ${item.exp.model} -p lr ${item.exp.lr} -p trial ${item.trial}
        -p out_dir data/runs/${item.exp.suite}/${item.exp.algo}-${item.exp.model}/trial${item.trial}
    deps:
      - notebooks/10_train.ipynb
      - avlib/__init__.py
      - avlib/config.py
      - avlib/schema.py
      - avlib/paths.py
      - avlib/io.py
      - avlib/folders.py
      - avlib/seeding.py
      - avlib/stages/__init__.py
      - avlib/stages/train.py
      - avlib/rollout.py
      - avlib/video.py
      - avlib/names.py  # display names, read from the registries (the schema imports it through the analysis config)
      - avlib/analysis/__init__.py  # the schema of params.yaml's analysis block, read by every stage
      - avlib/analysis/config.py
      - avlib/train
      - avlib/algos/__init__.py
      - avlib/algos/base.py
      - avlib/algos/buffer.py
      - avlib/algos/config.py
      - avlib/algos/returns.py
      - avlib/algos/on_policy.py
      - avlib/algos/off_policy.py
      - avlib/algos/replay_buffer.py
      - avlib/algos/${item.exp.algo}.py
      - avlib/models/__init__.py
      - avlib/models/config.py
      - avlib/models/layers.py
      - avlib/models/actor_q.py
      - avlib/models/policy.py
      - avlib/models/${item.exp.model}.py
      - avlib/envs
      # the trace's recipe (recorder digest and settings), not its frames, which differ in the last bit between
      # CPUs (avlib.envs.vista.recorder.RECIPE_FILE): committed runs stay up to date on a fresh clone elsewhere
      - data/traces/synthetic/${traces.hard_trace}/recipe.json
    params:
      - profile
      - profiles.${profile}
      - suites.${item.exp.suite}.episodes.${profile}
      - suites.${item.exp.suite}.overrides
      - protocol
      - algos.${item.exp.algo}
      - models.${item.exp.model}
      - models.init_sigma
      - models.min_sigma
      - models.clip_grad
      - models.precision
      - models.head
      - models.authors_head
      - envs.${item.exp.task}
      - traces.hard_trace
    outs:  # committed with the source; the checkpoint lives in data/checkpoints (avlib.paths.pipeline_checkpoint)
      - data/runs/${item.exp.suite}/${item.exp.algo}-${item.exp.model}/trial${item.trial}:
          cache: false

  baselines:  # reference lines of every figure and table: zero action and scripted drivers on the evaluation seeds
    cmd: avlib baselines --out data/baselines
    deps:
      - avlib/cli.py
      - avlib/commands/__init__.py
      - avlib/commands/baselines.py
      - avlib/baselines.py
      - avlib/__init__.py
      - avlib/config.py  # the schema of params.yaml, and what it imports:
      - avlib/schema.py
      - avlib/paths.py
      - avlib/io.py
      - avlib/folders.py
      - avlib/names.py
      - avlib/algos/__init__.py
      - avlib/algos/config.py
      - avlib/models/__init__.py
      - avlib/models/config.py
      - avlib/analysis/__init__.py
      - avlib/analysis/config.py
      - avlib/envs/__init__.py
      - avlib/envs/tasks.py
      - avlib/envs/racecar/__init__.py
      - avlib/envs/racecar/config.py
      - avlib/envs/vista/__init__.py
      - avlib/envs/vista/config.py
      - avlib/columns.py
      - avlib/seeding.py
      - avlib/video.py
      - avlib/train  # the learners' episode loop and environments, which the baselines share
      - avlib/algos/base.py
      - avlib/algos/buffer.py
      - avlib/algos/on_policy.py
      - avlib/algos/returns.py
      - avlib/models/layers.py
      - avlib/models/policy.py
      - avlib/envs
      - data/traces/synthetic/${traces.hard_trace}/recipe.json  # as the training stages
    params:
      - profile
      - profiles.${profile}
      - protocol.eval_episodes
      - protocol.eval_seed_offset
      - envs
      - suites
      - experiments
      - traces.hard_trace
    outs:  # committed with the source (small CSVs), so a fresh clone need not rerun them
      - data/baselines:
          cache: false

  analysis:
    cmd:
      - mkdir -p data/notebooks
      - >-
        papermill --no-progress-bar notebooks/30_analysis.ipynb data/notebooks/30_analysis.ipynb
        -p runs_dir data/runs -p out_dir data/analysis -p baselines_dir data/baselines
      - python -m avlib.notebook_tidy data/notebooks/30_analysis.ipynb  # no timings: same inputs, same bytes
    deps:
      - notebooks/30_analysis.ipynb
      - avlib/__init__.py
      - avlib/config.py  # the schema of params.yaml, and what it imports:
      - avlib/schema.py
      - avlib/paths.py
      - avlib/io.py
      - avlib/folders.py
      - avlib/names.py
      - avlib/algos/__init__.py
      - avlib/algos/config.py
      - avlib/models/__init__.py
      - avlib/models/config.py
      - avlib/analysis/__init__.py
      - avlib/analysis/config.py
      - avlib/envs/__init__.py
      - avlib/envs/tasks.py
      - avlib/envs/racecar/__init__.py
      - avlib/envs/racecar/config.py
      - avlib/envs/vista/__init__.py
      - avlib/envs/vista/config.py
      - avlib/stages/__init__.py
      - avlib/stages/analysis.py
      - avlib/notebook_tidy.py
      - avlib/analysis
      - avlib/columns.py
      - avlib/plots.py
      - avlib/spread.py
      - avlib/wording.py
      - data/runs
      - data/baselines
    params:
      - analysis
      - suites
      - experiments
    outs:
      - data/analysis/tables
      - data/notebooks/30_analysis.ipynb
      - data/analysis/curves.csv:  # the trials' mean per configuration (the figures); dvc plots: see the end
          cache: false
    metrics:
      - data/analysis/metrics.json:  # committed, so `dvc metrics show` answers on a fresh clone
          cache: false

  paper:
    cmd:
      - mkdir -p data/notebooks
      - papermill --no-progress-bar notebooks/40_paper.ipynb data/notebooks/40_paper.ipynb -p runs_dir data/runs -p analysis_dir data/analysis -p out_dir paper
      - python -m avlib.notebook_tidy data/notebooks/40_paper.ipynb
    deps:
      - notebooks/40_paper.ipynb
      - avlib/__init__.py
      - avlib/config.py  # the schema of params.yaml, and what it imports:
      - avlib/schema.py
      - avlib/paths.py
      - avlib/io.py
      - avlib/folders.py
      - avlib/names.py
      - avlib/algos/__init__.py
      - avlib/algos/config.py
      - avlib/models/__init__.py
      - avlib/models/config.py
      - avlib/analysis/__init__.py
      - avlib/analysis/config.py
      - avlib/envs/__init__.py
      - avlib/envs/tasks.py
      - avlib/envs/racecar/__init__.py
      - avlib/envs/racecar/config.py
      - avlib/envs/vista/__init__.py
      - avlib/envs/vista/config.py
      - avlib/stages/__init__.py
      - avlib/stages/paper.py
      - avlib/notebook_tidy.py
      - avlib/analysis
      - avlib/columns.py
      - avlib/plots.py
      - avlib/spread.py
      - avlib/wording.py
      - avlib/video.py
      - data/runs
      - data/analysis/tables
      - data/analysis/metrics.json
      - data/analysis/curves.csv
      - bench/transfer/episodes.csv  # the README's sim-to-sim section (avlib bench transfer, committed)
    params:
      - profile
      - experiments  # whose evaluation videos it copies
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

# `dvc plots show` (or `--json` offline: the HTML page loads vega from a CDN): the evaluation return per episode of
# trial slot 0 of each configuration of the paper's suites, one line per configuration, from the committed runs, so
# it draws on a fresh clone.
plots:
  - vista_eval_return:
      title: "vista (the authors' protocol): the logged return per row (A2C: per update), trial 0 of each configuration run so far"
      x: episode
      y:
        data/runs/vista/a2c-cnn_authors/trial0/episodes.csv: eval_return
  - vista_text_eval_return:
      title: "vista_text: evaluation return per episode, trial 0 of each configuration"
      x: episode
      y:
        data/runs/vista_text/reinforce-cnn/trial0/episodes.csv: eval_return
        data/runs/vista_text/a2c-cnn/trial0/episodes.csv: eval_return
        data/runs/vista_text/ppo-cnn/trial0/episodes.csv: eval_return
        data/runs/vista_text/a2c-vit/trial0/episodes.csv: eval_return
        data/runs/vista_text/ppo-vit/trial0/episodes.csv: eval_return
  - vista_well_posed_eval_return:
      title: "vista_well_posed: evaluation return per episode, trial 0 of each configuration"
      x: episode
      y:
        data/runs/vista_well_posed/reinforce-cnn/trial0/episodes.csv: eval_return
        data/runs/vista_well_posed/a2c-cnn/trial0/episodes.csv: eval_return
        data/runs/vista_well_posed/ppo-cnn/trial0/episodes.csv: eval_return
  - racecar_eval_return:
      title: "racecar: evaluation return per episode, trial 0"
      x: episode
      y:
        data/runs/racecar/a2c-resnet50/trial0/episodes.csv: eval_return
