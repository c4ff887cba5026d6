env: hopper
arch: rcn
timesteps: 2000000
physics: mjx
