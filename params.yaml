# Every experiment parameter of the compendium. Pure data: avlib/config.py is its schema and
# `avlib params check` validates it. DVC stages declare the keys they read.

# Protocol profile: paper (the published budget), quick (every table and figure, small budget) or smoke (tests).
profile: paper
profiles:
  paper:
    seeds: [0, 1, 2, 3]
    trace_seconds: 60.0
    max_episode_steps: null           # the environments' own time limits (envs.*.max_episode_steps)
  quick:                              # every table and figure in well under an hour on a 2-core CPU
    seeds: [0, 1]
    trace_seconds: 20.0
    max_episode_steps: 100
  smoke:
    seeds: [0, 1]
    trace_seconds: 10.0               # the shortest drive that holds the obstacle 50-60 m ahead with room to pass it
    max_episode_steps: 60

# The suites: sets of runs analysed together, each on one task (the task its experiments name)
# with task overrides, an episode budget per profile and a convergence bar. Converged = the rolling mean stays at
# or above the bar (paper: "consistently 100 or more", a VISTA return). Rule for other reward scales: the same
# fraction of a scripted driver's return as 100 is of VISTA's scripted lane follower (mean 143.6 over 20
# obstacle-task episodes): 100 / 143.6 = 0.696. Runs go to data/runs/<suite>; adding a suite here and its
# configurations to experiments is all it takes to train and analyse it. The title names it in tables and figures.
suites:
  vista:                              # the paper's VISTA rows (Table 1), as the authors' scripts ran them (README)
    title: VISTA
    episodes: {paper: 250, quick: 6, smoke: 2}
    convergence_bar: 100.0
    overrides:                        # the authors' scripts (DRIVE-Sim 19f694e vista_nautilus/, ../README "Readings")
      env:
        collision_denominator: buffered   # helper.py my_reward_fn: the overlap over the buffered box's area
        reward_floor: 0.0                 # helper.py (from 2cff9ca): no step negative
        start_seed: 47                    # world.set_seed(47) before every reset: one start, the obstacle still varies
        rotation_limit: heading           # VISTA 2.0.6's default terminal condition, |yaw| > pi/10
        max_episode_steps: null           # while-not-done loops: no step cap
      models:
        head: authors                     # mu = 0.125 tanh, sigma = 0.1 sigmoid + 0.005 (REINFORCE 0.01 sigmoid + 0.005)
        clip_grad: [vit, vit_authors]     # the A2C ViT script clips at 2.0; grad_clip below decides per algorithm
      algos:
        reinforce: {max_transitions: 300, grad_clip: always, max_grad_norm: 100.0}
        a2c: {value_loss: smooth_l1, vf_coef: 1.0}
        ppo: {n_steps: 20, episode_end: update, epochs: 10, minibatch_size: 20, gamma: 0.9, gae_lambda: 0.9,
              ent_coef: 0.01, vf_coef: 1.0, value_loss: smooth_l1, value_target: td, advantages: every_epoch,
              normalize_advantage: false, grad_clip: never}
      protocol:
        rows: authors                     # each row what the authors' result logs hold (A2C: an update and its test)
        test_episodes: 1                  # a2c/a2c.py num_test in 19f694e
  vista_text:                         # the paper's VISTA rows under avlib's reading of its text (README), not in Table 1
    title: VISTA (avlib's reading of the text)
    episodes: {paper: 250, quick: 6, smoke: 0}
    convergence_bar: 100.0
    overrides: {}
  vista_well_posed:                   # beyond the paper: the CNN rows under the well-posed reward (README), not in Table 1
    title: VISTA (well-posed reward)
    episodes: {paper: 100, quick: 6, smoke: 2}
    convergence_bar: 177.2            # 0.696 x the lane follower's 254.6 under the well-posed reward
    overrides: {env: {reward: well_posed}}
  vista_off_policy:                   # beyond the paper (its future work): SAC, TD3, DDPG on the well-posed obstacle task
    title: VISTA off-policy (well-posed reward)
    # A gradient step on a batch of 256 images takes seconds on a CPU: a GPU job, skipped by quick and smoke.
    episodes: {paper: 100, quick: 0, smoke: 0}
    convergence_bar: 177.2            # the well-posed reward's (vista_well_posed)
    overrides: {env: {reward: well_posed}}
  vista_overtake:                     # beyond the paper: overtaking a slower lead car (README)
    title: VISTA overtaking
    # A pass needs 20 s of road ahead of a start and ~250 steps: the quick and smoke profiles' 20 s / 10 s traces
    # and 100 / 60-step caps cannot hold one, so they skip the suite (0 episodes).
    episodes: {paper: 100, quick: 0, smoke: 0}
    convergence_bar: 115.3            # 0.696 x the scripted overtaker's 165.6 (50 evaluation seeds, hard trace)
    overrides: {}
  vista_overtake_off_policy:          # beyond the paper: SAC and TD3 on the overtaking task (GPU jobs, as vista_off_policy)
    title: VISTA overtaking off-policy
    episodes: {paper: 100, quick: 0, smoke: 0}
    convergence_bar: 115.3            # the overtaking task's (vista_overtake)
    overrides: {}
  racecar:                            # the paper's Racecar run (Figure 3)
    title: Racecar
    episodes: {paper: 500, quick: 3, smoke: 2}
    # The pure-pursuit driver scores 56.65 on the default austria track (lap finished in 2487 of 3000 steps, same
    # on every seed; at most 68.37 = track length), so 0.696 x 56.65 = 39.4. Re-derive it when the track changes.
    convergence_bar: 39.4
    overrides: {}
  racecar_off_policy:                 # beyond the paper: SAC and TD3 with the ResNet50 in Racecar (GPU jobs)
    title: Racecar off-policy
    episodes: {paper: 500, quick: 0, smoke: 0}
    convergence_bar: 39.4             # Racecar's
    overrides: {}

# Algorithm 1: one training episode, then one evaluation episode on a fresh environment instance.
protocol:
  rows: evaluation                   # a row per training episode, one mean-action evaluation (authors: their logs)
  test_episodes: 1                   # rows: authors, A2C: sampled test episodes after each update (authors: 1)
  eval_episodes: 1
  eval_seed_offset: 10000
  trials: [0, 1, 2, 3]               # DVC matrix slots; trial k uses the active profile's k-th seed
  checkpoint_every: 10
  threads: 1                         # torch CPU threads per training stage: bit-identical anywhere, one trial per core

# Trace prep: 2 roads x forward/reverse; the dusk_glare drive is the paper's hard 5:46 PM trace.
traces:
  size: [400, 640]
  hard_trace: road1_dusk_glare
  recordings:
    - {name: road1_dusk_glare, road: 1, reverse: false, lighting: dusk_glare, seed: 1}
    - {name: road1_reverse_noon, road: 1, reverse: true, lighting: noon, seed: 2}
    - {name: road2_overcast, road: 2, reverse: false, lighting: overcast, seed: 3}
    - {name: road2_reverse_morning, road: 2, reverse: true, lighting: morning, seed: 4}

# Task settings: one entry per registered task (avlib/envs/tasks.py), its `id` one of the task's Gymnasium ids.
envs:
  vista:
    id: avlib/VistaLaneObstacle-v0
    road_width: 4.0                   # Z_lat = 2 m (paper eq. 4)
    obstacle_distance_m: [50.0, 60.0]
    obstacle_lateral_m: [-3.0, 3.0]
    collision_buffer_m: 5.0           # eq. 5 "dilate 10-fold": ego box buffered 5 m ...
    collision_scale: 10.0             # ... overlap fraction scaled by 10
    collision_denominator: car        # ... divided by the car's area (buffered: the buffered box's, authors' scripts)
    reward_floor: null                # no floor (authors' scripts: 0.0, no step negative)
    max_rotation_deg: 130.0
    rotation_limit: steering_wheel    # "steering angle beyond 130 degrees" = steering-wheel angle (heading: VISTA's |yaw| bound)
    max_heading_deg: 18.0             # used by rotation_limit: heading (VISTA's pi/10)
    action_box: controller            # +-0.3354 1/m as VISTA's controller (steering_limit: +-0.0559 1/m)
    reward: paper                     # eq. 3-5 as the authors' scripts read them; well_posed: see README
    well_posed:
      collision_buffer_m: 1.0
      collision_scale: 1.0
      failure_penalty: 100.0
    min_steps_ahead: 150              # starts leave 5 s of road: room for the convergence bar of 100
    start_seed: null                  # starts drawn per episode (an integer: one fixed start, authors' set_seed(47))
    synthesis: vista                  # differs from the code default (exact): the paper's views came from VISTA 2.0.6 (README)
    max_episode_steps: 1000
  vista_overtake:                     # beyond the paper (its future work): pass a slower lead car (README)
    id: avlib/VistaOvertake-v0
    lane_width: 4.0                   # the recorded roads' two lanes; the passing lane is left of the recorded one
    lead_gap_m: [15.0, 25.0]          # lead ahead at the start, centre to centre: 2-5 s before contact
    lead_speed_fraction: [0.4, 0.7]   # of the trace speed (8-12 m/s): the ego closes in at 2.4-7.2 m/s
    lead_speed_noise: 0.03            # relative, Ornstein-Uhlenbeck with a 2 s time constant
    pass_margin_m: 10.0               # won when 10 m ahead centre to centre (5 m of clear road behind the ego) ...
    back_in_lane_m: 1.0               # ... and back within 1 m of the own lane's centre
    reward:
      lane_weight: 1.0                # eq. 4 to the own lane's centre, per step
      passing_lane_weight: 0.0        # the passing lane is road, not a failure, but earns nothing: lingering never pays
      progress_weight: 1.0            # per m gained on the lead until the pass is won (25-35 m in all)
      pass_bonus: 100.0               # a pass ends the episode: worth more than the lane reward of the time it takes
      crash_penalty: 100.0            # a failure never pays: it costs more than the lane reward it saves
      failure_penalty: 100.0          # off the road or beyond the steering limit
    max_rotation_deg: 130.0
    rotation_limit: steering_wheel
    max_heading_deg: 18.0
    action_box: controller
    min_steps_ahead: 600              # 20 s of road: a pass at the slowest closing speed takes ~15 s
    start_seed: null                  # starts drawn per episode
    max_episode_steps: 1000
    synthesis: vista                  # differs from the code default (exact): as the paper's VISTA task
  racecar:
    id: avlib/RacecarLane-v0
    track: austria                    # generated: austria, oval, hairpin, ring; or a Racecar-Gym scene folder
    track_seed: 0
    image_size: 128
    max_episode_steps: 3000           # a lap at 2.5 m/s takes up to ~2600 steps of 0.01 s
    control: steer                    # the agent steers; speed is given (as in the VISTA task)
    target_speed: 2.5
    half_width_m: 1.0
    wall_offset_m: 0.4
    off_track_m: 0.2
    distance_reward: null             # null: track length / max_episode_steps (the paper's 0.11376564 on its track)
    lane_weight: 1.0
    laps: 1
    start: grid_jitter                # the start line with seeded offsets, so evaluation seeds differ
    stuck_s: 2.0
    camera_fov_deg: 90.0
    camera_pitch_deg: 10.0
    camera_lift_m: 0.1
    ground: homography
    render_size: [240, 320]

models:
  init_sigma: 0.03                    # initial Gaussian sigma, in units of the action half-range (0.010 1/m)
  min_sigma: 0.001
  head: softplus                      # sigma = softplus + min_sigma from init_sigma (authors: 0.125 tanh, 0.1 sigmoid + 0.005)
  authors_head:                       # used by head: authors, in 1/m (REINFORCE: sigma_scale_reinforce)
    max_curvature: 0.125
    sigma_scale: 0.1
    sigma_scale_reinforce: 0.01
    sigma_floor: 0.005
  clip_grad: [vit]                    # networks whose gradients are clipped (paper: the AC-ViT only)
  precision: fp32                     # bf16 autocast: ~1.5x faster with AMX or a GPU, 8.6x slower on AVX2-only CPUs
  cnn:
    head_hidden: 100
    gn_groups: 2
  vit:
    patch_size: 16
    embed_dim: 192
    depth: 6
    num_heads: 3
    mlp_ratio: 4.0
    head_hidden: 2048                 # paper: actor and critic MLPs of hidden size 2048
  resnet50:
    head_hidden: 256
    norm: group                       # GroupNorm (batch: torchvision's BatchNorm)
  cnn_authors:                        # the authors' CNN: 5 padded 3x3 stride-1 GroupNorm convs, FC 100-100, linear heads
    fc_hidden: 100
  vit_authors:                        # the authors' AC-ViT on the 70x310 crop resized to 144x144: 81 tokens, linear heads
    patch_size: 16
    dim: 1024
    depth: 6
    heads: 16
    dim_head: 64
    mlp_dim: 2048

algos:
  reinforce:
    gamma: 0.95
    normalize_returns: true
    ent_coef: 0.0
    max_grad_norm: 2.0
    minibatch_size: 256
    max_transitions: null             # update on all of the episode's steps (authors: a random 300 at most)
    grad_clip: network                # clip only networks in models.clip_grad (authors: always, at 100)
  a2c:
    num_envs: 3                       # paper: three parallel workers
    vector: async                     # workers in subprocesses (sync: in-process)
    n_steps: 10
    gamma: 0.95
    gae_lambda: 1.0
    vf_coef: 0.5
    ent_coef: 0.0
    max_grad_norm: 2.0
    value_loss: mse                   # authors: smooth_l1 (with vf_coef 1)
    grad_clip: network                # clip only networks in models.clip_grad (authors: the ViT at 2.0)
    episode_end: update               # one gradient step per update: a short tail is an ordinary update
  ppo:
    n_steps: 128
    epochs: 10
    minibatch_size: 32
    clip: 0.2                         # paper eq. 2
    normalize_advantage: true
    gamma: 0.95
    gae_lambda: 0.9
    vf_coef: 0.5
    ent_coef: 0.0
    max_grad_norm: 2.0
    value_loss: mse                   # authors: smooth_l1 (with vf_coef 1)
    value_target: gae                 # the lambda-return (authors: td, r + gamma V(s'))
    advantages: once                  # from the values at collection (authors: every_epoch, with the current critic)
    grad_clip: network                # clip only networks in models.clip_grad (authors: never)
    episode_end: carry                # update every n_steps ("after every T steps"); update: also at episode ends
  # Beyond the paper (its future work): the off-policy family. One worker, a replay buffer of uint8 frames stored
  # once, Polyak-averaged targets; the encoder learns through the critics, the actor on its detached features
  # (SAC-AE / DrQ). Defaults from Stable-Baselines3 and the algorithms' papers, the discount from the paper.
  sac:                                # Haarnoja et al. 2018 (automatic temperature)
    buffer_size: 30000                # transitions; 30 000 frames of 70x310x3 take 2.0 GB (checked before training)
    learning_starts: 100              # steps before the first update (SB3: 100)
    warmup: policy                    # their actions: the untrained actor's (uniform: SB3's, ends VISTA episodes at once)
    batch_size: 256                   # SB3 and the SAC paper
    train_freq: 1                     # an update round every step (SB3)
    gradient_steps: 1
    tau: 0.005                        # Polyak coefficient (SB3, SAC paper)
    gamma: 0.95                       # the paper's discount for every algorithm (SAC paper: 0.99)
    max_grad_norm: 2.0                # only for networks in models.clip_grad
    autotune: true                    # learn alpha towards target_entropy (SB3 ent_coef: auto)
    alpha: 1.0                        # its initial value (SB3: 1.0)
    alpha_lr: null                    # log alpha's learning rate; null: the experiment's (SB3); SAC paper: 3e-4
    target_entropy: null              # null: minus the action dimension (SAC paper)
  td3:                                # Fujimoto et al. 2018
    buffer_size: 30000
    learning_starts: 100
    warmup: policy
    batch_size: 256
    train_freq: 1
    gradient_steps: 1
    tau: 0.005
    gamma: 0.95
    max_grad_norm: 2.0
    exploration_noise: 0.1            # Gaussian, in units of the action half-range (TD3 paper)
    policy_delay: 2                   # critic updates per actor/target update (TD3 paper)
    target_policy_noise: 0.2          # target-policy smoothing (TD3 paper)
    target_noise_clip: 0.5
  ddpg:                               # Lillicrap et al. 2016, as re-tuned by Fujimoto et al. 2018 ("OurDDPG")
    buffer_size: 30000
    learning_starts: 100
    warmup: policy
    batch_size: 256
    train_freq: 1
    gradient_steps: 1
    tau: 0.005
    gamma: 0.95
    max_grad_norm: 2.0
    exploration_noise: 0.1            # Gaussian instead of Ornstein-Uhlenbeck noise

# The configurations to train: each names its task (an envs entry, a registered task: avlib/envs/tasks.py), its
# suite, algorithm, network and learning rate (from the paper's Table 1). The DVC stage group `train` is a matrix
# over this list x protocol.trials; a configuration added here trains with no other edit.
experiments:
  - {task: vista, suite: vista, algo: reinforce, model: cnn_authors, lr: 5.0e-5}
  - {task: vista, suite: vista, algo: a2c, model: cnn_authors, lr: 5.0e-5}
  - {task: vista, suite: vista, algo: ppo, model: cnn, lr: 5.0e-5, substitute_for: cnn_authors}      # substitute: cnn_authors is a GPU job for PPO
  - {task: vista, suite: vista, algo: a2c, model: vit, lr: 5.0e-6, substitute_for: vit_authors}      # substitute: vit_authors is a GPU job
  - {task: vista, suite: vista, algo: ppo, model: vit, lr: 5.0e-6, substitute_for: vit_authors}      # substitute: vit_authors is a GPU job
  - {task: vista, suite: vista_well_posed, algo: reinforce, model: cnn, lr: 5.0e-5}
  - {task: vista, suite: vista_well_posed, algo: a2c, model: cnn, lr: 5.0e-5}
  - {task: vista, suite: vista_well_posed, algo: ppo, model: cnn, lr: 5.0e-5}
  - {task: vista, suite: vista_off_policy, algo: sac, model: cnn, lr: 5.0e-5}
  - {task: vista, suite: vista_off_policy, algo: td3, model: cnn, lr: 5.0e-5}
  - {task: vista, suite: vista_off_policy, algo: ddpg, model: cnn, lr: 5.0e-5}
  - {task: vista_overtake, suite: vista_overtake, algo: a2c, model: cnn, lr: 5.0e-5}
  - {task: vista_overtake, suite: vista_overtake, algo: ppo, model: cnn, lr: 5.0e-5}
  - {task: vista_overtake, suite: vista_overtake, algo: a2c, model: vit, lr: 5.0e-6}
  - {task: vista_overtake, suite: vista_overtake, algo: ppo, model: vit, lr: 5.0e-6}
  - {task: vista_overtake, suite: vista_overtake_off_policy, algo: sac, model: cnn, lr: 5.0e-5}
  - {task: vista_overtake, suite: vista_overtake_off_policy, algo: td3, model: cnn, lr: 5.0e-5}
  - {task: racecar, suite: racecar, algo: a2c, model: resnet50, lr: 5.0e-5}
  - {task: racecar, suite: racecar_off_policy, algo: sac, model: resnet50, lr: 5.0e-5}
  - {task: racecar, suite: racecar_off_policy, algo: td3, model: resnet50, lr: 5.0e-5}
  # the paper's VISTA rows under avlib's reading of its text (the Table 1 runs until the authors' protocol replaced them)
  - {task: vista, suite: vista_text, algo: reinforce, model: cnn, lr: 5.0e-5}
  - {task: vista, suite: vista_text, algo: a2c, model: cnn, lr: 5.0e-5}
  - {task: vista, suite: vista_text, algo: ppo, model: cnn, lr: 5.0e-5}
  - {task: vista, suite: vista_text, algo: a2c, model: vit, lr: 5.0e-6}
  - {task: vista, suite: vista_text, algo: ppo, model: vit, lr: 5.0e-6}

# The analysis stage: Table 1 and the statistics beyond the paper.
analysis:
  last_k: 20                          # final performance: mean eval return over the last 20 episodes of a run
  rolling_window: 20
  paper_rolling_window: 10            # the paper's VISTA figures (2, 1 left): the authors' 10-row trailing mean
  # Incomplete runs (fewer rows than run.json's episodes, or status diverged/running): `common` analyses all
  # runs of the configuration on their common episodes (a diverged run still counts: no survivorship bias);
  # `exclude` drops them. Table 1's basis column says which was done.
  incomplete: common
  bootstrap_reps: 5000
  bootstrap_seed: 0
  confidence: 0.95
  spread: minmax                      # band around the mean curve: range over trials
  # Suites analysed together (one task, overrides, budget and bar, checked): P(improvement) between configurations
  # of different suites, and a figure compare_<name>. On- against off-policy on each task; off-policy runs have
  # suites of their own so they never change the paper's tables.
  comparisons:
    on_vs_off_policy_vista: [vista_well_posed, vista_off_policy]
    on_vs_off_policy_overtake: [vista_overtake, vista_overtake_off_policy]
    on_vs_off_policy_racecar: [racecar, racecar_off_policy]
