# @package _global_
# MaNGO: mesh-trajectory context (privileged), max aggregation as in MaNGO, parameter aux loss.
defaults:
  - override /encoder: mango_mesh
  - override /aggregator: max
  - override /simulator: mango
  - override /aux: param
method_name: mango
# how reports show it (peach/methods.py): label, colour (purple), column order
method_style: {label: "MaNGO (mesh ctx)", color: "#b07aa1", order: 3}
