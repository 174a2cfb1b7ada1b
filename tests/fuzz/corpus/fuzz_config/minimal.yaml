camera: {width: 640, height: 480}
loop:
  budget_ms: 100
nav:
  disparity: {algorithm: sgbm, num_disparities: 64, block_size: 5}
  near:
    fusion: {ground: flat, beta_min_per_m3: 100, beta_max_per_m3: 200}
    vfh: {tau_low: 1, tau_high: 2, wide_valley_sectors: 16}
