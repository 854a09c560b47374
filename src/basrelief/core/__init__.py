"""The core every stage stands on: errors, geometry (frames, lights, normals), numerics (Poisson, conjugate
gradients, masked smoothing), reading and writing files, and running parts side by side."""
