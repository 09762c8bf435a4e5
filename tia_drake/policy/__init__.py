"""Action sources for the ActionChunkPlayer: scripted trajectories now, the diffusion policy later."""
