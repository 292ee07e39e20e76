# @package _global_
# The preset's own widths (sizes.encoder_width, sizes.simulator_width, ...): s is the
# reference size of the ladder, so it repeats nothing.
model_size_name: s
