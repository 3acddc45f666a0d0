name: ddpm
steps: 100  # diffusion steps K of the cosine schedule (sampling strides over them)
clip: 5.0  # predicted x0 clipped to [-clip, clip] while sampling
