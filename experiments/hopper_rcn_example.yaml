env: hopper
arch: rcn
timesteps: 1000000
# ARS's shift of the survival bonus (training only): without it the hopper learns to stand still for 1000
# steps first (return ~1045, 0.3 m at 1M); with it it hops forward (experiments/defaults/hopper_10m_shift1).
es.alive_shift: 1
