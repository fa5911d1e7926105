config:
  data:
    data: ''
    split: synthetic_train
    val_fraction: 0.1
    metric_cache: /tmp/s20/WmedW/metric_cache/synthetic_train
    feature_cache: /tmp/s20/studyW/feature_cache
    anchors: ''
    anchor_table: ''
    limit_scenes: 0
    train_filter: /tmp/s20/WmedW/scene_filters/synthetic_navtrain.yaml
    verify_metric_cache: true
  train:
    max_epochs: 100
    max_time_minutes: 25.0
    batch_size: 8
    lr: 0.001
    lr_env: 0.001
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
    ema_decay: 0.999
    accel_dropout: 0.0
    logger: csv
    progress: false
  model:
    agent: transfuser
    preset: small
    hidden_dim: 512
    transfuser_input: lidar
    transfuser_bev_stride: 32
    status_inputs: full
    prodrive:
      num_proposals: 16
      num_poses: 8
      d_model: 64
      num_heads: 4
      ffn_dim: 128
      head_dim: 128
      num_stages: 2
      self_attention: deformable
      self_attn_points: 4
      trajectory_decoding: kinematic
      ego_cameras:
      - cam_b0
      - cam_f0
      - cam_l0
      - cam_r0
      ego_image_hw:
      - 64
      - 128
      ego_backbone_layers:
      - 1
      - 1
      - 1
      - 1
      ego_backbone_widths:
      - 16
      - 32
      - 64
      - 128
      ego_feature_levels: 1
      cross_attn_heights:
      - 1.0
      box_margin:
      - 0.25
      - 0.1
      grid_mask_prob: 0.0
      grid_mask_ratio: 0.5
      grid_mask_mode: 1
      num_key_agents: 2
      sim_steps: 40
      ego_bev_head: true
      ego_detection_head: true
      num_detections: 16
      bev_classes: 7
      bev_map_hw:
      - 32
      - 64
      world_model: true
      env_image_hw:
      - 64
      - 256
      lidar_pixels: 128
      env_backbone_layers:
      - 1
      - 1
      - 1
      - 1
      env_backbone_widths:
      - 16
      - 32
      - 64
      - 128
      fusion_image_anchors:
      - 2
      - 8
      fusion_lidar_anchors:
      - 4
      - 4
      fusion_layers: 1
      fusion_heads: 4
      bev_hw:
      - 4
      - 4
      wm_layers: 2
      wm_ffn: 128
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
      wo_wm_hidden: 256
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
