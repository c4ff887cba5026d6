env: inverted_pendulum
arch: mlp
timesteps: 1000000
physics: mjx
