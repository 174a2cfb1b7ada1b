name: long
terrain: {origin: [0, 0], size: [1e12, 1e-12], resolution: 1e6}
regions:
  start: {pose: [0, 0, 0]}
  goal: {at: [0, 0]}
