env: hopper
arch: rcn
timesteps: 1000000
physics: mjx
