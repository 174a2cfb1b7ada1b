name: tiny
terrain: {origin: [0, 0], size: [1e-12, 1e-12], resolution: 1e-12}
surfaces:
  - {material: dirt, circle: [0, 0], radius: 1}
regions:
  start: {pose: [0, 0, 0]}
  goal: {at: [0, 0]}
