# A dataset imported with peach-import (docs/own_data.md): name and dim are the manifest's.
#   peach-train scene=imported scene.name=<name> scene.dim=<2|3> preset.data=imported
name: ???
dim: ???
mgn_noise: 7.0e-4     # MeshGraphNets training noise (normalised coordinates; paper: 7e-4)
collider_radius: 1.0  # collider-object graph edges: within this many median edge lengths
