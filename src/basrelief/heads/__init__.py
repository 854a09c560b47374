"""3D heads: a triangle mesh, OBJ reading, the bundled ICT and Lee Perry-Smith heads, and the rasteriser that
renders a head to depth, normals and colour. Relighting, the face prior and training stand on it."""
