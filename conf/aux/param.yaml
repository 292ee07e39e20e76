name: param
weight: ${sizes.aux_weight}  # multiplies every loss's scale below (per scene: conf/scene/<scene>.yaml)
# the aux losses join at optimiser step start_step, ramping to full weight over ramp_steps
start_step: ${sizes.aux_start_step}
ramp_steps: ${sizes.aux_ramp_steps}
losses:
  param: {scale: 0.02, hidden: "${sizes.encoder_width}"}
