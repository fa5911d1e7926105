hidden_dim: 512
lr: 0.001
config:
  data:
    data: ''
    split: synthetic_train
    val_fraction: 0.1
    metric_cache: ''
    feature_cache: ''
    anchors: ''
    anchor_table: ''
    limit_scenes: 0
    train_filter: /tmp/s20/WmedW/scene_filters/synthetic_navtrain.yaml
    verify_metric_cache: true
  train:
    max_epochs: 100
    max_time_minutes: 0.0
    batch_size: 32
    lr: 0.001
    lr_env: 1.0e-05
    warmup_steps: 0
    lr_schedule: constant
    seed: 2
    num_workers: 0
    accelerator: auto
    devices: auto
    num_nodes: 1
    strategy: auto
    precision: 32-true
    gradient_clip_val: 0.0
    num_threads: 1
    log_every_n_steps: 10
    checkpoint_every_n_steps: 0
    ema_decay: 0.0
    accel_dropout: 0.0
    logger: csv
    progress: false
  model:
    agent: ego_status_mlp
    preset: paper
    hidden_dim: 512
    transfuser_input: lidar
    transfuser_bev_stride: 32
    status_inputs: full
    prodrive:
      num_proposals: 64
      num_poses: 8
      d_model: 256
      num_heads: 8
      ffn_dim: 1024
      head_dim: 1024
      num_stages: 4
      self_attention: deformable
      self_attn_points: 4
      trajectory_decoding: waypoints
      ego_cameras:
      - cam_b0
      - cam_f0
      - cam_l0
      - cam_r0
      ego_image_hw:
      - 448
      - 768
      ego_backbone_layers:
      - 3
      - 4
      - 6
      - 3
      ego_backbone_widths:
      - 64
      - 128
      - 256
      - 512
      ego_feature_levels: 1
      cross_attn_heights:
      - -2.0
      - 0.6666666666666666
      - 3.3333333333333335
      - 6.0
      box_margin:
      - 0.25
      - 0.1
      grid_mask_prob: 0.7
      grid_mask_ratio: 0.5
      grid_mask_mode: 1
      num_key_agents: 2
      sim_steps: 40
      ego_bev_head: true
      ego_detection_head: true
      num_detections: 30
      bev_classes: 7
      bev_map_hw:
      - 128
      - 256
      world_model: true
      env_image_hw:
      - 256
      - 1024
      lidar_pixels: 256
      env_backbone_layers:
      - 3
      - 4
      - 6
      - 3
      env_backbone_widths:
      - 64
      - 128
      - 256
      - 512
      fusion_image_anchors:
      - 8
      - 32
      fusion_lidar_anchors:
      - 8
      - 8
      fusion_layers: 2
      fusion_heads: 4
      bev_hw:
      - 8
      - 8
      wm_layers: 2
      wm_ffn: 512
      wm_iterations: 2
      dropout: 0.1
      ego_token_injection: true
      proactive_gradient: true
      action_splat: true
      reward_uses_state_tokens: true
      reward_weights:
      - 0.1
      - 0.5
      - 0.5
      - 1.0
      wo_wm_hidden: 1024
      selection: world_model
      image_backbone_weights: ''
  loss:
    traj: 1.0
    gamma: 0.1
    lambda_div: 0.1
    final: 1.0
    sub: 0.0
    valid: 1.0
    state: 0.1
    area: 2.0
    bev: 1.0
    det_cls: 1.0
    det_box: 0.1
    im: 1.0
    sim: 1.0
    align: 1.0
    align_norm: minmax
    cur: 10.0
    fut: 0.1
    focal_alpha: 0.5
    focal_gamma: 2.0
    sim_target: online
    future_proposal: random
    tf_trajectory: 10.0
    tf_agent_class: 10.0
    tf_agent_box: 1.0
    tf_bev: 10.0
status_inputs: full
