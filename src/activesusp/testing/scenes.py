"""Small scenes the reliability tests and probes share (docs/reliability.md)."""

#: scene "B" of issue 12 and docs/reliability.md: n 100, phi 0.5, simple shear rate 1,
#: stokes_drag, active_torque 20, strain 0.5, no snapshot
SCENE_B = """[system]
n = 100
phi = 0.5
seed = 1
[flow]
kind = "simple_shear"
rate = 1.0
[interactions.stokes_drag]
[interactions.active_torque]
torque = 20.0
[run]
strain = 0.5
[output]
snapshot = false
"""
