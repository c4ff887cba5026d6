env: inverted_pendulum
arch: rcn
timesteps: 1000000
physics: mjx
