name: none
weight: ${sizes.aux_weight}  # multiplies every loss's scale below (per scene: conf/scene/<scene>.yaml)
losses: {}
