# Materials of the terrain simulator (see ../shared/SIM_MODEL.md and
# docs/SIMULATOR.md). Values marked [S] in SIM_MODEL.md are sourced, the rest
# are estimates tuned by `scoop dataset stats` against the paper's volume
# targets. A new material needs no rebuild: add an entry and use its name in
# a terrain recipe.
#
# kind: granular  - cut, carried and spilled by the physics
#       rigid_plate - an uncuttable sheet lying on the surface (cardboard)
#       rigid_relief - consolidated, uncuttable relief (Comet)
# Units: m, kg/m^3 (bulk: a rock pile is ~1600 though the stone is 2650), deg, Pa. jam: 0 (never) .. 1 (jams whenever it can).
# lift_loss: Beta-distributed fraction lost while lifting, mean and sd.
materials:
  - {name: sand, split: train, kind: granular, grain_size: 0.0003, density: 1500,
     friction_deg: 34, wall_friction_deg: 22, cohesion: 0, repose_deg: 33,
     intake: 1.0, lift_loss: {mean: 0.02, sd: 0.01}, jam: 0.0,
     color: {rgb: [200, 180, 135], sd: 12}, texture_scale: 0.001, moisture_sensitive: true}
  - {name: pebbles, split: train, kind: granular, grain_size: 0.012, density: 1550,
     friction_deg: 36, wall_friction_deg: 24, cohesion: 0, repose_deg: 32,
     intake: 0.9, lift_loss: {mean: 0.05, sd: 0.03}, jam: 0.15,
     color: {rgb: [140, 125, 110], sd: 35}, texture_scale: 0.012, moisture_sensitive: false}
  - {name: slates, split: train, kind: granular, grain_size: 0.03, density: 1350,
     friction_deg: 42, wall_friction_deg: 25, cohesion: 0, repose_deg: 40,
     intake: 0.7, lift_loss: {mean: 0.05, sd: 0.03}, jam: 0.45,
     color: {rgb: [75, 78, 85], sd: 15}, texture_scale: 0.025, moisture_sensitive: false}
  - {name: gravel, split: train, kind: granular, grain_size: 0.007, density: 1520,
     friction_deg: 40, wall_friction_deg: 26, cohesion: 0, repose_deg: 38,
     intake: 0.95, lift_loss: {mean: 0.03, sd: 0.02}, jam: 0.12,
     color: {rgb: [130, 127, 120], sd: 25}, texture_scale: 0.007, moisture_sensitive: false}
  - {name: paper_balls, split: train, kind: granular, grain_size: 0.03, density: 40,
     friction_deg: 35, wall_friction_deg: 25, cohesion: 5, repose_deg: 45,
     intake: 0.8, lift_loss: {mean: 0.15, sd: 0.08}, jam: 0.0,
     color: {rgb: [230, 230, 225], sd: 10}, texture_scale: 0.03, moisture_sensitive: false}
  - {name: corn, split: train, kind: granular, grain_size: 0.009, density: 720,
     friction_deg: 26, wall_friction_deg: 18, cohesion: 0, repose_deg: 24,
     intake: 1.0, lift_loss: {mean: 0.06, sd: 0.03}, jam: 0.0,
     color: {rgb: [225, 180, 50], sd: 15}, texture_scale: 0.009, moisture_sensitive: false}
  - {name: shredded_cardboard, split: train, kind: granular, grain_size: 0.02, density: 70,
     friction_deg: 45, wall_friction_deg: 30, cohesion: 20, repose_deg: 60,
     intake: 0.6, lift_loss: {mean: 0.05, sd: 0.03}, jam: 0.0,
     color: {rgb: [175, 135, 95], sd: 15}, texture_scale: 0.02, moisture_sensitive: false}
  - {name: mulch, split: train, kind: granular, grain_size: 0.02, density: 250,
     friction_deg: 42, wall_friction_deg: 28, cohesion: 150, repose_deg: 45,
     intake: 0.75, lift_loss: {mean: 0.05, sd: 0.03}, jam: 0.1,
     color: {rgb: [95, 60, 40], sd: 20}, texture_scale: 0.02, moisture_sensitive: true}
  - {name: rock, split: test, kind: granular, grain_size: 0.075, density: 1600,
     friction_deg: 45, wall_friction_deg: 30, cohesion: 0, repose_deg: 40,
     intake: 0.8, lift_loss: {mean: 0.1, sd: 0.06}, jam: 0.8,
     color: {rgb: [125, 118, 110], sd: 30}, texture_scale: 0.075, moisture_sensitive: false}
  - {name: packing_peanuts, split: test, kind: granular, grain_size: 0.03, density: 3,
     friction_deg: 30, wall_friction_deg: 20, cohesion: 0, repose_deg: 35,
     intake: 0.7, lift_loss: {mean: 0.35, sd: 0.2}, jam: 0.0,
     color: {rgb: [245, 245, 240], sd: 5}, texture_scale: 0.03, moisture_sensitive: false}
  - {name: cardboard_sheet, split: test, kind: rigid_plate, grain_size: 0.004, density: 689,
     friction_deg: 30, wall_friction_deg: 20, cohesion: 0, repose_deg: 90,
     intake: 0.0, lift_loss: {mean: 0.0, sd: 0.0}, jam: 0.0,
     color: {rgb: [185, 145, 100], sd: 8}, texture_scale: 0.05, moisture_sensitive: false}
  - {name: bedding, split: test, kind: granular, grain_size: 0.008, density: 150,
     friction_deg: 40, wall_friction_deg: 28, cohesion: 60, repose_deg: 50,
     intake: 0.7, lift_loss: {mean: 0.08, sd: 0.04}, jam: 0.0,
     color: {rgb: [210, 205, 195], sd: 12}, texture_scale: 0.008, moisture_sensitive: false}
  - {name: regolith, split: owlat, kind: granular, grain_size: 0.0005, density: 1500,
     friction_deg: 40, wall_friction_deg: 25, cohesion: 300, repose_deg: 40,
     intake: 1.0, lift_loss: {mean: 0.02, sd: 0.01}, jam: 0.1,
     color: {rgb: [125, 120, 115], sd: 10}, texture_scale: 0.001, moisture_sensitive: true}
  - {name: comet, split: owlat, kind: rigid_relief, grain_size: 0.05, density: 1800,
     friction_deg: 45, wall_friction_deg: 30, cohesion: 0, repose_deg: 90,
     intake: 0.0, lift_loss: {mean: 0.0, sd: 0.0}, jam: 1.0,
     color: {rgb: [55, 52, 50], sd: 15}, texture_scale: 0.04, moisture_sensitive: false}
