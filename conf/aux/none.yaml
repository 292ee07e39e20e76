name: none
losses: {}
