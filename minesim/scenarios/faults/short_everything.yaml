# One fault of every kind on the short route (about 300 m, 85 s), for CI and quick looks:
# tests that each kind is injected, recorded in meta.yaml, and survived by every method.
# Each fault sits in its own stretch so one never hides another.
extends: short
name: short_everything
description: Every fault kind once on the short route; for tests.
faults:
  map:
    moved_signs: [{sign: K0+100, along_m: 3.0, across_m: 0.0}]   # plate 3 m further on
    removed_signs: [{sign: S1-01}]                                # in the map, gone
    unmapped_signs: [{at_m: 175.0, side: left, text: K9+999}]     # new, not surveyed
    swapped_texts: [{a: K0+200, b: K0+250}]
    duplicated_texts: [{sign: K0+050, onto: S1-03}]
  plates:
    mud: [{sign: K0+300, cover_fraction: 0.6}]
    occlusion: [{sign: K0+150, cover_fraction: 0.3}]
    tilt: [{rate: 0.2, tilt_deg: 20.0}]
  camera:
    blackout: [{from_m: 60.0, to_m: 80.0}]
    glare: [{from_s: 24.0, to_s: 26.0, intensity: 1.0}]
    lens_dirt: {coverage: 0.1, opacity: 0.5, from_s: 70.0}
    dust: [{from_m: 205.0, to_m: 235.0, density: 0.08}]
  imu:
    dropout: [{from_s: 40.0, to_s: 41.0}]
    spikes: {rate_hz: 0.5, gyro_rad_s: 2.0, accel_m_s2: 20.0}
    saturation: {gyro_rad_s: 1.5, accel_m_s2: 30.0}
    stuck_axis: [{from_s: 50.0, to_s: 52.0, sensor: gyro, axis: z}]
    bias_step: [{at_s: 55.0, sensor: gyro, axis: z, step: 0.01}]
  odometry:
    locked_wheel: [{from_m: 120.0, to_m: 130.0}]
    encoder_dropout: [{from_s: 20.0, to_s: 21.0}]
    stuck: [{from_s: 22.0, to_s: 23.0}]
    wheel_radius: [{at_s: 60.0, scale: 0.97}]
    steering_offset: [{at_s: 62.0, offset_deg: 1.0}]
  time:
    jitter: {sigma_ms: 2.0, streams: [imu, odometry]}
    duplicates: {rate: 0.002, streams: [imu, odometry]}
    out_of_order: {rate: 0.002, streams: [imu, odometry]}
    gap: [{from_s: 65.0, to_s: 68.0}]
