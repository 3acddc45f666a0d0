name: ddpm
steps: 100
clip: 5.0
